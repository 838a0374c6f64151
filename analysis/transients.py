"""The transients of the lattice start, their decay against kinetic theory, and the
steady-state gate (pure analysis: NumPy and SciPy on the rows of walls.csv).

The start (doc/model.md 1) is a lattice of uniform density with every velocity component
+v0 or -v0. Two things relax from it, and both are read from every row of walls.csv:

- the gas's momentum p_x (column ``px``): under gravity the uniform start is not the
  barometric state, so the whole gas moves, the same way in every seed (the seeds share
  the lattice); its mean over seeds is that shared motion. It biases a window's
  P_B - P_A by -Delta p_x / (L Delta t) (the momentum identity). At C_E = 0 the ensemble
  is symmetric and the mean is 0 at every t.
- the velocity distribution: the excess kurtosis of v_x, from the moments ``sum_vx`` ...
  ``sum_vx4`` (doc/compute_velocity_moments.md), about -2 at the start and
  :func:`relaxed_kurtosis` (about 0) once Maxwellian.

Only interacting contacts relax them: at C_I = 0 nothing does (at C_E > 0 gravity alone
slowly mixes the |v_x|). Kinetic theory gives the rate of interacting contacts per
particle, :func:`physics.interacting_collision_rate`; time times that rate, or the measured
count ``2 contacts_resolved / N``, is the number of interacting collisions per particle, the
clock on which the relaxations of all C_I should coincide.

Entry points: :func:`group_transient` (everything per group, cached on the group),
:func:`steady_state` (the gate) and :func:`collisions_before_window`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

import physics

from .stats import Interval, t_bounds, t_interval

#: the kurtosis margin of the gate: the v_x distribution counts as relaxed when the 95%
#: band of its mean excess kurtosis lies within this of :func:`relaxed_kurtosis`. A
#: Gram-Charlier density of excess kurtosis 0.1 fitted by a Maxwellian (50 bins over
#: +-4 sqrt(kT / m)) gives 1 - R^2 = 6e-5, far below the R^2 differences the paper
#: discusses (0.01 and more); its deficit from the start's -2 is 5%
KURTOSIS_MARGIN = 0.1
#: e-folds of the kurtosis's deficit the gate asks for before the window: the window
#: must start at least this many upper-bound 1/e times after t = 0 (e^-4 of the
#: start's deficit of 2 is 0.037, below KURTOSIS_MARGIN if the tail is exponential)
E_FOLDS = 4.0
#: the momentum margin of the gate, in units of sqrt(N m kT), one run's own thermal
#: fluctuation of p_x (20 in the paper's box): a shared motion within it over the
#: window biases the window's P_B - P_A by at most 2 M / (L Delta t) (0.004 in the
#: paper's box over 250-500, 16% of N m g / L at C_E = 0.05 as a bound; the bias is
#: the motion's change over the window, not its size)
MOMENTUM_MARGIN = 0.5
#: block length for the settle time of the shared motion (time units): a quarter of the
#: round trip 2 (L - 2r) / v0 of the paper's box, so its oscillation is resolved
SETTLE_BLOCK = 10.0


def excess_kurtosis(s1, s2, s3, s4, n: int) -> np.ndarray:
    """Excess kurtosis of a sample of n values from its power sums S_k = sum x^k (-).

    ``mu_4 / mu_2^2 - 3`` with the central moments of the sample (divided by n).
    """
    m1, m2, m3, m4 = (np.asarray(s, dtype=float) / n for s in (s1, s2, s3, s4))
    mu2 = m2 - m1**2
    mu4 = m4 - 4.0 * m1 * m3 + 6.0 * m1**2 * m2 - 3.0 * m1**4
    with np.errstate(divide="ignore", invalid="ignore"):
        return mu4 / mu2**2 - 3.0


def relaxed_kurtosis(N: int) -> float:
    """Expected sample excess kurtosis of v_x of N relaxed particles (-).

    -6 / (N + 1), the bias of the sample estimator for N Gaussian values, plus
    -3 / (N + 1), the kurtosis of one component on the sphere of fixed kinetic energy
    of N particles in 2D (-6 / (2N + 2)): -9 / (N + 1), -0.022 for N = 400.
    """
    return -9.0 / (N + 1)


def case_series(walls: dict, N: int) -> dict | None:
    """The series of one case the transients need, or None without the moment columns.

    Returns
    -------
    dict
        ``t`` (time), ``px`` (mass length / time), ``kx``, ``ky`` (excess kurtosis of v_x,
        v_y, -), ``coll`` (interacting collisions per particle since t = 0,
        2 contacts_resolved / N; nan without fix nve/subcycle's counts), one value per
        row of walls.csv.
    """
    if "sum_vx4" not in walls:
        return None
    kx = excess_kurtosis(walls["sum_vx"], walls["sum_vx2"], walls["sum_vx3"], walls["sum_vx4"], N)
    ky = excess_kurtosis(walls["sum_vy"], walls["sum_vy2"], walls["sum_vy3"], walls["sum_vy4"], N)
    if "contacts_resolved" in walls:
        coll = 2.0 * np.asarray(walls["contacts_resolved"], dtype=float) / N
    else:
        coll = np.full(len(kx), np.nan)
    return {"t": np.asarray(walls["time"], dtype=float),
            "px": np.asarray(walls["px"], dtype=float), "kx": kx, "ky": ky, "coll": coll}


@dataclass
class Transient:
    """The transients of one group (one (C_E, C_I) over its seeds).

    Attributes
    ----------
    t : ndarray
        Row times (time), common to the seeds.
    px, px_lo, px_hi : ndarray
        Mean over seeds of p_x and its 95% Student-t band (mass length / time).
    kx, kx_lo, kx_hi : ndarray
        Mean over seeds of the excess kurtosis of v_x and its band (-).
    coll : ndarray
        Mean over seeds of the interacting collisions per particle since t = 0 (-).
    kurtosis_eq : float
        :func:`relaxed_kurtosis`.
    tau : Interval
        1/e time of the kurtosis (time): when (K - K_eq) / (K(0) - K_eq) reaches 1/e,
        with its jackknife 95% interval over seeds; nan at C_I = 0.
    tau_collisions : Interval
        Measured interacting collisions per particle at that time (-).
    rate_theory : float
        :func:`physics.interacting_collision_rate` at kT = m v0^2 (1 / time).
    rate : Interval
        Measured interacting collisions per particle per time unit over the steady
        window, t over seeds (1 / time).
    settle : float
        End of the last block of :data:`SETTLE_BLOCK` whose family-wise band of mean
        p_x excludes 0 (time): 0 if none does, inf if the last block does.
    steady_window : (float, float)
    notes : list of str
    """

    t: np.ndarray
    px: np.ndarray
    px_lo: np.ndarray
    px_hi: np.ndarray
    kx: np.ndarray
    kx_lo: np.ndarray
    kx_hi: np.ndarray
    coll: np.ndarray
    kurtosis_eq: float
    tau: Interval
    tau_collisions: Interval
    rate_theory: float
    rate: Interval
    settle: float
    steady_window: tuple
    n_seeds: int
    notes: list = field(default_factory=list)

    @property
    def rate_rel_diff(self) -> float:
        """Measured over theory rate minus 1 (-)."""
        if self.rate_theory > 0 and np.isfinite(self.rate.value):
            return self.rate.value / self.rate_theory - 1.0
        return math.nan


def _band(a: np.ndarray):
    n = a.shape[0]
    mean = a.mean(axis=0)
    if n < 2:
        return mean, np.full_like(mean, np.nan), np.full_like(mean, np.nan)
    lo, hi = t_bounds(mean, a.std(axis=0, ddof=1) / math.sqrt(n), n - 1)
    return mean, lo, hi


#: range of the deficit fraction over which its logarithm is fitted by a line around 1/e
DEFICIT_RANGE = (0.15, 0.7)


def e_fold_time(t: np.ndarray, k: np.ndarray, k_eq: float) -> float:
    """Time at which the deficit D = (k - k_eq) / (k[0] - k_eq) of a relaxing series
    reaches 1/e (time); nan if it does not get there.

    The relaxation from the lattice is not one exponential (it starts late: the
    lattice's first contacts are head-on, and swap velocities), so a fitted
    exponential depends on the range fitted. Instead ln D is fitted by a straight line
    over the rows with D in :data:`DEFICIT_RANGE` up to the first row below its lower
    end, and the line's 1/e crossing is returned: no model of the whole curve, and no
    first crossing of a noisy curve (which comes early).
    """
    d = (k - k_eq) / (k[0] - k_eq)
    lo, hi = DEFICIT_RANGE
    below = np.nonzero(d < lo)[0]
    end = below[0] if below.size else len(d)
    sel = np.nonzero((d[:end] > lo) & (d[:end] < hi))[0]
    if sel.size < 3 or not (d[:end] < math.exp(-1.0)).any():
        return math.nan
    b, a = np.polyfit(t[sel], np.log(d[sel]), 1)
    if not b < 0:
        return math.nan
    return float((-1.0 - a) / b)


def _jackknife(values: np.ndarray, full: float, level: float = 0.95) -> Interval:
    """Jackknife interval of an estimator from its leave-one-out values."""
    n = len(values)
    ok = values[np.isfinite(values)]
    if n < 2 or not np.isfinite(full) or ok.size < n:
        return Interval(full, math.nan, math.nan, n, "jackknife")
    se = math.sqrt((n - 1) / n * np.sum((ok - ok.mean()) ** 2))
    lo, hi = t_bounds(full, se, n - 1, level)
    return Interval(full, float(lo), float(hi), n, "jackknife")


def settle_time(t: np.ndarray, px: np.ndarray, block: float = SETTLE_BLOCK) -> float:
    """End of the last block of ``block`` time units whose mean p_x over seeds has a
    family-wise 95% band (Bonferroni over the blocks) that excludes 0 (time).

    ``px`` is seeds x rows. 0 if no block excludes 0 (no shared motion resolved); inf
    if the last one does (the motion does not settle within the run); nan with fewer
    than 2 seeds.
    """
    n = px.shape[0]
    if n < 2:
        return math.nan
    edges = np.arange(0.0, t[-1] + 0.5 * block, block)
    k = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(edges) - 1)
    nb = int(k.max()) + 1
    per = np.vstack([np.bincount(k, weights=row, minlength=nb) / np.bincount(k, minlength=nb)
                     for row in px])
    lo, hi = t_bounds(per.mean(axis=0), per.std(axis=0, ddof=1) / math.sqrt(n), n - 1,
                      1.0 - 0.05 / nb)
    out = np.nonzero((lo > 0) | (hi < 0))[0]
    if out.size == 0:
        return 0.0
    if out[-1] == nb - 1:
        return math.inf
    return float(min(edges[out[-1]] + block, t[-1]))


def _series(group) -> list[dict]:
    return [getattr(c, "transient", None) for c in group.cases]


def group_transient(group) -> Transient | None:
    """The transients of ``group`` (:class:`analysis.ensemble.Group`), computed once and
    kept on it; None if a case lacks the moment columns of walls.csv."""
    cached = getattr(group, "_transient", None)
    if cached is not None:
        return cached
    series = _series(group)
    if not series or any(s is None for s in series):
        return None
    rows = min(len(s["t"]) for s in series)
    t = series[0]["t"][:rows]
    if any(not np.allclose(s["t"][:rows], t) for s in series):
        return None
    first = group.first.summary
    N, m, v0 = int(first["N"]), float(first["m"]), float(first.get("v0", 1.0))
    r, L = float(first["r"]), float(first["L"])
    px = np.vstack([s["px"][:rows] for s in series])
    kx = np.vstack([s["kx"][:rows] for s in series])
    coll = np.vstack([s["coll"][:rows] for s in series])
    px_mean, px_lo, px_hi = _band(px)
    kx_mean, kx_lo, kx_hi = _band(kx)
    k_eq = relaxed_kurtosis(N)
    n = px.shape[0]
    notes = []
    window = first.get("steady_window") or (0.5 * t[-1], t[-1])
    t0, t1 = float(window[0]), float(window[1])
    if group.C_I > 0:
        tau = e_fold_time(t, kx_mean, k_eq)
        loo = np.array([e_fold_time(t, np.delete(kx, i, axis=0).mean(axis=0), k_eq)
                        for i in range(n)]) if n > 1 else np.array([])
        tau_i = _jackknife(loo, tau)
        c_at = float(np.interp(tau, t, coll.mean(axis=0))) if np.isfinite(tau) else math.nan
        loo_c = np.array([np.interp(loo[i], t, np.delete(coll, i, axis=0).mean(axis=0))
                          if np.isfinite(loo[i]) else math.nan for i in range(len(loo))])
        tau_c = _jackknife(loo_c, c_at)
        if not np.isfinite(tau):
            notes.append("the kurtosis does not reach 1/e of its start's deficit within the run")
    else:
        tau_i = Interval(math.nan, math.nan, math.nan, n, "none: C_I = 0, no collisions")
        tau_c = Interval(math.nan, math.nan, math.nan, n, "none: C_I = 0, no collisions")
    rate_theory = physics.interacting_collision_rate(N, r, L, group.C_I, m * v0 * v0, m)
    i0, i1 = int(np.searchsorted(t, t0 - 1e-9)), int(np.searchsorted(t, t1 - 1e-9))
    i1 = min(i1, rows - 1)
    if np.isfinite(coll).all() and t[i1] > t[i0]:
        rate = t_interval((coll[:, i1] - coll[:, i0]) / (t[i1] - t[i0]))
    else:
        rate = Interval(math.nan, math.nan, math.nan, n, "no contact counts")
    tr = Transient(t, px_mean, px_lo, px_hi, kx_mean, kx_lo, kx_hi, coll.mean(axis=0), k_eq,
                   tau_i, tau_c, rate_theory, rate, settle_time(t, px), (t0, t1), n, notes)
    tr._px, tr._kx, tr._coll = px, kx, coll  # per seed, for the gate
    group._transient = tr
    return tr


def collisions_before_window(group) -> tuple[float, Interval]:
    """Interacting collisions per particle before the group's steady window starts.

    Returns
    -------
    (float, Interval)
        The mean over seeds of the measured count ``2 contacts_resolved / N`` at the
        window's start, and its 95% Student-t interval over seeds. Without contact
        counts (fix nve) or moment columns: the kinetic-theory rate times the start
        (:func:`physics.interacting_collision_rate`), with an undefined interval.
    """
    tr = group_transient(group)
    first = group.first.summary
    window = first.get("steady_window") or (0.5 * float(first["duration"]),
                                            float(first["duration"]))
    t0 = float(window[0])
    if tr is not None and np.isfinite(tr._coll).all():
        i0 = int(np.searchsorted(tr.t, t0 - 1e-9))
        ci = t_interval(tr._coll[:, i0])
        return ci.value, ci
    rate = physics.interacting_collision_rate(int(first["N"]), float(first["r"]),
                                              float(first["L"]), group.C_I,
                                              float(first["m"]) * float(first.get("v0", 1.0))**2,
                                              float(first["m"]))
    return rate * t0, Interval(rate * t0, math.nan, math.nan, 0, "kinetic theory x t")


def steady_state(group) -> tuple[bool, str]:
    """Whether the group's steady window (``summary.json`` ``steady_window``, usually
    250-500) is clear of the start's transient: ``(passes, reason)``.

    Call it for every finding that needs a steady state; ``reason`` is one line for the
    report, with the numbers. The test, all of which must hold:

    1. C_I > 0 (at C_I = 0 nothing relaxes the start).
    2. The velocity distribution has relaxed before the window: the window starts at
       least :data:`E_FOLDS` 1/e times of the kurtosis (the upper bound of
       ``Transient.tau``'s interval; the value with one seed) after t = 0.
    3. It stays relaxed in the window: the mean over seeds of the excess kurtosis of v_x
       over the window lies within :data:`KURTOSIS_MARGIN` of :func:`relaxed_kurtosis`.
    4. No shared motion in the window: in each half of the window the mean over seeds
       of p_x averaged over the half lies within +-:data:`MOMENTUM_MARGIN` sqrt(N m kT) of
       0, its steady value (also under gravity: the barometric state does not move). Not
       tested with one seed (one run's p_x is its own thermal fluctuation, not a shared
       motion).

    Tests 3 and 4 judge the means, not their bands: with few seeds a band is wide, and one
    that only reaches past the margin shows no transient. The reason gives the bands (the
    95% band of the kurtosis, the 97.5% band of each half's p_x).

    Parameters
    ----------
    group : analysis.ensemble.Group
        One (C_E, C_I) over its seeds; its cases carry the series of
        :func:`case_series` (``CaseResult.transient``).

    Returns
    -------
    (bool, str)
        True and "steady: ..." if the window passes; False and the first failed test.
        A case without the velocity moments in walls.csv fails ("no velocity moments").
    """
    if not group.C_I > 1e-12:
        return False, ("not steady: C_I = 0, no collisions relax the lattice start (every "
                       "|v_x| stays v0 but for gravity)")
    tr = group_transient(group)
    if tr is None:
        return False, "not steady: walls.csv has no velocity moments (sum_vx ... sum_vx4)"
    first = group.first.summary
    N, m, v0 = int(first["N"]), float(first["m"]), float(first.get("v0", 1.0))
    t0, t1 = tr.steady_window
    before, _ = collisions_before_window(group)
    tau_hi = tr.tau.hi if tr.tau.defined else tr.tau.value
    if not np.isfinite(tau_hi) or t0 < E_FOLDS * tau_hi:
        tau_text = (f"{tr.tau.value:.3g} [{tr.tau.lo:.3g}, {tr.tau.hi:.3g}]" if tr.tau.defined
                    else f"{tr.tau.value:.3g}")
        return False, (f"not steady: {before:.3g} interacting collisions per particle before "
                       f"t = {t0:g}; the kurtosis of v_x relaxes with 1/e time {tau_text}, so "
                       f"the window starts {t0 / tau_hi:.2g} of them after t = 0, fewer than "
                       f"{E_FOLDS:g}")
    sel = (tr.t >= t0) & (tr.t <= t1)
    kwin = tr._kx[:, sel].mean(axis=1)
    if tr.n_seeds >= 2:
        ki = t_interval(kwin)
        k_lo, k_hi = ki.lo, ki.hi
        k_text = f"{ki.value:+.3f} [{ki.lo:+.3f}, {ki.hi:+.3f}]"
    else:
        k_lo = k_hi = float(kwin[0])
        k_text = f"{k_lo:+.3f} (one seed)"
    head = (f"{before:.3g} interacting collisions per particle before t = {t0:g}, "
            f"{t0 / tau_hi:.3g} 1/e times of the kurtosis; its mean over the window {k_text}")
    # judged on the means: with few seeds the bands are wide, and a band that only reaches
    # past the margin shows no transient (the bands are reported)
    k_mean = float(np.mean(kwin))
    if abs(k_mean - tr.kurtosis_eq) > KURTOSIS_MARGIN:
        return False, (f"not steady: {head}, not within {tr.kurtosis_eq:+.3f} +- "
                       f"{KURTOSIS_MARGIN:g} (relaxed)")
    if tr.n_seeds < 2:
        return True, f"steady: {head} (one seed: the shared motion is not tested)"
    margin = MOMENTUM_MARGIN * math.sqrt(N * m * m * v0 * v0)
    mid = 0.5 * (t0 + t1)
    parts = []
    for a, b in ((t0, mid), (mid, t1)):
        sel = (tr.t >= a) & (tr.t <= b)
        pi = t_interval(tr._px[:, sel].mean(axis=1), level=1.0 - 0.05 / 2)
        parts.append(f"{a:g}-{b:g}: {pi.value:+.2f} [{pi.lo:+.2f}, {pi.hi:+.2f}]")
        if abs(pi.value) > margin:
            return False, (f"not steady: {head}; mean p_x over {parts[-1]} not within +-"
                           f"{margin:.3g} (the shared motion)")
    return True, f"steady: {head}; mean p_x {'; '.join(parts)}, within +-{margin:.3g}"
