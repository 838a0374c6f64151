"""Wall data and dumps of finished runs -> pressure series, Maxwell-Boltzmann fits, findings.

Reads a run output folder (doc/output_format.md): each case's results
(:func:`analysis.case.analyse_case`, written to ``analysis.json`` beside its
``summary.json``, which it only reads), the seed ensembles and the paper's findings
judged on them. Above :mod:`workflow`, below :mod:`report` (``python -m report OUT``
draws the figures and writes the report) and :mod:`studies`. Command line:
``python -m analysis compare OUT_A OUT_B``.

Modules (imported on demand; this package import stays light):

- :mod:`analysis.io`: walls.csv, summary.json, dumps (read whole into arrays by
  :func:`~analysis.io.read_dump`; an MDAnalysis Universe on request), summary.csv
- :mod:`analysis.pressure`: :class:`~analysis.pressure.WallPressure`, running and
  windowed pressure, P_B - P_A with its uncertainty, momentum balance
- :mod:`analysis.velocity`: v_x / v_y / speed histograms and their fits, from arrays
  (:func:`~analysis.velocity.velocity_distribution`) or an MDAnalysis trajectory
  (:class:`~analysis.velocity.VelocityDistribution`, an ``AnalysisBase``)
- :mod:`analysis.maxwell`: least-squares Maxwell-Boltzmann fits, R^2 and its null band
- :mod:`analysis.theory`: the paper's closed forms for one case (defined in :mod:`physics`)
- :mod:`analysis.stats`: Student-t, normal, Wilson and slope intervals (SciPy), and the
  one number formatter (fmt, ci_text)
- :mod:`analysis.case`, :mod:`analysis.ensemble`: one case, seed ensembles
- :mod:`analysis.findings`: the paper's findings as a table of claims, judged on a run
- :mod:`analysis.compare`: two analysed runs of the same settings, compared over seeds
- :mod:`analysis.out`: the completed cases of OUT folders, analysed (several at a time)
- :mod:`analysis.eos`, :mod:`analysis.transients`, :mod:`analysis.r2_sensitivity`,
  :mod:`analysis.power`: what the findings and the report's sections compute
"""
