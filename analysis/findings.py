"""The paper's findings (doc/model.md 2) checked against a run: reproduced, not reproduced, not resolved.

Each check states the paper's claim, the numbers of this run that decide
it with their uncertainty, and a verdict by a fixed rule (the ``rule`` text
of each finding, printed in the report):

- a claim is *reproduced* only when the run's interval lies on the claim's
  side of its threshold (or inside its tolerance band);
- *not reproduced* when the interval lies entirely on the other side;
- *not resolved* otherwise, and whenever the data cannot decide it: no
  dumps, a window too short, too few samples for even a perfect Maxwellian
  to reach the R^2 in question, fewer seeds than a comparison needs.

A finding over several cases is reproduced when it is reproduced in every
case it is about, not reproduced when it fails in at least one, and not
resolved otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import theory
from .ensemble import Group
from .stats import Interval, slope_interval, weighted_slope_interval

REPRODUCED = "reproduced"
NOT_REPRODUCED = "not reproduced"
NOT_RESOLVED = "not resolved"

#: the paper's relative energy error after 5e7 steps at C_I = 0 (0.0005 %)
PAPER_ENERGY_ERROR = 5e-6
PAPER_DURATION = 500.0
#: round-off bound for the exact momentum identity (values written with repr)
IDENTITY_TOLERANCE = 1e-8
#: a velocity distribution is judged only after this many mean free times
RELAXATION_FREE_TIMES = 3.0


@dataclass
class Finding:
    """One claim of the paper and what this run says about it.

    Attributes
    ----------
    key : str
        Short identifier (``"delta_p"``, ``"r2_high"``, ...).
    claim : str
        The paper's claim, in its words where possible.
    paper : str
        The paper's number(s).
    ours : list of str
        This run's numbers, one entry per case group it is about.
    verdict : str
        ``reproduced``, ``not reproduced`` or ``not resolved``.
    rule : str
        How the verdict follows from the numbers.
    """

    key: str
    claim: str
    paper: str
    ours: list = field(default_factory=list)
    verdict: str = NOT_RESOLVED
    rule: str = ""


def combine(verdicts: list[str]) -> str:
    """All reproduced -> reproduced; any not reproduced -> not reproduced; else not resolved."""
    if not verdicts:
        return NOT_RESOLVED
    if any(v == NOT_REPRODUCED for v in verdicts):
        return NOT_REPRODUCED
    if all(v == REPRODUCED for v in verdicts):
        return REPRODUCED
    return NOT_RESOLVED


def above(ci: Interval, threshold: float) -> str:
    """Claim ``X >= threshold``: lo >= thr reproduced, hi < thr not reproduced."""
    if not ci.defined:
        return NOT_RESOLVED
    if ci.lo >= threshold:
        return REPRODUCED
    if ci.hi < threshold:
        return NOT_REPRODUCED
    return NOT_RESOLVED


def below(ci: Interval, threshold: float) -> str:
    """Claim ``X < threshold``: hi < thr reproduced, lo >= thr not reproduced."""
    if not ci.defined:
        return NOT_RESOLVED
    if ci.hi < threshold:
        return REPRODUCED
    if ci.lo >= threshold:
        return NOT_REPRODUCED
    return NOT_RESOLVED


def within(ci: Interval, lo: float, hi: float) -> str:
    """Claim ``lo <= X <= hi``: interval inside reproduced, disjoint not reproduced."""
    if not ci.defined:
        return NOT_RESOLVED
    if lo <= ci.lo and ci.hi <= hi:
        return REPRODUCED
    if ci.hi < lo or ci.lo > hi:
        return NOT_REPRODUCED
    return NOT_RESOLVED


def point_interval(x: float, method: str = "single run") -> Interval:
    """A single value as a zero-width interval (for values whose noise is judged separately)."""
    return Interval(float(x), float(x), float(x), 1, method)


def fmt(x: float, spec: str = ".4g") -> str:
    if x is None or not np.isfinite(x):
        return "n/a" if x is None or not np.isinf(x) else ("inf" if x > 0 else "-inf")
    return f"{x:{spec}}"


def ci_text(ci: Interval, spec: str = ".4g") -> str:
    if not np.isfinite(ci.value):
        return "n/a"
    if not ci.defined:
        return f"{fmt(ci.value, spec)} (no interval)"
    if ci.lo == ci.hi:
        return f"{fmt(ci.value, spec)} ({ci.method})"
    how = f"t over {ci.n} seeds" if ci.method == "student-t" else ci.method
    return f"{fmt(ci.value, spec)} [{fmt(ci.lo, spec)}, {fmt(ci.hi, spec)}] ({how})"


# --------------------------------------------------------------------------
# R^2 with its uncertainty


def r2_interval(g: Group) -> Interval:
    """R^2 of v_x: Student t over seeds, or the single value (its noise judged by the null band)."""
    if g.n_seeds >= 2:
        return g.interval("mb.r2")
    return point_interval(g.first.value("mb.r2"))


def r2_null_p05(g: Group) -> float:
    """Smallest over seeds of the 5% R^2 a perfect Maxwellian reaches with that seed's data."""
    v = g.values("mb.r2_null_p05")
    return float(np.nanmin(v)) if np.isfinite(v).any() else math.nan


