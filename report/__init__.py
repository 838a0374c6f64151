"""The report on a finished run: ``python -m report OUT``.

Above :mod:`analysis` (which it reads and never the other way): it analyses every
completed case of OUT (:func:`analysis.out.analyse_all`), judges the findings
(:mod:`analysis.findings`) and writes ``analysis.csv``, ``findings.csv``, the figures
``fig2_pressure`` ... ``fig7_relaxation`` (PNG, SVG), videos where a scene asked for one,
``report.md`` and ``report.html``.

Modules (imported on demand; this package import stays light):

- :mod:`report.build`: :func:`~report.build.make_report` and the report's content
- :mod:`report.document`: the document model, rendered to Markdown and HTML (``templates/``)
- :mod:`report.figures`, :mod:`report.video`: the figures and the videos
- :mod:`report.start_effect`: the section on the lattice start at C_I = 0.1
- :mod:`report.browser`: the HTML report in headless Chromium
  (``python -m report.browser REPORT PNG``)
"""
