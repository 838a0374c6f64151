"""Scenes -> rendered LAMMPS inputs -> runs, for the rarefied-gas study.

- :mod:`workflow.schema`: the typed scene schema (TOML), sweeps, presets, ``--set``.
- :mod:`workflow.render`: a case -> ``in.lammps`` (from ``lammps_inputs/``) and
  ``data.lammps``; derived values (doc/model.md 1); the code version hash.
- :mod:`workflow.runner`: one case folder run by the LAMMPS Python module
  (a child process, possibly under ``mpiexec``), with progress; or, as a sweep's
  server, the cases of one slot in turn, each in a new LAMMPS instance.
- :mod:`workflow.execute`: the sweep driver (the cases in parallel, cached,
  resumable) and its local backend (child processes); :mod:`workflow.dask_executor`:
  its Dask backend (dask.distributed tasks).
- :mod:`workflow.results`: ``walls.csv``, ``summary.json``, ``summary.csv``
  (doc/output_format.md).
- :mod:`workflow.files`: the file writers, one per format (JSON, text, CSV).
- :mod:`workflow.cli`: ``python -m workflow run|render|list|schema`` (the studies
  are ``python -m studies``, a layer above); :mod:`workflow.cli_base`:
  the argparse parser of every command line (one-line errors, ranges).

:mod:`workflow.lmp` starts LAMMPS from Python with the project's plugin
loaded; :mod:`workflow.plugin` tells LAMMPS where the plugin is.
"""