def relaxed(g: Group) -> tuple[bool, str]:
    """Whether the velocity window starts after a few mean free times (doc/model.md 2 estimate)."""
    c = g.first
    s = c.summary
    if c.velocity_window is None:
        return False, "no velocity window"
    kT = c.pressure.kT_kinetic if np.isfinite(c.pressure.kT_kinetic) else 1.0
    tau = theory.mean_free_time(int(s["N"]), float(s["r"]), float(s["L"]), g.C_I, kT,
                                float(s["m"]), int(s.get("dimension", 2)))
    start = c.velocity_window[0]
    ok = bool(np.isfinite(tau) and start >= RELAXATION_FREE_TIMES * tau)
    return ok, f"window starts at {fmt(start, '.3g')} = {fmt(start / tau, '.2g')} mean free " \
               f"times (l / (C_I^2 <|v|>) = {fmt(tau, '.3g')})"


def r2_text(g: Group) -> str:
    ci = r2_interval(g)
    null = (f"; a perfect Maxwellian with this data: R^2 >= {fmt(r2_null_p05(g), '.4f')} "
            f"in 95% of draws") if np.isfinite(r2_null_p05(g)) else ""
    return f"{g.label}: R^2 = {ci_text(ci, '.4f')}{null}"


def r2_sufficient(g: Group, threshold: float) -> tuple[bool, str]:
    """Whether the data can show R^2 >= threshold: a dump, a relaxed window, enough samples."""
    if not g.has_velocity():
        return False, "no dump (no velocity histogram)"
    ok, why = relaxed(g)
    if not ok:
        return False, f"not relaxed: {why}"
    null = r2_null_p05(g)
    if not (np.isfinite(null) and null >= threshold):
        return False, f"too few independent samples to show R^2 >= {threshold:g}"
    return True, ""


def judge_r2_at_least(g: Group, threshold: float) -> tuple[str, str]:
    """Claim R^2 >= threshold.

    Sampling noise only lowers R^2, so an R^2 (interval) at or above the
    threshold shows the claim whatever the amount of data; one below it
    refutes the claim only where a perfect Maxwellian with the same data
    would have reached the threshold (and the window is relaxed).
    """
    if not g.has_velocity():
        return NOT_RESOLVED, f"{g.label}: no dump (no velocity histogram)"
    ci = r2_interval(g)
    verdict = above(ci, threshold)
    text = r2_text(g)
    if verdict == NOT_REPRODUCED:
        ok, why = r2_sufficient(g, threshold)
        if not ok:
            return NOT_RESOLVED, f"{text}; {why}"
    return verdict, text


# --------------------------------------------------------------------------
# the findings


def is_3d(g: Group) -> bool:
    return int(g.first.summary.get("dimension", 2)) == 3


