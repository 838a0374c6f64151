"""A base class for analyses of a time-series table, in the MDAnalysis style.

:class:`MDAnalysis.analysis.base.AnalysisBase` iterates over trajectory
frames; ``walls.csv`` is a table of rows instead, so this class offers the
same protocol over its rows: ``_prepare()``, ``_single_frame()`` per row
(``self._row_index``, ``self._row``), ``_conclude()``, results in
``self.results`` (an :class:`MDAnalysis.analysis.results.Results`).
"""

from __future__ import annotations

import numpy as np
from MDAnalysis.analysis.results import Results


class SeriesAnalysisBase:
    """Iterate an analysis over the rows of a column table.

    Parameters
    ----------
    table : dict of str to ndarray
        Equal-length columns (as returned by :func:`analysis.io.read_walls`).

    Attributes
    ----------
    results : MDAnalysis.analysis.results.Results
        Filled by :meth:`run`.
    n_rows : int
        Rows of the table.
    """

    def __init__(self, table: dict[str, np.ndarray]):
        lengths = {len(v) for v in table.values()}
        if len(lengths) != 1:
            raise ValueError("all columns of the table must have the same length")
        self._table = table
        self.n_rows = lengths.pop()
        self.results = Results()

    def _prepare(self):
        """Set up before the first row."""

    def _single_frame(self):
        """Process row ``self._row_index`` (values in ``self._row``)."""
        raise NotImplementedError

    def _conclude(self):
        """Finish after the last row."""

    def run(self, start: int | None = None, stop: int | None = None, step: int | None = None):
        """Run the analysis over rows ``start:stop:step`` and return ``self``."""
        self._rows = np.arange(self.n_rows)[slice(start, stop, step)]
        self._prepare()
        for i in self._rows:
            self._row_index = int(i)
            self._row = {k: v[i] for k, v in self._table.items()}
            self._single_frame()
        self._conclude()
        return self
