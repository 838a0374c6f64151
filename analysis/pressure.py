"""Wall pressure from ``walls.csv``: the paper's running average, windowed averages, P_B - P_A.

Uncertainty of P_B - P_A from one run (doc/model.md 2): for impulse-counting
walls, exactly,

    I_B(t) - I_A(t) = N m g t - [Px(t) - Px(0)],

so over a window [t0, t1] of length T the measured difference is

    P_B - P_A = N m g / L - [Px(t1) - Px(t0)] / (L T).

Its whole error is the change of the gas's momentum over the window. Px is
bounded and fluctuates about its mean with standard deviation sigma_Px;
when t1 - t0 is long compared with the time Px takes to decorrelate, Px(t0)
and Px(t1) are independent and the standard error of P_B - P_A is
sqrt(2) sigma_Px / (L T). sigma_Px is estimated from the ``px`` column in
the window. (Block averages with a Student-t interval would overstate this
error by sqrt(number of blocks): the block errors telescope.)
"""

from __future__ import annotations

import math

import numpy as np

import physics

from .base import SeriesAnalysisBase
from .io import walls_in
from .stats import normal_interval

#: blocks per free-flight round trip for the periodic-memory test
BLOCKS_PER_ROUND_TRIP = 20


class WallPressure(SeriesAnalysisBase):
    """Pressure series on every wall of one case, and the momentum balance.

    Parameters
    ----------
    walls : dict of str to ndarray
        Columns of ``walls.csv`` (doc/output_format.md).
    N : int
        Number of particles.
    m : float
        Particle mass.
    g : float
        Gravity along +x (length/time^2).
    L : float
        Box side (length).
    steady_window : (float, float)
        Time window over which the steady values are averaged (time).
    dimension : int
        2 or 3.
    round_trip : float, optional
        Period of the free-flight pressure oscillation (time); default
        :func:`physics.round_trip_time` with r and v0 given.
    r, v0 : float
        Particle radius (length) and initial speed (length/time), for the
        default ``round_trip``.

    Attributes
    ----------
    results.time : ndarray
        Row times (time).
    results.running : dict of str to ndarray
        The paper's running pressure ``I_W / (L_W t)`` per wall, nan at t = 0
        (force/length in 2D).
    results.windowed : dict of str to ndarray
        Pressure over each row interval, ``dI_W / (L_W dt)``, nan at t = 0
        (force/length).
    results.block_time, results.block : ndarray, dict of str to ndarray
        Block centres (time) and block-averaged pressures (force/length) over
        the steady window, blocks of ``round_trip / 20``.
    results.steady_window : (float, float)
        The rows actually used: first and last row time inside the window (time).
    results.steady : dict of str to float
        Pressure per wall averaged over the steady window from the impulses
        (force/length).
    results.delta_p : float
        P_B - P_A over the steady window (force/length).
    results.delta_p_err : float
        Its standard error from the momentum fluctuation (force/length).
    results.delta_p_ci : Interval
        95% interval, normal, ``delta_p +- 1.96 delta_p_err``.
    results.delta_p_theory : float
        N m g / L (force/length).
    results.momentum_residual : float
        Max over rows and walled axes of the identity residuals,
        :func:`physics.identity_residuals` (-).
    results.identity_axes : dict of str to float
        The same per axis, ``x``, ``y`` (and ``z`` in 3D) (-).
    results.energy_rel_error : float
        Max over rows of ``|E - E0| / |E0|`` (-).
    results.kT_kinetic : float
        ``2 <ke> / (dimension N)`` over the steady window (energy).
    results.periodic_memory : float
        Correlation of the block pressure with itself one round trip later,
        mean of walls A and B (-); near 1 for the free-flight oscillation of
        C_I = 0, near 0 for a random gas; nan when the window holds fewer
        than three round trips or the rows are too sparse.
    results.periodic_memory_noise : float
        ``1 / sqrt(pairs)``: the standard deviation of that correlation for
        an uncorrelated series (-).
    results.running_range : float
        Over the second half of the run, ``(max - min) / mean`` of the
        running pressure, the larger of walls A and B (-): how far the
        paper's Figure 2 curves still move.
    results.hits : dict of str to int
        Hits per wall at the last row.
    """

    def __init__(self, walls, N, m, g, L, steady_window, dimension=2, round_trip=None,
                 r=None, v0=1.0):
        super().__init__(walls)
        self.N, self.m, self.g, self.L = int(N), float(m), float(g), float(L)
        self.dimension = int(dimension)
        self.window = (float(steady_window[0]), float(steady_window[1]))
        if round_trip is None:
            round_trip = physics.round_trip_time(L, r if r is not None else 0.0, v0)
        self.round_trip = float(round_trip)
        self.wall_names = walls_in(walls, self.dimension)
        self.extent = physics.wall_extent(self.L, self.dimension)

    def _single_frame(self):
        """Nothing per row: every quantity is a whole-column function (physics)."""

    def _conclude(self):
        tab = self._table
        rows = self._rows
        t = tab["time"][rows]
        res = self.results
        res.time = t
        selected = {k: v[rows] for k, v in tab.items()}
        axes = physics.identity_residuals(selected, self.N * self.m, self.g)
        res.identity_axes = {a: float(np.max(r)) for a, r in axes.items()}
        res.momentum_residual = physics.momentum_residual(selected, self.N * self.m, self.g)
        res.energy_rel_error = physics.energy_rel_error(tab["etotal"][rows])
        res.running, res.windowed, res.hits = {}, {}, {}
        impulse = {w: tab[f"I_{w}"][rows] for w in self.wall_names}
        for w in self.wall_names:
            res.running[w] = physics.running_pressure(t, impulse[w], self.extent)
            res.windowed[w] = physics.windowed_pressure(t, impulse[w], self.extent)
            res.hits[w] = int(tab[f"hits_{w}"][rows][-1])

        lo, hi = self.window
        inside = np.flatnonzero((t >= lo - 1e-9) & (t <= hi + 1e-9))
        res.steady = {w: math.nan for w in self.wall_names}
        res.delta_p = math.nan
        res.delta_p_err = math.nan
        res.kT_kinetic = math.nan
        res.steady_window = (math.nan, math.nan)
        if inside.size >= 2:
            i0, i1 = inside[0], inside[-1]
            span = t[i1] - t[i0]
            res.steady_window = (float(t[i0]), float(t[i1]))
            for w in self.wall_names:
                res.steady[w] = physics.window_pressure(t, impulse[w], self.extent, i0, i1)
            if "A" in impulse and "B" in impulse:
                res.delta_p = physics.window_delta_p(t, impulse["A"], impulse["B"],
                                                     self.extent, i0, i1)
            px = tab["px"][rows][inside]
            if inside.size >= 3 and np.isfinite(res.delta_p):
                res.delta_p_err = math.sqrt(2.0) * float(np.std(px, ddof=1)) / (self.extent * span)
            res.kT_kinetic = 2.0 * float(np.mean(tab["ke"][rows][inside])) / (self.dimension * self.N)
        res.delta_p_ci = normal_interval(res.delta_p, res.delta_p_err, n=1,
                                         method="momentum fluctuation")
        res.delta_p_theory = physics.delta_p_theory(self.N, self.m, self.g, self.L, self.dimension)

        self._blocks(t, impulse)
        half = t >= 0.5 * t[-1]
        ranges = []
        for w in ("A", "B"):
            if w not in res.running:
                continue
            p = res.running[w][half & np.isfinite(res.running[w])]
            if p.size >= 2 and np.mean(p) > 0:
                ranges.append(float((p.max() - p.min()) / p.mean()))
        res.running_range = max(ranges) if ranges else math.nan

    def _blocks(self, t, impulse):
        """Block pressures over the steady window and their correlation one round trip apart."""
        res = self.results
        width = self.round_trip / BLOCKS_PER_ROUND_TRIP
        lo, hi = res.steady_window
        res.block_time = np.array([])
        res.block = {w: np.array([]) for w in self.wall_names}
        res.periodic_memory = math.nan
        res.periodic_memory_noise = math.nan
        if not (np.isfinite(lo) and hi > lo and width > 0):
            return
        n_blocks = int(math.floor((hi - lo) / width + 1e-9))
        row_step = float(np.median(np.diff(t))) if t.size > 1 else math.inf
        if n_blocks < 1:
            return
        edges = lo + width * np.arange(n_blocks + 1)
        res.block_time = 0.5 * (edges[:-1] + edges[1:])
        for w in self.wall_names:
            cumulative = np.interp(edges, t, impulse[w])
            res.block[w] = np.diff(cumulative) / (self.extent * width)
        lag = BLOCKS_PER_ROUND_TRIP
        # the interpolated impulse between rows is a straight line: blocks
        # narrower than two row intervals would smear the oscillation away
        if n_blocks < 3 * lag or row_step > 0.5 * width:
            return
        corr = []
        for w in ("A", "B"):
            if w not in res.block:
                continue
            b = res.block[w]
            a0, a1 = b[:-lag], b[lag:]
            if np.std(a0) > 0 and np.std(a1) > 0:
                corr.append(float(np.corrcoef(a0, a1)[0, 1]))
        if corr:
            res.periodic_memory = float(np.mean(corr))
            res.periodic_memory_noise = 1.0 / math.sqrt(n_blocks - lag)