def finding_identity(groups: list[Group]) -> Finding:
    three_d = any(is_3d(g) for g in groups)
    f = Finding("identity", "Exact momentum balance of the walls, any t (doc/model.md 2): "
                "I_B - I_A = N m g t - (Px(t) - Px(0)), I_D - I_C = -(Py(t) - Py(0))"
                + (", in 3D also I_F - I_E = -(Pz(t) - Pz(0))" if three_d else ""),
                "exact (round-off)",
                rule=f"max relative residual over rows <= {IDENTITY_TOLERANCE:g} in every case"
                     + (" and, in 3D, along every axis (analysis.identity_axes)"
                        if three_d else ""))
    verdicts = []
    for g in groups:
        worst = float(np.nanmax(g.values("analysis.momentum_residual")))
        walls = ("A", "B")
        if is_3d(g):
            # the z identity from walls.csv (analysis/report.py); the x, y ones again with it
            axes = [g.values(f"analysis.identity_axes.{a}") for a in "xyz"]
            worst = float(np.nanmax([worst, *np.concatenate(axes)]))
            walls = ("A", "B", "E", "F")
        hits = min(min(c.pressure.hits.get(w, 0) for w in walls) for c in g.cases)
        if hits == 0 or not np.isfinite(worst):
            verdicts.append(NOT_RESOLVED)
            f.ours.append(f"{g.label}: no hits on wall {' or '.join(walls)}")
            continue
        verdicts.append(REPRODUCED if worst <= IDENTITY_TOLERANCE else NOT_REPRODUCED)
        f.ours.append(f"{g.label}{' (3D)' if is_3d(g) else ''}: residual {fmt(worst, '.2e')}")
    f.verdict = combine(verdicts)
    return f


def smallest_gravity_effect(g: Group) -> float:
    """N m g / L at C_E = 0.01, the paper's smallest gravity: the resolution needed at C_E = 0."""
    s = g.first.summary
    gmin = 0.01 * float(s.get("v0", 1.0)) ** 2 / (2.0 * float(s["L"]))
    return theory.delta_p_theory(int(s["N"]), float(s["m"]), gmin, float(s["L"]),
                                 int(s.get("dimension", 2)))


def steady_enough(g: Group) -> tuple[bool, str]:
    """Whether the steady window can hold the steady state of P_B - P_A.

    Gravity's momentum first goes into the gas and reaches the walls with the
    particles, so the window must start at least one free-flight round trip
    2 (L - 2r) / v0 after t = 0 and last at least one round trip.
    """
    s = g.first.summary
    rt = theory.round_trip_time(float(s["L"]), float(s["r"]), float(s.get("v0", 1.0)))
    t0, t1 = g.first.pressure.steady_window
    ok = bool(np.isfinite(t0) and t0 >= rt and t1 - t0 >= rt)
    return ok, f"steady window {fmt(t0, '.3g')}-{fmt(t1, '.3g')}, round trip {fmt(rt, '.3g')}"


def judge_delta_p(g: Group) -> tuple[str, str]:
    """P_B - P_A = N m g / L in one group."""
    ci = g.delta_p()
    th = g.delta_p_theory()
    law = "N m g / L^2" if is_3d(g) else "N m g / L"
    text = f"{g.label}: P_B - P_A = {ci_text(ci)}, theory {law} = {fmt(th)}"
    if not ci.defined:
        return NOT_RESOLVED, text
    ok, why = steady_enough(g)
    if not ok:
        return NOT_RESOLVED, f"{text}; too early or too short for a steady state ({why})"
    if th == 0.0:
        if not ci.contains(0.0):
            return NOT_REPRODUCED, text
        res = smallest_gravity_effect(g)
        if ci.half_width <= res:
            return REPRODUCED, text
        return NOT_RESOLVED, f"{text}; interval half-width {fmt(ci.half_width)} > {fmt(res)} " \
                             f"(N m g / L at C_E = 0.01)"
    if not ci.contains(th):
        return NOT_REPRODUCED, text
    if ci.lo > 0:
        return REPRODUCED, text
    return NOT_RESOLVED, f"{text}; the interval includes 0"


