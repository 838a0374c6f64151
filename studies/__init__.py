"""Studies on top of :mod:`workflow` and :mod:`analysis`: what accuracy and speed cost.

- :mod:`studies.accuracy`: ``python -m studies accuracy``, what accuracy costs in
  time: dt x stiffness x adaptive stepping x fix nve/subcycle against the paper's
  setting (doc/accuracy.md).
- :mod:`studies.bench`: ``python -m studies bench``, the project's styles against
  LAMMPS's own, the strong scaling on MPI ranks, and the presets side by side
  (doc/accuracy.md, doc/scaling.md).

Both run their cases through the workflow's sweep (:func:`workflow.execute.run_cases`)
or LAMMPS itself; the workflow's command line imports them only when asked.
"""
