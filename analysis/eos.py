"""The equation of state beyond the paper: the excess pressure Z - 1 against C_I (doc/eos.md).

The paper's modified equation of state ``P_B L^2 = N kT + N m g L`` leaves out
the many-body (virial) pressure of the collisions. Here it is measured: per
case the compressibility factor

    Z = P L (L - 2 r) / (N kT),   P the mean of the four walls' steady pressures,

(:func:`physics.compressibility_factor`; kT = 2 <ke> / (2 N) over the same
window), so that ``Z - 1`` is the excess over the ideal wall pressure. The mean
over the four walls removes gravity's term: P_B - P_A = N m g / L is shared
out as +- N m g / (2 L) between B and A, and walls C and D see the mean density,
so the four-wall mean differs from the C_E = 0 pressure only at second order
in m g L / kT: (m g L / kT)^2 / 24 of the ideal part (C_E / 2 = 0.025 at most
in the paper: 3e-5 of Z). Groups with m g L / kT above :data:`MAX_GRAVITY`
are left out. At C_E = 0 all four walls are equivalent and the mean is their
plain average.

Every case of one C_I (every seed, and every C_E) is one measurement of
``Z - 1`` at that C_I; their mean has a Student-t interval. Two laws are
tested against it:

- the hypothesis ``Z - 1 = C_I^2 (Z_HD(eta) - 1)``
  (:func:`physics.excess_pressure_hypothesis`; Z_HD Henderson's hard-disk
  equation of state, eta = N pi r^2 / L^2, :func:`physics.packing_fraction`);
- a free power law ``Z - 1 = a C_I^b`` fitted by weighted least squares to the
  means over C_I > 0, with the 95% interval of b (is 2 inside?).

The finding (:func:`judge_excess_pressure`, a row of
:data:`analysis.findings.CLAIMS`) holds the hypothesis at every C_I tested,
family-wise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize
from scipy import stats as _stats

import physics

from .ensemble import Group, has_steady_state
from .judging import NOT_RESOLVED, Judged, combine, levels, same, within
from .stats import Interval, bounds_text, ci_text, family_level, fmt, normal_interval, t_interval

#: the walls whose mean pressure enters Z (2D box)
WALLS_2D = ("A", "B", "C", "D")
#: family-wise confidence level of the finding (Bonferroni over the C_I tested)
FAMILY_LEVEL = 0.95


def case_pressure(c) -> float:
    """Mean of the four walls' steady pressures of one 2D case (force / length).

    nan when a wall's pressure is missing.
    """
    steady = getattr(c.pressure, "steady", None) or {}
    values = [steady.get(w, math.nan) for w in WALLS_2D]
    return float(np.mean(values)) if all(np.isfinite(values)) else math.nan


def case_excess(c) -> float:
    """``Z - 1 = P L (L - 2 r) / (N kT) - 1`` of one 2D case (-), P the four-wall mean.

    kT is the kinetic temperature over the steady window, ``2 <ke> / (2 N)``
    (:class:`analysis.pressure.WallPressure`); nan for a 3D case or without
    the four walls.
    """
    s = c.summary
    if int(s.get("dimension", 2)) != 2:
        return math.nan
    P = case_pressure(c)
    kT = getattr(c.pressure, "kT_kinetic", math.nan)
    if not (np.isfinite(P) and np.isfinite(kT) and kT > 0):
        return math.nan
    return physics.compressibility_factor(P, int(s["N"]), kT, float(s["L"]), float(s["r"])) - 1.0


def case_eta(c) -> float:
    """Packing fraction of a case, :func:`physics.packing_fraction` (-)."""
    s = c.summary
    return physics.packing_fraction(int(s["N"]), float(s["r"]), float(s["L"]))


@dataclass
class EOSPoint:
    """The excess pressure at one C_I, over every case (seeds and C_E) there.

    Attributes
    ----------
    C_I : float
    values : ndarray
        Z - 1 of each case (-).
    interval : Interval
        Their mean with its Student-t interval at the level asked (-).
    eta : float
        Packing fraction (-).
    hypothesis : float
        ``C_I^2 (Z_HD(eta) - 1)`` (-).
    n_gravities : int
        Distinct C_E among the cases.
    virial : float
        The law of the stochastic gas in the finite box,
        :func:`physics.finite_box_excess` (-); Henderson's with the box's treatment at
        C_I = 1.
    """

    C_I: float
    values: np.ndarray
    interval: Interval
    eta: float
    hypothesis: float
    n_gravities: int
    virial: float = math.nan

    @property
    def sem(self) -> float:
        """Standard error of the mean over the cases (nan with one case)."""
        v = self.values[np.isfinite(self.values)]
        return float(v.std(ddof=1) / math.sqrt(v.size)) if v.size >= 2 else math.nan


def two_d(groups: list[Group]) -> list[Group]:
    """The 2D groups (Henderson's law is for disks)."""
    return [g for g in groups if int(g.first.summary.get("dimension", 2)) == 2]


#: largest m g L / kT whose second-order share of the four-wall mean, (m g L / kT)^2 / 24
#: of Z for the ideal part, stays below 5e-4 (half the per-case noise over 250 time units)
MAX_GRAVITY = 0.1


def gravity_parameter(g: Group) -> float:
    """``m g L / kT`` of a group (its first case; kT from the kinetic energy) (-)."""
    c = g.first
    s = c.summary
    kT = getattr(c.pressure, "kT_kinetic", math.nan)
    kT = kT if np.isfinite(kT) and kT > 0 else float(s.get("v0", 1.0)) ** 2
    return float(s["m"]) * float(s.get("g", 0.0)) * float(s["L"]) / kT


def weak_gravity(groups: list[Group]) -> list[Group]:
    """The groups whose gravity leaves the four-wall mean unchanged to :data:`MAX_GRAVITY`."""
    return [g for g in groups if abs(gravity_parameter(g)) <= MAX_GRAVITY]


#: what makes two cases of one C_I the same run (a seed given twice, e.g. by two scenes)
RUN_KEYS = ("C_E", "seed", "case_seed", "start", "jitter", "preset", "N", "L", "r", "dt",
            "duration", "K", "integrator")


def distinct_cases(groups: list[Group]) -> list:
    """The cases of these groups, each run (:data:`RUN_KEYS`) once, the first kept."""
    seen, out = set(), []
    for g in groups:
        for c in g.cases:
            key = tuple(str(c.summary.get(k)) for k in RUN_KEYS)
            if key not in seen:
                seen.add(key)
                out.append(c)
    return out


def eos_points(groups: list[Group], level: float = 0.95) -> list[EOSPoint]:
    """One :class:`EOSPoint` per C_I of the 2D groups, C_I rising, intervals at ``level``."""

    groups = weak_gravity(two_d(groups))
    points = []
    for ci in levels(g.C_I for g in groups):
        members = [g for g in groups if same(g.C_I, ci)]
        cases = distinct_cases(members)
        values = np.array([case_excess(c) for c in cases], dtype=float)
        eta = case_eta(cases[0])
        s = cases[0].summary
        points.append(EOSPoint(ci, values, t_interval(values, level), eta,
                               physics.excess_pressure_hypothesis(ci, eta),
                               len(levels(g.C_E for g in members)),
                               physics.finite_box_excess(ci, int(s["N"]), float(s["r"]),
                                                         float(s["L"]))))
    return points


@dataclass
class PowerLaw:
    """``Z - 1 = a C_I^b`` fitted to the means over C_I > 0.

    Attributes
    ----------
    a, b : Interval
        The coefficients with their intervals (normal, from the weighted
        least-squares covariance with each mean's own standard error).
    chi2 : float
        Sum of squared normalised residuals.
    dof : int
        Points minus 2.
    p_value : float
        Probability of a chi2 this large if the power law holds (nan at dof 0).
    """

    a: Interval
    b: Interval
    chi2: float
    dof: int
    p_value: float


def fit_power_law(C_I, y, sigma, level: float = 0.95) -> PowerLaw:
    """Weighted least-squares fit of ``y = a C_I^b`` with known standard errors ``sigma``.

    Parameters
    ----------
    C_I, y, sigma : array_like
        C_I > 0, the mean excess pressure there and its standard error;
        points with a nan or a non-positive ``sigma`` are dropped.
    level : float
        Level of the intervals of a and b.

    Returns
    -------
    PowerLaw
        Undefined intervals (nan) with fewer than two points.
    """
    x, y, s = (np.asarray(v, dtype=float) for v in (C_I, y, sigma))
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(s) & (s > 0) & (x > 0)
    x, y, s = x[ok], y[ok], s[ok]
    nan = Interval(math.nan, math.nan, math.nan, int(x.size), "weighted least squares")
    if x.size < 2 or np.unique(x).size < 2:
        return PowerLaw(nan, nan, math.nan, 0, math.nan)
    # start from the straight line through the logarithms of the positive points
    pos = y > 0
    if pos.sum() >= 2 and np.unique(x[pos]).size >= 2:
        b0, la0 = np.polyfit(np.log(x[pos]), np.log(y[pos]), 1)
        p0 = [math.exp(la0), b0]
    else:
        p0 = [float(np.max(np.abs(y))) or 1.0, 2.0]
    try:
        popt, pcov = optimize.curve_fit(lambda c, a, b: a * c**b, x, y, p0=p0, sigma=s,
                                        absolute_sigma=True, maxfev=10000)
    except (RuntimeError, ValueError):
        return PowerLaw(nan, nan, math.nan, 0, math.nan)
    err = np.sqrt(np.diag(pcov))
    chi2 = float(np.sum(((y - popt[0] * x ** popt[1]) / s) ** 2))
    dof = int(x.size) - 2
    p = float(_stats.chi2.sf(chi2, dof)) if dof > 0 else math.nan
    a = normal_interval(float(popt[0]), float(err[0]), level, n=int(x.size),
                        method="weighted least squares")
    b = normal_interval(float(popt[1]), float(err[1]), level, n=int(x.size),
                        method="weighted least squares")
    return PowerLaw(a, b, chi2, dof, p)


def power_law_of(points: list[EOSPoint], level: float = 0.95) -> PowerLaw:
    """:func:`fit_power_law` over the points at C_I > 0 with a standard error."""
    pts = [p for p in points if p.C_I > 0]
    return fit_power_law([p.C_I for p in pts], [p.interval.value for p in pts],
                         [p.sem for p in pts], level)


#: the C_I range of the two-term fit: relaxed in the paper's window (C_I = 0.1 is
#: not, doc/eos.md) and where the neglected O(eta^3) terms stay below the noise
TWO_TERM_RANGE = (0.3, 0.7)


@dataclass
class TwoTerm:
    """``Z - 1 = c1 C_I^2 + c3 C_I^6`` fitted by weighted least squares (doc/eos.md).

    Attributes
    ----------
    c1, c3 : Interval
        Coefficients with normal intervals from the covariance (each mean's own
        standard error); the virial law predicts ``2 eta`` and ``(25/8) eta^2``.
    chi2 : float
    dof : int
    """

    c1: Interval
    c3: Interval
    chi2: float
    dof: int


def fit_two_term(C_I, y, sigma, level: float = 0.95) -> TwoTerm:
    """Weighted linear least squares of ``y = c1 C_I^2 + c3 C_I^6``; nan below 2 points."""
    x, y, s = (np.asarray(v, dtype=float) for v in (C_I, y, sigma))
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(s) & (s > 0)
    x, y, s = x[ok], y[ok], s[ok]
    nan = Interval(math.nan, math.nan, math.nan, int(x.size), "weighted least squares")
    if np.unique(x).size < 2:
        return TwoTerm(nan, nan, math.nan, 0)
    design = np.column_stack([x**2, x**6]) / s[:, None]
    coef, *_ = np.linalg.lstsq(design, y / s, rcond=None)
    cov = np.linalg.inv(design.T @ design)
    chi2 = float(np.sum((design @ coef - y / s) ** 2))
    c1, c3 = (normal_interval(float(coef[i]), math.sqrt(cov[i, i]), level, n=int(x.size),
                              method="weighted least squares") for i in (0, 1))
    return TwoTerm(c1, c3, chi2, int(x.size) - 2)


def two_term_of(points: list[EOSPoint], level: float = 0.95) -> TwoTerm:
    """:func:`fit_two_term` over the points in :data:`TWO_TERM_RANGE`."""
    lo, hi = TWO_TERM_RANGE
    pts = [p for p in points if lo - 1e-9 <= p.C_I <= hi + 1e-9]
    return fit_two_term([p.C_I for p in pts], [p.interval.value for p in pts],
                        [p.sem for p in pts], level)


def two_term_text(fit: TwoTerm, eta: float) -> str:
    """The two coefficients with their intervals, against the virial law's."""
    if not fit.c1.defined:
        return (f"c1 C_I^2 + c3 C_I^6: fewer than two C_I in {TWO_TERM_RANGE[0]:g}-"
                f"{TWO_TERM_RANGE[1]:g} with an interval")
    return (f"Z - 1 = c1 C_I^2 + c3 C_I^6 over C_I {TWO_TERM_RANGE[0]:g}-{TWO_TERM_RANGE[1]:g} "
            f"(95%): c1 = {ci_text(fit.c1, '.4f')} vs 2 eta = {fmt(2 * eta, '.4f')}, "
            f"c3 = {ci_text(fit.c3, '.4f')} vs (25/8) eta^2 = "
            f"{fmt(physics.HENDERSON_SERIES[1] * eta**2, '.4f')} (chi2/dof = "
            f"{fmt(fit.chi2, '.3g')}/{fit.dof})")


# --------------------------------------------------------------------------
# the finding


NOT_JUDGED = "not judged (C_I = 0: no steady state)"


def judged(p: EOSPoint) -> bool:
    """Whether the finding judges a C_I: only where the gas reaches a steady state
    (:func:`analysis.ensemble.has_steady_state`, as for P_B - P_A)."""
    return has_steady_state(p.C_I)


def points_level(points: list[EOSPoint]) -> float:
    """Per-C_I level of a family-wise 95% over the C_I judged (Bonferroni)."""
    return family_level(sum(judged(p) for p in points), FAMILY_LEVEL)


#: the margin of the law: Z - 1 within this fraction of it (the terms it neglects, doc/eos.md)
EOS_REL_MARGIN = 0.05
#: and at least this much absolute (the size of its neglected wall term at C_I = 1)
EOS_ABS_MARGIN = 0.002


def margin_of(value: float) -> float:
    """The margin around a law's value of Z - 1 (:data:`EOS_REL_MARGIN`, :data:`EOS_ABS_MARGIN`)."""
    return max(EOS_REL_MARGIN * abs(value), EOS_ABS_MARGIN)


def point_verdict(p: EOSPoint, law: str = "virial") -> str:
    """A law at one C_I: the interval inside law +- margin reproduced, outside it not
    reproduced, else not resolved (:func:`margin_of`).

    ``law`` is the attribute of the point holding the law's value
    (``"hypothesis"``, ``"virial"``).
    """

    value = getattr(p, law)
    m = margin_of(value)
    return within(p.interval, value - m, value + m)


def eos_scope(groups: list[Group]) -> list[list[Group]]:
    """The 2D groups as one item (the finding is about all of them), none without any."""
    g2 = two_d(groups)
    return [g2] if g2 else []


def evidence(points: list[EOSPoint], level: float) -> tuple[list, list]:
    """The finding's table: one row per C_I."""
    header = ["C_I", "cases", "C_E values", f"Z - 1 [{100 * level:.2f}% t]",
              "C_I^2 (Z_HD - 1)", "measured / hypothesis", "verdict",
              "finite-box law (margin)", "measured / finite-box law", "verdict"]
    rows = []
    for p in points:
        ci = p.interval
        ratio = ci.value / p.hypothesis if p.hypothesis > 0 else math.nan
        vratio = ci.value / p.virial if p.virial > 0 else math.nan
        ok = judged(p)
        rows.append([f"{p.C_I:g}", str(ci.n), str(p.n_gravities), ci_text(ci, ".4f"),
                     fmt(p.hypothesis, ".4f"), fmt(ratio, ".3f"),
                     point_verdict(p, "hypothesis") if ok else NOT_JUDGED,
                     fmt(p.virial, ".4f"), fmt(vratio, ".3f"),
                     point_verdict(p, supported_law(p)) if ok else NOT_JUDGED])
    return header, rows


def henderson_text(points: list[EOSPoint], level: float) -> str:
    """Z - 1 at C_I = 1 against Henderson, or why there is none."""

    one = [p for p in points if same(p.C_I, 1.0)]
    if not one:
        return "no C_I = 1 case for Henderson"
    p = one[0]
    return (f"Z-1 at C_I=1 {ci_text(p.interval, '.4f')} vs Henderson {fmt(p.hypothesis, '.4f')} "
            f"(eta = {fmt(p.eta, '.4f')})")


def ratio_text(points: list[EOSPoint]) -> str:
    """Range of measured / hypothesis over 0 < C_I < 1."""
    r = [p.interval.value / p.hypothesis for p in points
         if 0 < p.C_I < 1 and p.hypothesis > 0 and np.isfinite(p.interval.value)]
    if not r:
        return "no 0 < C_I < 1"
    return f"(Z-1) / [C_I^2 (Z_HD-1)] = {min(r):.3f}-{max(r):.3f} at 0 < C_I < 1"


def law_text(law: PowerLaw) -> str:
    """b with its interval and the power law's goodness of fit."""
    if not law.b.defined:
        return "b: fewer than two C_I > 0 with an interval"
    fit = f"chi2/dof = {fmt(law.chi2, '.3g')}/{law.dof}" + (
        f", p = {fmt(law.p_value, '.2g')}" if np.isfinite(law.p_value) else "")
    return (f"b = {fmt(law.b.value, '.3f')} {bounds_text(law.b, '.3f')}, "
            f"a = {fmt(law.a.value, '.4f')} {bounds_text(law.a, '.4f')} "
            f"({fit})")


def supported_law(p: EOSPoint) -> str:
    """The law a point is judged by: the stochastic gas's second-order virial law below
    C_I = 1, Henderson's hard-disk equation of state at C_I = 1 (where the hypothesis
    C_I^2 (Z_HD - 1) is Z_HD - 1 itself)."""
    return "virial"


def judge_excess_pressure(members: list[Group], groups, level: float = 0.95):
    """The finding: the excess pressure follows the stochastic virial law (Henderson at
    C_I = 1) at every C_I tested, family-wise over the C_I (``level``, the driver's level
    over items, is not used: the finding is one item of m C_I).

    Returns
    -------
    analysis.findings.Judged
        The verdict, its lines, and the Finding's ``summary``, ``evidence``
        and ``protocol``.
    """

    points = eos_points(members)
    level = points_level(points)
    points = eos_points(members, level)
    law = power_law_of(points)
    verdicts = [point_verdict(p, supported_law(p)) for p in points if judged(p)]
    verdict = combine(verdicts)
    positive = [p for p in points if p.C_I > 0]
    lines = [f"C_I = {p.C_I:g}: Z - 1 = {ci_text(p.interval, '.4f')}, C_I^2 (Z_HD - 1) = "
             f"{fmt(p.hypothesis, '.4f')} -> {point_verdict(p, 'hypothesis')} (the simple scaling)"
             for p in points]
    lines.append(f"power law a C_I^b over C_I > 0 (95%): {law_text(law)}")
    lines += [f"C_I = {p.C_I:g}: the finite-box law = {fmt(p.virial, '.4f')} +- "
              f"{fmt(margin_of(p.virial), '.2g')} -> "
              f"{point_verdict(p, 'virial') if judged(p) else NOT_JUDGED}" for p in points]
    if points:
        lines.append(two_term_text(two_term_of(eos_points(members)), points[0].eta))
    lines.append(henderson_text(points, level))
    henderson_at = len(lines) - 1
    strong = [g for g in members if abs(gravity_parameter(g)) > MAX_GRAVITY]
    if strong:
        lines.append(f"left out, m g L / kT > {MAX_GRAVITY:g} (gravity's second-order term): "
                     + ", ".join(g.label for g in strong))
    if len(positive) < 2:
        verdict = NOT_RESOLVED
        lines.append("fewer than two C_I > 0: the law in C_I cannot be tested")
    details = "; ".join([law_text(law).split(", a =")[0], ratio_text(points),
                         two_term_text(two_term_of(eos_points(members)),
                                       points[0].eta).split(" (95%): ")[-1].split(", c3")[0]
                         if points else "", henderson_text(points, level)])
    lines.insert(henderson_at + 1, f"in short: {details}")
    # the first screen: measured / the law over the C_I judged, and b
    ratios = [p.interval.value / getattr(p, supported_law(p)) for p in points
              if judged(p) and getattr(p, supported_law(p)) > 0]
    summary = (f"(Z - 1) / law {fmt(min(ratios), '.3f')} to {fmt(max(ratios), '.3f')} over "
               f"{len(ratios)} C_I; b = {fmt(law.b.value, '.3f')}" if ratios else details)
    seeds = "/".join(str(int(n)) for n in levels(g.n_seeds for g in members))
    windows = sorted({tuple(c.pressure.steady_window) for g in members for c in g.cases
                      if getattr(c, "pressure", None) is not None})
    shown = ", ".join(f"{fmt(a, 'g')}-{fmt(b, 'g')}" for a, b in windows)
    protocol = (f"{sum(len(p.values) for p in points)} cases, {seeds} seeds per case, "
                f"steady window{'s' if len(windows) > 1 else ''} {shown}; "
                "intervals Student t at "
                f"{100 * level:.2f}% each (family-wise 95% over "
                f"{sum(map(judged, points))} C_I > 0)")
    return Judged(verdict, lines, summary=summary, evidence=evidence(points, level),
                  protocol=protocol)


EOS_RULE = """per C_I, Z - 1 = P L (L - 2r) / (N kT) - 1 (P the mean of the four walls' steady
              pressures, kT = <ke> / N) over every steady case there (seeds and C_E),
              Student-t interval at the family-wise 95% level (Bonferroni over the m C_I
              judged: each at 1 - 0.05/m): inside the finite-box law +- max(5% of it, 0.002)
              at every C_I -> reproduced; outside it at one C_I -> not reproduced; else, or
              fewer than two C_I > 0, not resolved. Also given: the simple scaling
              C_I^2 (Z_HD - 1) per C_I and the free power law a C_I^b (weighted least
              squares, 95%)"""
EOS_CLAIM = """Beyond the paper: the many-body term the modified equation of state leaves out.
               The excess wall pressure Z - 1 follows the stochastic gas's law in the finite
               box: the hard-disk virial series with each Mayer bond weighted by the chance
               C_I^2 that a pair interacts, at the bulk density that the walls' adsorption
               leaves in the accessible square of side L - 2r; at C_I = 1 Henderson's
               hard-disk equation of state (Mol. Phys. 30, 971 (1975)) with the same
               treatment of the box"""
EOS_MARGIN = "law +- max(5%, 0.002): the terms the law neglects (doc/eos.md)"
EOS_SHORT = "beyond: Z - 1 = finite-box law"
EOS_PAPER = "not in the paper (its modified EOS has no virial term)"