def finding_delta_p(groups: list[Group]) -> list[Finding]:
    """One finding per gravity C_E of the run: the effect and its resolution depend on it."""
    findings = []
    for ce in sorted({g.C_E for g in groups}):
        members = [g for g in groups if g.C_E == ce]
        th = members[0].delta_p_theory()
        # in 3D the walls are faces of area L^2 and V = L^3 (the paper's 3D forms)
        dims = {3 if is_3d(g) else 2 for g in members}
        per = {2: "N m g / L", 3: "N m g / L^2"}
        law = " (2D), ".join(per[d] for d in sorted(dims)) + (" (3D)" if dims == {2, 3} else "")
        eos = {2: "P_B L^2 = N kT + N m g L", 3: "P_B L^3 = N kT + N m g L"}
        if ce == 0.0:
            claim = ("Without gravity (C_E = 0) P_B - P_A = 0: the walls A and B see the same "
                     "pressure (Figure 2 A-E)")
        else:
            claim = (f"(a) Under weak gravity, C_E = {ce:g}, the pressure on the downstream "
                     f"wall B exceeds that on A: P_B - P_A = {law} in steady state "
                     "(momentum balance; the modified equation of state "
                     f"{', '.join(eos[d] for d in sorted(dims))})")
        f = Finding(f"delta_p_CE{ce:g}", claim,
                    f"{per[max(dims)] if len(dims) == 1 else 'N m g / L_W'} = {fmt(th)}; "
                    "shown without error bars",
                    rule="per case, if the steady window starts >= one free-flight round trip "
                         "2 (L - 2r) / v0 after t = 0 and lasts as long (else not resolved): "
                         "the 95% interval (t over seeds, or one run's momentum-fluctuation "
                         "interval) holds N m g / L and excludes 0 -> reproduced; excludes "
                         "N m g / L -> not reproduced; holds both -> not resolved. At C_E = 0: "
                         "holds 0 and half-width <= N m g / L at C_E = 0.01 -> reproduced")
        verdicts = []
        for g in members:
            v, text = judge_delta_p(g)
            verdicts.append(v)
            f.ours.append(f"{text} -> {v}")
        f.verdict = combine(verdicts)
        findings.append(f)
    return findings


def finding_delta_p_slope(groups: list[Group]) -> Finding:
    f = Finding("delta_p_slope", "(a) P_B - P_A grows with C_E (panels A, F, K, P and the rest): "
                "measured P_B - P_A against N m g / L has slope 1 (Figure 5)",
                "slope 1 (theory)",
                rule="weighted least-squares slope over every run (weights from each run's "
                     "momentum-fluctuation error), 95% interval: holds 1 and excludes 0 -> "
                     "reproduced; excludes 1 -> not reproduced; else, or with fewer than 2 "
                     "gravities or a window too early or short for a steady state, not resolved")
    x, y, sig = [], [], []
    for g in groups:
        for c in g.cases:
            x.append(g.delta_p_theory())
            y.append(c.value("analysis.delta_p"))
            sig.append(c.value("delta_p_err"))
    ci = weighted_slope_interval(x, y, sig)
    f.ours.append(f"slope = {ci_text(ci)} from {ci.n} runs at {len(set(x))} gravities")
    unsteady = [g for g in groups if not steady_enough(g)[0]]
    if unsteady:
        f.ours.append(f"too early or too short for a steady state: {steady_enough(unsteady[0])[1]}")
        f.verdict = NOT_RESOLVED
    elif not ci.defined:
        f.verdict = NOT_RESOLVED
    elif not ci.contains(1.0):
        f.verdict = NOT_REPRODUCED
    elif ci.lo > 0:
        f.verdict = REPRODUCED
    else:
        f.verdict = NOT_RESOLVED
    return f


def finding_energy(groups: list[Group]) -> Finding:
    f = Finding("energy", "Relative total-energy error after the whole 500-time-unit run "
                "(5e7 steps of 1e-5) at C_I = 0", "<= 5e-6 (0.0005 %)",
                rule="max over rows: > 5e-6 -> not reproduced (the max only grows with the run); "
                     "<= 5e-6 -> reproduced if the run lasts the paper's 500 time units, "
                     "otherwise not resolved")
    verdicts = []
    for g in (g for g in groups if g.C_I == 0.0):
        err = float(np.nanmax(g.values("analysis.energy_rel_error")))
        duration = float(np.nanmin(g.values("duration")))
        steps = int(np.nanmin(g.values("steps"))) if np.isfinite(g.values("steps")).any() else 0
        if not np.isfinite(err):
            v = NOT_RESOLVED
        elif err > PAPER_ENERGY_ERROR:
            v = NOT_REPRODUCED
        elif duration >= PAPER_DURATION:
            v = REPRODUCED
        else:
            v = NOT_RESOLVED
        verdicts.append(v)
        f.ours.append(f"{g.label}: {fmt(err, '.2e')} after {fmt(duration, 'g')} time units "
                      f"({steps} steps of {fmt(g.first.value('dt'), 'g')}) -> {v}")
    if not verdicts:
        f.ours.append("no case at C_I = 0")
    f.verdict = combine(verdicts)
    return f


def finding_free_flight(groups: list[Group]) -> Finding:
    f = Finding("free_flight", "(b) C_I = 0: deterministic; each particle keeps its initial "
                "|v_x| = v0 (bent by gravity), v_x stays bimodal", "all particles +-1",
                rule="fraction of v_x samples with ||v_x| - v0| within the free-flight band "
                     "(gravity's 2 g L, plus 1e-3 v0): min over seeds >= 0.99 -> reproduced, "
                     "< 0.99 -> not reproduced; no dump -> not resolved")
    verdicts = []
    for g in (g for g in groups if g.C_I == 0.0):
        if not g.has_velocity():
            verdicts.append(NOT_RESOLVED)
            f.ours.append(f"{g.label}: no dump")
            continue
        frac = float(np.nanmin(g.values("free_flight_fraction")))
        v = REPRODUCED if frac >= 0.99 else NOT_REPRODUCED
        verdicts.append(v)
        f.ours.append(f"{g.label}: free-flight fraction {fmt(frac, '.4f')} -> {v}")
    if not verdicts:
        f.ours.append("no case at C_I = 0")
    f.verdict = combine(verdicts)
    return f


def finding_r2_poor(groups: list[Group]) -> Finding:
    f = Finding("r2_poor", "(b) C_I = 0: the v_x distribution is not Maxwell-Boltzmann "
                "(R^2 poor)", "R^2 poor (Figure 4 at C_I = 0)",
                rule="R^2 (interval over seeds, or the single value) below 0.5 -> reproduced; "
                     "at or above 0.5 -> not reproduced")
    verdicts = []
    for g in (g for g in groups if g.C_I == 0.0):
        if not g.has_velocity():
            verdicts.append(NOT_RESOLVED)
            f.ours.append(f"{g.label}: no dump")
            continue
        v = below(r2_interval(g), 0.5)
        verdicts.append(v)
        f.ours.append(f"{r2_text(g)} -> {v}")
    if not verdicts:
        f.ours.append("no case at C_I = 0")
    f.verdict = combine(verdicts)
    return f


def memory_interval(g: Group) -> Interval:
    """Periodic memory: t over seeds, or one run's value +- 2 x its noise (no-memory spread)."""
    if g.n_seeds >= 2:
        return g.interval("periodic_memory")
    m = g.first.value("periodic_memory")
    noise = g.first.value("periodic_memory_noise")
    return Interval(m, m - 2 * noise, m + 2 * noise, 1, "+- 2 x no-memory spread")


def finding_periodic(groups: list[Group]) -> Finding:
    f = Finding("periodic", "(b) C_I = 0: the wall pressure varies periodically (particles "
                "return every free-flight round trip 2 (L - 2r) / v0)",
                "periodic (Figure 2 A, F, K, P)",
                rule="periodic memory = correlation of the block pressure with itself one round "
                     "trip later (walls A, B): interval above 3 x the no-memory spread "
                     "1/sqrt(pairs) -> reproduced; below it -> not reproduced; window under "
                     "three round trips -> not resolved")
    _judge_memory(f, [g for g in groups if g.C_I == 0.0], above, "no case at C_I = 0")
    return f


def finding_steady(groups: list[Group]) -> Finding:
    f = Finding("steady", "(b) C_I = 0.5, 0.7: the pressure approaches a steady state (no "
                "periodic oscillation)", "steady (Figure 2 D, E, ...)",
                rule="periodic memory interval below 3 x the no-memory spread -> reproduced; "
                     "above -> not reproduced; window under three round trips -> not resolved")
    _judge_memory(f, [g for g in groups if g.C_I in (0.5, 0.7)], below,
                  "no case at C_I = 0.5 or 0.7")
    return f


def _judge_memory(f: Finding, selected: list[Group], judge, none_text: str) -> None:
    """Periodic memory of each group against 3 x its no-memory spread, by `judge` (above/below)."""
    verdicts = []
    for g in selected:
        ci = memory_interval(g)
        noise = g.first.value("periodic_memory_noise")
        v = judge(ci, 3 * noise) if np.isfinite(noise) else NOT_RESOLVED
        verdicts.append(v)
        f.ours.append(f"{g.label}: memory {ci_text(ci, '.3f')}, 3 x spread {fmt(3 * noise, '.3f')}"
                      f" -> {v}")
    if not verdicts:
        f.ours.append(none_text)
    f.verdict = combine(verdicts)


def finding_r2_high(groups: list[Group]) -> Finding:
    f = Finding("r2_high", "(b), (d) C_I = 0.5, 0.7: v_x follows Maxwell-Boltzmann, R^2 >= 0.99, "
                "with or without gravity", "R^2 >= 0.99 in all cases",
                rule="R^2 interval over seeds (or the single value) >= 0.99 -> reproduced; "
                     "< 0.99 -> not reproduced if the window is relaxed (starts >= 3 mean free "
                     "times in) and a perfect Maxwellian with the same data gives R^2 >= 0.99 "
                     "in 95% of draws, else not resolved (sampling noise only lowers R^2)")
    verdicts = []
    for g in (g for g in groups if g.C_I in (0.5, 0.7)):
        v, text = judge_r2_at_least(g, 0.99)
        verdicts.append(v)
        f.ours.append(f"{text} -> {v}")
    if not verdicts:
        f.ours.append("no case at C_I = 0.5 or 0.7")
    f.verdict = combine(verdicts)
    return f


def finding_r2_mid(groups: list[Group]) -> Finding:
    f = Finding("r2_mid", "(b) C_I = 0.3: R^2 deteriorates to about 0.98, whatever C_E",
                "R^2 about 0.98",
                rule="R^2 interval above 0.99 -> not reproduced; otherwise, in a relaxed window "
                     "with data enough for a perfect Maxwellian to give R^2 >= 0.99 in 95% of "
                     "draws: inside [0.97, 0.99] -> reproduced, below it -> not reproduced; "
                     "else not resolved")
    verdicts = []
    for g in (g for g in groups if g.C_I == 0.3):
        if not g.has_velocity():
            verdicts.append(NOT_RESOLVED)
            f.ours.append(f"{g.label}: no dump -> {NOT_RESOLVED}")
            continue
        ci = r2_interval(g)
        v = within(ci, 0.97, 0.99)
        text = r2_text(g)
        # noise only lowers R^2: above the band refutes the claim at any data
        # size, inside or below it counts only where a perfect Maxwellian
        # would have stayed above 0.99
        if not (ci.defined and ci.lo > 0.99):
            ok, why = r2_sufficient(g, 0.99)
            if not ok:
                v, text = NOT_RESOLVED, f"{text}; {why}"
        verdicts.append(v)
        f.ours.append(f"{text} -> {v}")
    if not verdicts:
        f.ours.append("no case at C_I = 0.3")
    f.verdict = combine(verdicts)
    return f


def _reference(groups: list[Group], C_E: float) -> Group | None:
    """The group at the same C_E with the largest C_I >= 0.5 (the relaxed reference)."""
    refs = [g for g in groups if g.C_E == C_E and g.C_I >= 0.5]
    return max(refs, key=lambda g: g.C_I) if refs else None


def finding_r2_low(groups: list[Group]) -> Finding:
    f = Finding("r2_low", "(b), (c) C_I = 0.1: transition from deterministic to statistical; "
                "R^2 clearly lower than at C_I >= 0.5", "R^2 deteriorates significantly",
                rule="R^2 at C_I = 0.1 against the same C_E's largest C_I >= 0.5, whose window "
                     "must be relaxed (else not resolved): with >= 2 seeds each, intervals "
                     "disjoint and lower -> reproduced, disjoint and higher -> not reproduced; "
                     "with one seed, lower -> reproduced if it is below what a perfect "
                     "Maxwellian gives with its data (5% R^2) and the reference is not, not "
                     "lower -> not reproduced; otherwise not resolved")
    verdicts = []
    for g in (g for g in groups if g.C_I == 0.1):
        ref = _reference(groups, g.C_E)
        if ref is None or not (g.has_velocity() and ref.has_velocity()):
            verdicts.append(NOT_RESOLVED)
            f.ours.append(f"{g.label}: no reference case at C_I >= 0.5 with a dump")
            continue
        a, b = r2_interval(g), r2_interval(ref)
        ref_ok, why = relaxed(ref)
        if not ref_ok:
            verdicts.append(NOT_RESOLVED)
            f.ours.append(f"{r2_text(g)} vs {r2_text(ref)}; reference {why} -> {NOT_RESOLVED}")
            continue
        if g.n_seeds >= 2 and ref.n_seeds >= 2:
            if a.hi < b.lo:
                v = REPRODUCED
            elif a.lo > b.hi:
                v = NOT_REPRODUCED
            else:
                v = NOT_RESOLVED
        else:
            # one seed: the deficit must exceed what noise does to a perfect
            # Maxwellian, and the reference must be Maxwellian within its noise
            if a.value >= b.value:
                v = NOT_REPRODUCED
            elif a.value < r2_null_p05(g) and b.value >= r2_null_p05(ref):
                v = REPRODUCED
            else:
                v = NOT_RESOLVED
        verdicts.append(v)
        f.ours.append(f"{r2_text(g)} vs {r2_text(ref)} -> {v}")
    if not verdicts:
        f.ours.append("no case at C_I = 0.1")
    f.verdict = combine(verdicts)
    return f


def finding_unsteady(groups: list[Group]) -> Finding:
    f = Finding("unsteady", "(c) C_I = 0.1: the pressure stays unstable (does not settle) "
                "while C_I = 0.5, 0.7 settle", "unstable (Figure 2 B, G, L, Q)",
                rule="running-pressure range over the second half of the run, (max - min) / "
                     "mean, at C_I = 0.1 against the same C_E's largest C_I >= 0.5: Student-t "
                     "intervals over >= 2 seeds each, disjoint and larger -> reproduced, "
                     "disjoint and smaller -> not reproduced; otherwise (one seed) not resolved")
    verdicts = []
    for g in (g for g in groups if g.C_I == 0.1):
        ref = _reference(groups, g.C_E)
        if ref is None:
            verdicts.append(NOT_RESOLVED)
            f.ours.append(f"{g.label}: no reference case at C_I >= 0.5")
            continue
        a, b = g.interval("running_range"), ref.interval("running_range")
        if a.defined and b.defined:
            v = REPRODUCED if a.lo > b.hi else NOT_REPRODUCED if a.hi < b.lo else NOT_RESOLVED
        else:
            v = NOT_RESOLVED
        verdicts.append(v)
        f.ours.append(f"{g.label}: range {ci_text(a, '.3g')} vs C_I = {ref.C_I:g}: "
                      f"{ci_text(b, '.3g')} -> {v}")
    if not verdicts:
        f.ours.append("no case at C_I = 0.1")
    f.verdict = combine(verdicts)
    return f


def _r2_slope(groups: list[Group], C_I: float) -> Interval:
    x, y = [], []
    for g in groups:
        if g.C_I == C_I and g.has_velocity():
            x += [g.C_E] * g.n_seeds
            y += list(g.values("mb.r2"))
    return slope_interval(x, y)


def finding_gravity_helps(groups: list[Group]) -> Finding:
    f = Finding("gravity_helps", "(e) C_I = 0.1: a larger C_E stabilises the system and "
                "raises R^2 towards Maxwell-Boltzmann", "R^2 rises with C_E (Figure 4 b, C_I = 0.1)",
                rule="least-squares slope of R^2 against C_E at C_I = 0.1 over every seed, 95% t "
                     "interval: above 0 -> reproduced, below 0 -> not reproduced, holds 0 or "
                     "fewer than 3 values -> not resolved")
    ci = _r2_slope(groups, 0.1)
    f.ours.append(f"dR^2/dC_E at C_I = 0.1: {ci_text(ci, '.3g')}")
    f.verdict = above(ci, 0.0)
    return f


def finding_gravity_independent(groups: list[Group]) -> Finding:
    f = Finding("gravity_independent", "(d) For C_I >= 0.3 the MB agreement does not depend on "
                "the gravity C_E (0-5 %)", "same R^2 for every C_E",
                rule="change of R^2 across the C_E range (slope x range, 95% t interval) inside "
                     "+-0.01 -> reproduced; disjoint from +-0.01 -> not reproduced; else not "
                     "resolved")
    verdicts = []
    for ci_val in (0.3, 0.5, 0.7):
        ces = sorted({g.C_E for g in groups if g.C_I == ci_val and g.has_velocity()})
        if len(ces) < 2:
            continue
        s = _r2_slope(groups, ci_val)
        span = ces[-1] - ces[0]
        eff = Interval(s.value * span, s.lo * span, s.hi * span, s.n, s.method)
        v = within(eff, -0.01, 0.01)
        verdicts.append(v)
        f.ours.append(f"C_I = {ci_val:g}: R^2 change over C_E {ces[0]:g}-{ces[-1]:g}: "
                      f"{ci_text(eff, '.3g')} -> {v}")
    if not verdicts:
        f.ours.append("fewer than two C_E with dumps at any C_I >= 0.3")
    f.verdict = combine(verdicts)
    return f


def finding_collision_probability(groups: list[Group]) -> Finding:
    f = Finding("collision_probability", "p = C_I^2 of the encounters interact (paper: '49 % "
                "... collided on average when C_I = 0.7')", "p = C_I^2 (0.49 at C_I = 0.7)",
                rule="encounters drawn to interact / encounters begun, pooled over seeds, Wilson "
                     "interval at the family-wise 95% level (Bonferroni over the m cases tested: "
                     "each at 1 - 0.05/m, so that one case in twenty outside a 95% interval by "
                     "chance does not fail the finding): holds C_I^2 -> reproduced, excludes it "
                     "-> not reproduced, fewer than 30 encounters -> not resolved")
    verdicts = []
    tested = [g for g in groups if g.C_I > 0]
    level = 1.0 - 0.05 / max(1, len(tested))
    for g in tested:
        ci = g.interacting_fraction(level)
        p = g.C_I ** 2
        if ci.n < 30:
            v = NOT_RESOLVED
        else:
            v = REPRODUCED if ci.contains(p) else NOT_REPRODUCED
        verdicts.append(v)
        f.ours.append(f"{g.label}: {ci_text(ci, '.4f')} at {100 * level:.2f}% of {ci.n} encounters,"
                      f" C_I^2 = {p:.4g} -> {v}")
    if not verdicts:
        f.ours.append("no case with C_I > 0")
    f.verdict = combine(verdicts)
    return f


ALL_FINDINGS = (finding_delta_p, finding_delta_p_slope, finding_periodic, finding_free_flight,
                finding_r2_poor, finding_steady, finding_r2_high, finding_r2_mid, finding_r2_low,
                finding_unsteady, finding_gravity_helps, finding_gravity_independent,
                finding_energy, finding_collision_probability, finding_identity)


def all_findings(groups: list[Group]) -> list[Finding]:
    """Every finding of doc/model.md 2 judged on these case groups."""
    out: list[Finding] = []
    for fn in ALL_FINDINGS:
        got = fn(groups)
        out += got if isinstance(got, list) else [got]
    return out
