"""The paper's findings (doc/model.md 2) checked against a run: reproduced, not reproduced,
not resolved, or not applicable (doc/verdicts.md).

Each check states the paper's claim, its *margin* (the region of values that
counts as the claim, from the paper's precision or the physics), the numbers of
this run that decide it with their uncertainty, and a verdict by a fixed rule
(the ``rule`` text of each finding, printed in the report):

- a claim is *reproduced* only when the run's interval lies inside its margin;
- *not reproduced* when the interval lies entirely outside it;
- *not resolved* otherwise, and whenever the data cannot decide it: no
  dumps, too few samples for even a perfect Maxwellian to reach the R^2 in
  question, fewer seeds than a comparison needs;
- *not applicable* when the run cannot answer it: a claim of the paper in a
  scene that is not the paper's box, gas and duration; a case whose window
  fails the steady-state test for a claim about the steady state; every
  physics claim of a run too short to relax (a plumbing check).

A finding over several cases (items) is reproduced when it is reproduced in
every case it is about, not reproduced when it fails in at least one, and not
resolved otherwise. So that a true claim is not failed by the one case in
twenty that a 95% interval misses, every item's interval is at the
family-wise level ``1 - 0.05 / m`` for the finding's m items (Bonferroni):
each finding is then right with probability at least 95% as a whole.

The findings are a table, :data:`CLAIMS`: one :class:`Claim` per finding
(its key, the paper's claim and value, the rule, which groups it is about and
the judge of one of them), run by :func:`all_findings`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import physics
import numpy as np

from .ensemble import Group, has_steady_state, start_of
from .judging import (NOT_APPLICABLE, NOT_REPRODUCED, NOT_RESOLVED, PARAMETER_ABS_TOL,  # noqa: F401
                      PARAMETER_REL_TOL, REPRODUCED, VERDICTS, Judged, above, above_or_below,
                      at_least, below, combine, levels, nonzero_and_holds, point_interval,
                      same, sign_of, then, within)
from .eos import (EOS_CLAIM, EOS_MARGIN, EOS_PAPER, EOS_RULE, EOS_SHORT, eos_scope,
                  judge_excess_pressure)
from .stats import (Interval, bounds_text, ci_short, ci_text, family_level, fmt, normal_interval,
                    slope_interval, weighted_mean_interval, weighted_slope_interval,
                    welch_interval)


#: the paper's relative energy error after 5e7 steps at C_I = 0 (0.0005 %)
PAPER_ENERGY_ERROR = 5e-6
PAPER_DURATION = 500.0
#: round-off bound for the exact momentum identity (values written with repr)
IDENTITY_TOLERANCE = 1e-8
#: a velocity distribution is judged only after this many mean free times
RELAXATION_FREE_TIMES = 3.0

# the margins (doc/verdicts.md says why each)
#: R^2 to the paper's precision: it quotes R^2 to two decimals (0.99, about 0.98), so a
#: difference or change of R^2 below 0.01 is one it could not see
R2_SAME = 0.01
#: the interacting fraction to the paper's precision ("49 %" at C_I = 0.7): +-0.005
FRACTION_MARGIN = 0.005
#: fewer seeds than this per case make a verdict over seeds thin (said in the report)
THIN_SEEDS = 5

#: the paper's scene: 400 spheres of r = 0.2 and m = 1 in a 2D box of side 20 with four
#: walls, v0 = 1, 500 time units; its findings are judged only on such cases
PAPER_SCENE = {"dimension": 2, "N": 400, "L": 20.0, "r": 0.2, "m": 1.0, "v0": 1.0,
               "duration": 500.0}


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
    summary : str
        One line for the report's first screen: this run's deciding number
        with its interval (empty: the report falls back on ``ours``).
    evidence : tuple or None
        ``(header, rows)``: the per-case numbers as columns (None: ``ours``).
    protocol : str
        The protocol the numbers come from (seeds, window), for the report.
    short : str
        The claim in a few words for the report's summary table (empty: the
        report cuts ``claim`` at a word).
    margin : str
        The region of values that counts as the claim, with its reason in a few words.
    intervals : list of Interval
        The deciding interval of each item judged (for ``findings.csv``).
    cases : int
        The runs behind the verdict.
    thin : str
        Why the seeds are few for this verdict (empty: they are not).
    """

    key: str
    claim: str
    paper: str
    ours: list = field(default_factory=list)
    verdict: str = NOT_RESOLVED
    rule: str = ""
    summary: str = ""
    evidence: tuple | None = None
    protocol: str = ""
    short: str = ""
    margin: str = ""
    intervals: list = field(default_factory=list)
    cases: int = 0
    thin: str = ""


# --------------------------------------------------------------------------
# which groups a finding is about: parameters compared with a tolerance


def at(*C_I: float) -> Callable[[list[Group]], list[Group]]:
    """The selection of the groups at any of these C_I, in their order."""
    return lambda groups: [g for g in groups if any(same(g.C_I, c) for c in C_I)]


def interacting(groups: list[Group]) -> list[Group]:
    """The groups with collisions (C_I > 0)."""
    return [g for g in groups if g.C_I > 0 and not same(g.C_I, 0.0)]


def every(groups: list[Group]) -> list[Group]:
    return list(groups)


def by_gravity(groups: list[Group]) -> list[list[Group]]:
    """The groups split by C_E, smallest first."""
    return [[g for g in groups if same(g.C_E, ce)] for ce in levels(g.C_E for g in groups)]


def reference(groups: list[Group], C_E: float) -> Group | None:
    """The group at the same C_E with the largest C_I >= 0.5 (the relaxed reference)."""
    refs = [g for g in groups if same(g.C_E, C_E) and at_least(g.C_I, 0.5)]
    return max(refs, key=lambda g: g.C_I) if refs else None


def is_3d(g: Group) -> bool:
    return int(g.first.summary.get("dimension", 2)) == 3


# --------------------------------------------------------------------------
# R^2 with its uncertainty


def r2_interval(g: Group, level: float = 0.95) -> Interval:
    """R^2 of v_x: Student t over seeds, or the single value (its noise judged by the null band)."""
    if g.n_seeds >= 2:
        return g.interval("mb.r2", level)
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
    tau = physics.mean_free_time(int(s["N"]), float(s["r"]), float(s["L"]), g.C_I, kT,
                                float(s["m"]), int(s.get("dimension", 2)))
    start = c.velocity_window[0]
    ok = bool(np.isfinite(tau) and start >= RELAXATION_FREE_TIMES * tau)
    return ok, f"window starts at {fmt(start, '.3g')} = {fmt(start / tau, '.2g')} mean free " \
               f"times (l / (C_I^2 <|v|>) = {fmt(tau, '.3g')})"


def r2_text(g: Group, level: float = 0.95) -> str:
    ci = r2_interval(g, level)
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


def judge_r2_at_least(g: Group, threshold: float, level: float = 0.95) -> tuple[str, str]:
    """Claim R^2 >= threshold.

    Sampling noise only lowers R^2, so an R^2 (interval) at or above the
    threshold shows the claim whatever the amount of data; one below it
    refutes the claim only where a perfect Maxwellian with the same data
    would have reached the threshold (and the window is relaxed).
    """
    if not g.has_velocity():
        return NOT_RESOLVED, f"{g.label}: no dump (no velocity histogram)"
    ci = r2_interval(g, level)
    verdict = above(ci, threshold)
    text = r2_text(g, level)
    if verdict == NOT_REPRODUCED:
        ok, why = r2_sufficient(g, threshold)
        if not ok:
            return NOT_RESOLVED, f"{text}; {why}"
    return verdict, text


def r2_slope(groups: list[Group], level: float = 0.95) -> Interval:
    """Least-squares slope of R^2 against C_E over every seed of these groups (with dumps)."""
    x, y = [], []
    for g in groups:
        x += [g.C_E] * g.n_seeds
        y += list(g.values("mb.r2"))
    return slope_interval(x, y, level)


def with_dumps(groups: list[Group]) -> list[Group]:
    return [g for g in groups if g.has_velocity()]


# --------------------------------------------------------------------------
# pressure: steady window, periodic memory


def smallest_gravity_effect(g: Group) -> float:
    """N m g / L at C_E = 0.01, the paper's smallest gravity: the resolution needed at C_E = 0."""
    s = g.first.summary
    gmin = 0.01 * float(s.get("v0", 1.0)) ** 2 / (2.0 * float(s["L"]))
    return physics.delta_p_theory(int(s["N"]), float(s["m"]), gmin, float(s["L"]),
                                 int(s.get("dimension", 2)))


def steady_enough(g: Group) -> tuple[bool, str]:
    """Whether the steady window can hold the steady state of P_B - P_A.

    Gravity's momentum first goes into the gas and reaches the walls with the
    particles, so the window must start at least one free-flight round trip
    2 (L - 2r) / v0 after t = 0 and last at least one round trip.
    """
    s = g.first.summary
    rt = physics.round_trip_time(float(s["L"]), float(s["r"]), float(s.get("v0", 1.0)))
    t0, t1 = g.first.pressure.steady_window
    ok = bool(np.isfinite(t0) and t0 >= rt and t1 - t0 >= rt)
    return ok, f"steady window {fmt(t0, '.3g')}-{fmt(t1, '.3g')}, round trip {fmt(rt, '.3g')}"


def delta_p_margin(g: Group) -> float:
    """The margin of P_B - P_A = N m g / L: N m g / L at C_E = 0.01 in the group's box (0.005
    in the paper's), the smallest gravity effect of the paper's sweep."""
    return smallest_gravity_effect(g)


def steady_state(g: Group) -> tuple[bool, str]:
    """Whether the group's window holds the steady state a claim about it needs.

    All of: collisions (C_I > 0: at C_I = 0 the gas bounces coherently and has no steady
    state), a window that starts at least one free-flight round trip after t = 0 and
    lasts as long (:func:`steady_enough`), a velocity window after a few mean free times
    (:func:`relaxed`, where there is one), and the transient of the start decayed
    (:func:`analysis.transients.steady_state`, where the run has the data for it).
    Returns ``(passes, why)``; ``why`` says what failed (empty if it passes).
    """
    if not has_steady_state(g.C_I):
        return False, "C_I = 0: no steady state"
    ok, why = steady_enough(g)
    if not ok:
        return False, f"too early or too short: {why}"
    if getattr(g.first, "velocity_window", None) is not None:
        ok, why = relaxed(g)
        if not ok:
            return False, f"not relaxed: {why}"
    from . import transients  # noqa: PLC0415 (it reads walls.csv of every case)

    if transients.group_transient(g) is not None:
        ok, why = transients.steady_state(g)
        if not ok:
            return False, why.removeprefix("not steady: ")
    return True, ""


def paper_mismatch(g: Group) -> str:
    """Why the group's cases are not the paper's scene (box, gas, duration), or ''."""
    s = g.first.summary
    for key, want in PAPER_SCENE.items():
        have = s.get(key)
        try:
            ok = math.isclose(float(have), want, rel_tol=1e-9)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            return f"{key} = {have} where the paper has {want:g}"
    start = start_of(s)
    if start != "lattice":
        return f"start = {start} where the paper has the lattice"
    walls = s.get("walls")
    if walls is not None and len(walls) != 4:
        return f"{len(walls)} walls where the paper has 4"
    return ""


def plumbing_check(groups: list[Group]) -> str:
    """Why the run is too short to relax, so that it checks the plumbing only, or ''.

    Too short: no group's window starts a free-flight round trip after t = 0 and lasts as
    long (:func:`steady_enough`).
    """
    if not groups or any(steady_enough(g)[0] for g in groups):
        return ""
    s = groups[0].first.summary
    rt = physics.round_trip_time(float(s["L"]), float(s["r"]), float(s.get("v0", 1.0)))
    longest = max(float(g.first.summary.get("duration", math.nan)) for g in groups)
    return (f"plumbing check: {fmt(longest, 'g')} time units, under two free-flight round "
            f"trips 2 (L - 2r) / v0 = {fmt(rt, '.3g')}: too short to relax, no physics verdict")


def memory_interval(g: Group, level: float = 0.95) -> Interval:
    """Periodic memory: t over seeds, or one run's value +- z x its noise (no-memory spread)."""
    if g.n_seeds >= 2:
        return g.interval("periodic_memory", level)
    m = g.first.value("periodic_memory")
    noise = g.first.value("periodic_memory_noise")
    return normal_interval(m, noise, level, method="no-memory spread")


# --------------------------------------------------------------------------
# the judges: one item a finding is about (a group, or a list of groups), every
# group in the finding's scope and the level of the item's interval (the
# family-wise level of the finding: 1 - 0.05 / items) -> (verdict, its line or
# lines[, its row of the evidence table: column -> text])


def steady_state_groups(members: list[Group]) -> list[Group]:
    """The groups that pass :func:`steady_state`: the others are shown, not judged."""
    return [g for g in members if steady_state(g)[0]]


def pooled_delta_p(members: list[Group], level: float = 0.95) -> Interval:
    """P_B - P_A pooled over every steady run of these groups (one gravity, every C_I > 0
    that passes :func:`steady_state`): the inverse-variance mean with each run's
    momentum-fluctuation error (the theory, N m g / L, does not depend on C_I)."""
    members = steady_state_groups(members)
    if not members:
        return Interval(math.nan, math.nan, math.nan, 0, "pooled over C_I and seeds")
    y = np.concatenate([g.values("analysis.delta_p") for g in members])
    sig = np.concatenate([g.values("delta_p_err") for g in members])
    return weighted_mean_interval(y, sig, level, method="pooled over C_I and seeds")


def judge_delta_p_case(g: Group, level: float, lo: float, hi: float) -> Judged:
    """One group's P_B - P_A at the family-wise level against the margin [lo, hi]."""
    ci = g.delta_p(level)
    v = within(ci, lo, hi)
    row = {"C_I": fmt(g.C_I, "g"), "seeds": str(g.n_seeds), "P_B - P_A": fmt(ci.value),
           f"{100 * level:.4g}% interval": bounds_text(ci), "inside the margin": {
               REPRODUCED: "yes", NOT_REPRODUCED: "no (outside)"}.get(v, "partly")}
    return Judged(v, f"{g.label}: P_B - P_A = {ci_text(ci)} at {100 * level:.4g}%", row, ci=ci)


def judge_delta_p(members: list[Group], groups, level: float = 0.95):
    """P_B - P_A = N m g / L at one gravity, within the margin N m g / L at C_E = 0.01:
    pooled over the steady C_I and seeds its interval must lie inside
    [N m g / L - margin, N m g / L + margin]; a steady case whose own interval (at the
    family-wise level over the cases) lies outside the margin refutes it."""
    th = members[0].delta_p_theory()
    law = "N m g / L^2" if is_3d(members[0]) else "N m g / L"
    margin = delta_p_margin(members[0])
    lo, hi = th - margin, th + margin
    judged = steady_state_groups(members)
    case_level = family_level(len(judged), level)
    cases = [judge_delta_p_case(g, case_level, lo, hi) for g in judged]
    shown = []  # not steady: in the table, not judged
    for g in members:
        if g not in judged:
            why = steady_state(g)[1]
            c = judge_delta_p_case(g, case_level, lo, hi)
            c.row["inside the margin"] = f"not judged ({why})"
            shown.append(Judged(NOT_APPLICABLE, c.lines[0] + f" (not judged: {why})", c.row))
    pooled = pooled_delta_p(members, level)
    lines = [f"pooled over the steady C_I: P_B - P_A = {ci_text(pooled)} from {pooled.n} runs; "
             f"{law} = {fmt(th)}, margin +-{fmt(margin)}: [{fmt(lo)}, {fmt(hi)}]"] + [
        c.lines[0] for c in shown + cases]
    rows = [c.row for c in shown + cases]

    def result(verdict: str, *why: str) -> Judged:
        return Judged(verdict, lines + list(why), summary=f"{ci_short(pooled)}, {pooled.n} runs",
                      evidence=(list(rows[0]), [list(r.values()) for r in rows]), ci=pooled)
    if not judged:
        return result(NOT_APPLICABLE, "no case passes the steady-state test")
    if not pooled.defined:
        return result(NOT_RESOLVED)
    if any(c.verdict == NOT_REPRODUCED for c in cases):
        return result(NOT_REPRODUCED, "a case lies outside the margin at the family-wise level")
    return result(within(pooled, lo, hi))


def judge_delta_p_slope(members: list[Group], groups, level: float = 0.95):
    """The slope of P_B - P_A against N m g / L within 1 +- margin / (N m g / L at the largest
    gravity): the delta_p margin over the span of the law."""
    x, y, sig = [], [], []
    members = steady_state_groups(members)
    for g in members:
        for c in g.cases:
            x.append(g.delta_p_theory())
            y.append(c.value("analysis.delta_p"))
            sig.append(c.value("delta_p_err"))
    ci = weighted_slope_interval(x, y, sig, level)
    top = max(x) if x else math.nan
    margin = delta_p_margin(members[0]) / top if members and top > 0 else math.nan
    summary = f"slope {ci_short(ci, '.3g')}, {ci.n} runs"
    lines = [f"{summary}; margin 1 +- {fmt(margin, '.3g')}"]
    if len(levels(x)) < 2:
        return Judged(NOT_APPLICABLE, [f"fewer than two gravities with a steady case ({summary})"],
                      summary="fewer than two gravities with a steady case", ci=ci)
    return Judged(within(ci, 1.0 - margin, 1.0 + margin), lines, summary=summary, ci=ci)


def judge_memory(side, g: Group, groups, level: float = 0.95):
    """Periodic memory of a group against 3 x its no-memory spread, by `side` (above/below)."""
    ci = memory_interval(g, level)
    noise = g.first.value("periodic_memory_noise")
    v = side(ci, 3 * noise) if np.isfinite(noise) else NOT_RESOLVED
    text = f"{g.label}: memory {ci_text(ci, '.3f')}, 3 x spread {fmt(3 * noise, '.3f')}"
    return Judged(*then(v, text), ci=ci, row=case_row(g, v, {"memory": ci_text(ci, ".3f"),
                                                     "3 x no-memory spread":
                                                     fmt(3 * noise, ".3f")}))


def case_row(g: Group, verdict: str, values: dict) -> dict:
    """A row of a finding's evidence table: the case, its numbers, its verdict."""
    return {"C_E": fmt(g.C_E, "g"), "C_I": fmt(g.C_I, "g"), "seeds": str(g.n_seeds),
            **values, "verdict": verdict}


def judge_free_flight(g: Group, groups, level: float = 0.95):
    if not g.has_velocity():
        return NOT_RESOLVED, f"{g.label}: no dump"
    frac = float(np.nanmin(g.values("free_flight_fraction")))
    v = REPRODUCED if frac >= 0.99 else NOT_REPRODUCED
    return Judged(*then(v, f"{g.label}: free-flight fraction {fmt(frac, '.4f')}"),
                  row=case_row(g, v, {"free-flight fraction (min over seeds)":
                                      fmt(frac, ".4f")}))


def r2_row(g: Group, v: str, level: float, extra: dict | None = None) -> dict:
    ci = r2_interval(g, level)
    return case_row(g, v, {**(extra or {}), "R^2": fmt(ci.value, ".4f"),
                           f"{100 * level:.4g}% interval": bounds_text(ci, ".4f"),
                           "perfect MB, 5%": fmt(r2_null_p05(g), ".4f")})


def judge_r2_poor(g: Group, groups, level: float = 0.95):
    if not g.has_velocity():
        return NOT_RESOLVED, f"{g.label}: no dump"
    v = below(r2_interval(g, level), 0.5)
    return Judged(*then(v, r2_text(g, level)), row=r2_row(g, v, level),
                  ci=r2_interval(g, level))


def judge_r2_high(g: Group, groups, level: float = 0.95):
    v, text = then(*judge_r2_at_least(g, 0.99, level))
    return Judged(v, text, row=r2_row(g, v, level), ci=r2_interval(g, level))


def judge_r2_mid(g: Group, groups, level: float = 0.95):
    if not g.has_velocity():
        return then(NOT_RESOLVED, f"{g.label}: no dump")
    ci = r2_interval(g, level)
    v = within(ci, 0.97, 0.99)
    text = r2_text(g, level)
    # noise only lowers R^2: above the band refutes the claim at any data
    # size, inside or below it counts only where a perfect Maxwellian
    # would have stayed above 0.99
    if not (ci.defined and ci.lo > 0.99):
        ok, why = r2_sufficient(g, 0.99)
        if not ok:
            v, text = NOT_RESOLVED, f"{text}; {why}"
    return Judged(*then(v, text), row=r2_row(g, v, level), ci=ci)


def judge_r2_low(g: Group, groups: list[Group], level: float = 0.95):
    ref = reference(groups, g.C_E)
    if ref is None or not (g.has_velocity() and ref.has_velocity()):
        return NOT_RESOLVED, f"{g.label}: no reference case at C_I >= 0.5 with a dump"
    a, b = r2_interval(g, level), r2_interval(ref, level)
    pair = f"{r2_text(g, level)} vs {r2_text(ref, level)}"
    d = welch_interval(ref.values("mb.r2"), g.values("mb.r2"), level)
    row = {"R^2 deficit": ci_text(d, ".4f"), "reference C_I": fmt(ref.C_I, "g"),
           "R^2 at the reference": ci_text(b, ".4f")}
    ref_ok, why = relaxed(ref)
    if not ref_ok:
        v, text = then(NOT_RESOLVED, f"{pair}; reference {why}")
    elif g.n_seeds >= 2 and ref.n_seeds >= 2:
        v, text = then(above_or_below(d, R2_SAME), f"{pair}; deficit {ci_text(d, '.4f')}, "
                       f"margin > {R2_SAME:g}")
    # one seed: the deficit must exceed what noise does to a perfect
    # Maxwellian, and the reference must be Maxwellian within its noise
    elif a.value >= b.value:
        v, text = then(NOT_REPRODUCED, pair)
    elif a.value < r2_null_p05(g) and b.value >= r2_null_p05(ref):
        v, text = then(REPRODUCED, pair)
    else:
        v, text = then(NOT_RESOLVED, pair)
    return Judged(v, text, row=r2_row(g, v, level, row), ci=d)


def judge_unsteady(g: Group, groups: list[Group], level: float = 0.95):
    ref = reference(groups, g.C_E)
    if ref is None:
        return NOT_RESOLVED, f"{g.label}: no reference case at C_I >= 0.5"
    a, b = g.interval("running_range", level), ref.interval("running_range", level)
    d = welch_interval(g.values("running_range"), ref.values("running_range"), level)
    v = sign_of(d) if g.n_seeds >= 2 and ref.n_seeds >= 2 else NOT_RESOLVED
    text = (f"{g.label}: range {ci_text(a, '.3g')} vs C_I = {ref.C_I:g}: "
            f"{ci_text(b, '.3g')}; excess {ci_text(d, '.3g')}")
    return Judged(*then(v, text), row=case_row(g, v, {
        "range excess": ci_text(d, ".3g"), "running-pressure range": ci_text(a, ".3g"),
        "reference C_I": fmt(ref.C_I, "g"), "range at the reference": ci_text(b, ".3g")}),
        ci=d)


def r2_change(members: list[Group], level: float) -> tuple[Interval, list[float]]:
    """The change of R^2 across the C_E range of these groups: slope x span, with its interval."""
    ces = levels(g.C_E for g in members)
    s = r2_slope(members, level)
    span = ces[-1] - ces[0] if ces else math.nan
    return Interval(s.value * span, s.lo * span, s.hi * span, s.n, s.method), ces


#: the rise of R^2 over the paper's gravities at C_I = 0.1 that counts as the paper's
#: "a larger C_E raises R^2" (doc/verdicts.md)
R2_RISE = 0.0


def judge_gravity_helps(members: list[Group], groups, level: float = 0.95):
    eff, ces = r2_change(members, level)
    v = NOT_RESOLVED if len(ces) < 2 else above_or_below(eff, R2_RISE)
    text = (f"R^2 change over C_E {fmt(ces[0] if ces else math.nan, 'g')}-"
            f"{fmt(ces[-1] if ces else math.nan, 'g')} at C_I = 0.1: {ci_text(eff, '.3g')} "
            f"from {eff.n} runs")
    return Judged(v, text, summary=f"change {ci_short(eff, '.3g')}, {eff.n} runs", ci=eff)


def several_gravities_with_dumps(groups: list[Group]) -> list[list[Group]]:
    """Per C_I >= 0.3 of the paper, its groups with dumps where they span two C_E or more."""
    batches = [with_dumps(at(c)(groups)) for c in (0.3, 0.5, 0.7)]
    return [b for b in batches if len(levels(g.C_E for g in b)) >= 2]


def judge_gravity_independent(members: list[Group], groups, level: float = 0.95):
    eff, ces = r2_change(members, level)
    v = within(eff, -R2_SAME, R2_SAME)
    text = (f"C_I = {members[0].C_I:g}: R^2 change over C_E {ces[0]:g}-{ces[-1]:g}: "
            f"{ci_text(eff, '.3g')}")
    return Judged(*then(v, text), ci=eff, row={
        "C_I": fmt(members[0].C_I, "g"), "R^2 change": fmt(eff.value, ".3g"),
        "runs": str(eff.n), f"{100 * level:.4g}% interval": bounds_text(eff, ".3g"),
        "verdict": v})


def judge_energy(g: Group, groups, level: float = 0.95):
    err = float(np.nanmax(g.values("analysis.energy_rel_error")))
    duration = float(np.nanmin(g.values("duration")))
    steps = int(np.nanmin(g.values("steps"))) if np.isfinite(g.values("steps")).any() else 0
    if not np.isfinite(err):
        v = NOT_RESOLVED
    else:
        v = REPRODUCED if err <= PAPER_ENERGY_ERROR else NOT_REPRODUCED
    text = (f"{g.label}: {fmt(err, '.2e')} after {fmt(duration, 'g')} time units "
            f"({steps} steps of {fmt(g.first.value('dt'), 'g')})")
    return Judged(*then(v, text), row=case_row(g, v, {
        "energy error (max)": fmt(err, ".2e"), "time units": fmt(duration, "g"),
        "steps": str(steps)}))


def judge_collision_probability(g: Group, groups: list[Group], level: float = 0.95):
    ci = g.interacting_fraction(level)
    p = g.C_I ** 2
    v = NOT_RESOLVED if ci.n < 30 else within(ci, p - FRACTION_MARGIN, p + FRACTION_MARGIN)
    text = (f"{g.label}: {ci_text(ci, '.4f')} at {100 * level:.4g}% of {ci.n} encounters, "
            f"C_I^2 = {p:.4g} +- {FRACTION_MARGIN:g}")
    return Judged(*then(v, text), ci=ci, row=case_row(g, v, {
        "interacting / encounters": fmt(ci.value, ".4f"),
        f"{100 * level:.4g}% interval": bounds_text(ci, ".4f"), "encounters": str(ci.n),
        "C_I^2": f"{p:.4g}"}))


def judge_identity(g: Group, groups, level: float = 0.95):
    worst = float(np.nanmax(g.values("analysis.momentum_residual")))
    walls = ("A", "B")
    if is_3d(g):
        # the z identity from walls.csv (analysis.identity_axes); the x, y ones again with it
        axes = [g.values(f"analysis.identity_axes.{a}") for a in "xyz"]
        worst = float(np.nanmax([worst, *np.concatenate(axes)]))
        walls = ("A", "B", "E", "F")
    hits = min(min(c.pressure.hits.get(w, 0) for w in walls) for c in g.cases)
    if hits == 0 or not np.isfinite(worst):
        return NOT_RESOLVED, f"{g.label}: no hits on wall {' or '.join(walls)}"
    v = REPRODUCED if worst <= IDENTITY_TOLERANCE else NOT_REPRODUCED
    text = f"{g.label}{' (3D)' if is_3d(g) else ''}: residual {fmt(worst, '.2e')}"
    return Judged(v, text, row=case_row(g, v, {"residual (max)": fmt(worst, ".2e"),
                                               f"hits on {'/'.join(walls)} (min)": str(hits)}))


# --------------------------------------------------------------------------
# texts that depend on the run (3D cases, the gravity of a delta_p finding)


_PER_WALL = {2: "N m g / L", 3: "N m g / L^2"}
_EOS = {2: "P_B L^2 = N kT + N m g L", 3: "P_B L^3 = N kT + N m g L"}


def _dims(groups: list[Group]) -> list[int]:
    return sorted({3 if is_3d(g) else 2 for g in groups})


def delta_p_key(members: list[Group]) -> str:
    return f"delta_p_CE{members[0].C_E:g}"


def delta_p_short(members: list[Group]) -> str:
    ce = members[0].C_E if members else math.nan
    if ce == 0:
        return "C_E = 0: P_B = P_A"
    return f"C_E = {ce:g}: P_B - P_A = {_PER_WALL[_dims(members)[0]] if members else ''}"


def delta_p_claim(members: list[Group]) -> str:
    ce = members[0].C_E
    dims = _dims(members)
    # in 3D the walls are faces of area L^2 and V = L^3 (the paper's 3D forms)
    law = " (2D), ".join(_PER_WALL[d] for d in dims) + (" (3D)" if dims == [2, 3] else "")
    if same(ce, 0.0):
        return ("Without gravity (C_E = 0) P_B - P_A = 0: the walls A and B see the same "
                "pressure (Figure 2 A-E)")
    return (f"(a) Under weak gravity, C_E = {ce:g}, the pressure on the downstream "
            f"wall B exceeds that on A: P_B - P_A = {law} in steady state "
            "(momentum balance; the modified equation of state "
            f"{', '.join(_EOS[d] for d in dims)})")


def delta_p_paper(members: list[Group]) -> str:
    dims = _dims(members)
    law = _PER_WALL[dims[-1]] if len(dims) == 1 else "N m g / L_W"
    return f"{law} = {fmt(members[0].delta_p_theory())}; shown without error bars"


def identity_claim(groups: list[Group]) -> str:
    return ("Exact momentum balance of the walls, any t (doc/model.md 2): "
            "I_B - I_A = N m g t - (Px(t) - Px(0)), I_D - I_C = -(Py(t) - Py(0))"
            + (", in 3D also I_F - I_E = -(Pz(t) - Pz(0))" if any(map(is_3d, groups)) else ""))


def identity_rule(groups: list[Group]) -> str:
    return (f"max relative residual over rows <= {IDENTITY_TOLERANCE:g} in every case"
            + (" and, in 3D, along every axis (analysis.identity_axes)"
               if any(map(is_3d, groups)) else ""))


# --------------------------------------------------------------------------
# the table of claims and its driver


Text = str | Callable[[list], str]


def one_scope(groups: list[Group]) -> list[list[Group]]:
    return [groups]


@dataclass(frozen=True)
class Claim:
    """One finding of the paper as a row of :data:`CLAIMS`.

    Attributes
    ----------
    key : str or callable
        The finding's identifier.
    select : callable
        Groups in scope -> the items judged: groups, or lists of groups.
    judge : callable
        ``judge(item, groups in scope, level) -> Judged`` (or a ``(verdict, line or
        lines)`` pair), ``level`` the family-wise level of each item.
    claim, paper, rule : str or callable
        The paper's claim, the paper's value and the rule of the verdict; a
        callable gets the groups in scope. A string is prose: its runs of
        white space (line breaks, indents) become single spaces.
    none : str or None
        Why the finding is not applicable when nothing is selected.
    scopes : callable
        All groups -> the scopes, each giving one finding (default: one scope).
    margin : str or callable
        The region of values that counts as the claim (doc/verdicts.md says why).
    paper_only : bool
        A claim of the paper's scene: judged only on groups of its box, gas and duration
        (:func:`paper_mismatch`), else not applicable. False: a check that fits any scene.
    steady : bool
        A claim about the steady state: only the groups that pass :func:`steady_state`
        are judged (the others are listed as not judged).
    """

    key: Text
    select: Callable[[list], list]
    judge: Callable
    claim: Text
    paper: Text
    rule: Text
    none: str | None = None
    scopes: Callable[[list], list] = one_scope
    short: Text = ""
    margin: Text = ""
    paper_only: bool = True
    steady: bool = False

    def __post_init__(self):
        for name in ("key", "claim", "paper", "rule", "none", "short", "margin"):
            value = getattr(self, name)
            if isinstance(value, str):
                object.__setattr__(self, name, " ".join(value.split()))


def _text(t: Text, groups: list[Group]) -> str:
    return t(groups) if callable(t) else t


def _judged(result) -> Judged:
    """A judge's result: a :class:`Judged`, or a plain ``(verdict, line or lines)`` pair."""
    if isinstance(result, Judged):
        return result
    verdict, lines = result
    return Judged(verdict, lines)


def _number(text: str) -> float:
    try:
        return float(str(text).split()[0])
    except (ValueError, IndexError):
        return math.nan


def default_summary(rows: list[dict], verdicts: list[str]) -> str:
    """One line over several items: the range of their first number, and the verdict counts."""
    if not rows:
        return ""
    main = next((k for k in rows[0] if k not in ("C_E", "C_I", "seeds", "verdict")), None)
    vals = np.array([_number(r.get(main, "")) for r in rows], dtype=float) if main else []
    what = (f"{len(rows)} cases" if "C_E" in rows[0] else
             f"{len(rows)} C_I" if "C_I" in rows[0] else f"{len(rows)} items")
    mixed = len(set(verdicts)) > 1
    counts = "; " + ", ".join(f"{verdicts.count(v)} {v}" for v in (
        REPRODUCED, NOT_REPRODUCED, NOT_RESOLVED) if v in verdicts) if mixed else ""
    if main and np.isfinite(vals).any():
        lo, hi = np.nanmin(vals), np.nanmax(vals)
        span = fmt(lo, ".4g") if lo == hi else f"{fmt(lo, '.4g')} to {fmt(hi, '.4g')}"
        name = f"{main} " if len(main) <= 12 else ""
        return f"{name}{span} ({what}{counts})"
    return f"{what}{counts}"


def judge_claim(c: Claim, groups: list[Group], plumbing: str = "") -> Finding:
    """One finding: every selected item judged at the family-wise level, the verdicts combined.

    With m items, each item's interval is at ``1 - 0.05 / m`` (Bonferroni), so that
    a true claim stays reproduced in at least 95% of repeated runs of the whole
    family, instead of failing on the one item in twenty that a 95% interval misses.
    Not applicable (with the reason as its line): every claim but the momentum identity
    in a plumbing check (``plumbing``, :func:`plumbing_check`); a claim of the paper on
    groups that are not the paper's scene; a claim about the steady state whose groups
    all fail :func:`steady_state`; a claim with nothing to judge (``none``).
    """
    f = Finding(_text(c.key, groups), _text(c.claim, groups), _text(c.paper, groups),
                rule=_text(c.rule, groups), short=_text(c.short, groups),
                margin=_text(c.margin, groups))

    def not_applicable(why: str) -> Finding:
        f.verdict, f.ours, f.summary = NOT_APPLICABLE, [why], why.split(":")[0].split(" (")[0]
        return f
    if plumbing and f.key != "identity":
        return not_applicable(plumbing)
    if c.paper_only and groups:
        mismatch = [paper_mismatch(g) for g in groups]
        if all(mismatch):
            return not_applicable(f"not the paper's scene ({mismatch[0]})")
        groups = [g for g, why in zip(groups, mismatch) if not why]
    left_out = []
    if c.steady:
        left_out = [(g, steady_state(g)[1]) for g in groups]
        left_out = [(g, why) for g, why in left_out if why]
        groups = [g for g in groups if g not in [x for x, _ in left_out]]
    items = c.select(groups)
    if not items:
        if left_out:
            return not_applicable("not steady: " + "; ".join(f"{g.label}: {why}"
                                                             for g, why in left_out))
        return not_applicable(c.none or "nothing to judge")
    level = family_level(len(items))
    verdicts, rows, summaries, evidence, protocol = [], [], [], None, None
    for item in items:
        j = _judged(c.judge(item, groups, level))
        verdicts.append(j.verdict)
        f.ours += j.lines
        if j.ci is not None:
            f.intervals.append(j.ci)
        if j.row is not None:
            rows.append(j.row)
        if j.summary:
            summaries.append(j.summary)
        evidence = j.evidence if j.evidence is not None else evidence
        protocol = j.protocol or protocol
    f.ours += [f"{g.label}: not judged, not steady ({why})" for g, why in left_out]
    f.verdict = combine([v for v in verdicts if v != NOT_APPLICABLE]) if any(
        v != NOT_APPLICABLE for v in verdicts) else NOT_APPLICABLE
    if rows:
        header = list(dict.fromkeys(k for r in rows for k in r))
        f.evidence = (header, [[r.get(k, "") for k in header] for r in rows])
    elif evidence is not None:
        f.evidence = evidence
    f.summary = summaries[0] if len(items) == 1 and summaries else \
        default_summary(rows, verdicts) or (f.ours[0] if f.ours else "")
    behind = scope_groups(items)
    f.cases = sum(g.n_seeds for g in behind)
    seeds = levels(g.n_seeds for g in behind)
    f.protocol = protocol or (f"{'/'.join(str(int(n)) for n in seeds) or 0} seed(s) per "
                              f"case; {len(items)} item(s), each at {100 * level:.4g}%")
    if seeds and seeds[0] < THIN_SEEDS and f.key not in ("identity", "free_flight", "energy"):
        f.thin = (f"{int(seeds[0])} seed(s) per case: a thin verdict (the intervals over seeds "
                  f"are wide; make run's protocol has 10, 20 at C_I = 0.1)")
        f.ours.append(f.thin)
    return f


def scope_groups(items: list) -> list[Group]:
    """The groups behind a finding's items (an item is a group or a list of groups)."""
    out = []
    for it in items:
        out += list(it) if isinstance(it, list) else [it]
    return [g for g in out if isinstance(g, Group)]


NO_CI_0 = "no case at C_I = 0"
NO_CI_01 = "no case at C_I = 0.1"
NO_CI_HIGH = "no case at C_I = 0.5 or 0.7"

def delta_p_margin_text(members: list[Group]) -> str:
    th = members[0].delta_p_theory() if members else math.nan
    m = delta_p_margin(members[0]) if members else math.nan
    return (f"[{fmt(th - m)}, {fmt(th + m)}]: N m g / L +- N m g / L at C_E = 0.01 "
            f"({fmt(m)}, the smallest gravity effect of the paper's sweep)")


def at_least_half(groups: list[Group]) -> list[Group]:
    """The groups at C_I >= 0.5 (the paper's 0.5 and 0.7, and C_I = 1)."""
    return [g for g in groups if at_least(g.C_I, 0.5)]


#: the paper's findings in the report's order
CLAIMS = (
    Claim(delta_p_key, one_scope, judge_delta_p, scopes=by_gravity, paper_only=False,
          short=delta_p_short, margin=delta_p_margin_text,
          claim=delta_p_claim, paper=delta_p_paper,
          rule="""P_B - P_A pooled over every case at this C_E that passes the steady-state
                  test (inverse-variance mean of the runs, each with its momentum-fluctuation
                  error; the theory does not depend on C_I; the others are shown, not
                  judged), 95% interval: inside the margin N m g / L +- N m g / L at
                  C_E = 0.01 -> reproduced; outside it -> not reproduced; else not
                  resolved. A steady case whose own interval (t over seeds, at the
                  family-wise level over the cases) lies outside the margin -> not
                  reproduced (the law would depend on C_I)"""),
    Claim("delta_p_slope", one_scope, judge_delta_p_slope, paper_only=False,
          short="P_B - P_A grows as N m g / L",
          margin="1 +- 0.2: the delta_p margin over the law's span (0.005 / 0.025)",
          claim="""(a) P_B - P_A grows with C_E (panels A, F, K, P and the rest): measured
                   P_B - P_A against N m g / L has slope 1 (Figure 5)""",
          paper="slope 1 (theory)",
          rule="""weighted least-squares slope over every steady run (weights from each
                  run's momentum-fluctuation error), 95% interval: inside 1 +- 0.2 ->
                  reproduced; outside -> not reproduced; else not resolved; fewer than two
                  gravities -> not applicable"""),
    Claim("periodic", at(0.0), partial(judge_memory, above), none=NO_CI_0,
          short="C_I = 0: periodic pressure",
          margin="memory above 3 x the no-memory spread 1/sqrt(pairs)",
          claim="""(b) C_I = 0: the wall pressure varies periodically (particles return
                   every free-flight round trip 2 (L - 2r) / v0)""",
          paper="periodic (Figure 2 A, F, K, P)",
          rule="""periodic memory = correlation of the block pressure with itself one round
                  trip later (walls A, B): interval (t over seeds, or one run's value +- z x
                  the no-memory spread 1/sqrt(pairs)) above 3 x that spread -> reproduced;
                  below it -> not reproduced; else not resolved"""),
    Claim("free_flight", at(0.0), judge_free_flight, none=NO_CI_0,
          short="C_I = 0: |v_x| stays v0",
          margin="at least 99% of the samples in the free-flight band",
          claim="""(b) C_I = 0: deterministic; each particle keeps its initial |v_x| = v0
                   (bent by gravity), v_x stays bimodal""",
          paper="all particles +-1",
          rule="""fraction of v_x samples with ||v_x| - v0| within the free-flight band
                  (gravity's 2 g L, plus 1e-3 v0): min over seeds >= 0.99 -> reproduced,
                  < 0.99 -> not reproduced; no dump -> not resolved"""),
    Claim("r2_poor", at(0.0), judge_r2_poor, none=NO_CI_0,
          short="C_I = 0: not Maxwellian",
          margin="R^2 below 0.5",
          claim="(b) C_I = 0: the v_x distribution is not Maxwell-Boltzmann (R^2 poor)",
          paper="R^2 poor (Figure 4 at C_I = 0)",
          rule="""R^2 (interval over seeds, or the single value) below 0.5 -> reproduced;
                  at or above 0.5 -> not reproduced"""),
    Claim("steady", at(0.5, 0.7), partial(judge_memory, below), none=NO_CI_HIGH,
          short="C_I = 0.5, 0.7: steady pressure",
          margin="memory below 3 x the no-memory spread",
          claim="""(b) C_I = 0.5, 0.7: the pressure approaches a steady state (no periodic
                   oscillation)""",
          paper="steady (Figure 2 D, E, ...)",
          rule="""periodic memory interval below 3 x the no-memory spread -> reproduced;
                  above -> not reproduced; else not resolved"""),
    Claim("r2_high", at_least_half, judge_r2_high, none="no case at C_I >= 0.5",
          paper_only=False, steady=True,
          short="C_I >= 0.5: R^2 >= 0.99",
          margin="R^2 >= 0.99 (the paper's 'R^2 = 0.99, or better')",
          claim="""(b), (d) C_I = 0.5, 0.7 (and 1): v_x follows Maxwell-Boltzmann,
                   R^2 >= 0.99, with or without gravity""",
          paper="R^2 >= 0.99 in all cases",
          rule="""in every steady case at C_I >= 0.5: R^2 interval over seeds (or the
                  single value) >= 0.99 -> reproduced; < 0.99 -> not reproduced if a perfect
                  Maxwellian with the same data gives R^2 >= 0.99 in 95% of draws, else not
                  resolved (sampling noise only lowers R^2)"""),
    Claim("r2_mid", at(0.3), judge_r2_mid, none="no case at C_I = 0.3", steady=True,
          short="C_I = 0.3: R^2 about 0.98",
          margin="R^2 in [0.97, 0.99]: 'about 0.98' to the paper's two decimals",
          claim="(b) C_I = 0.3: R^2 deteriorates to about 0.98, whatever C_E",
          paper="R^2 about 0.98",
          rule="""R^2 interval above 0.99 -> not reproduced; otherwise, with data enough
                  for a perfect Maxwellian to give R^2 >= 0.99 in 95% of draws: inside
                  [0.97, 0.99] -> reproduced, below it -> not reproduced; else not
                  resolved"""),
    Claim("r2_low", at(0.1), judge_r2_low, none=NO_CI_01,
          short="C_I = 0.1: R^2 clearly lower",
          margin="deficit above 0.01 (the paper's R^2 precision)",
          claim="""(b), (c) C_I = 0.1: transition from deterministic to statistical; R^2
                   clearly lower than at C_I >= 0.5""",
          paper="R^2 deteriorates significantly",
          rule="""R^2 at C_I = 0.1 against the same C_E's largest C_I >= 0.5, whose window
                  must be relaxed (else not resolved): with >= 2 seeds each, the deficit
                  R^2(reference) - R^2(0.1) with its Welch t interval: above 0.01 ->
                  reproduced, below 0.01 -> not reproduced, else not resolved; with one
                  seed, lower -> reproduced if it is below what a perfect Maxwellian gives
                  with its data (5% R^2) and the reference is not, not lower -> not
                  reproduced; otherwise not resolved"""),
    Claim("unsteady", at(0.1), judge_unsteady, none=NO_CI_01,
          short="C_I = 0.1: pressure unsettled",
          margin="range excess above 0 (the paper gives no size)",
          claim="""(c) C_I = 0.1: the pressure stays unstable (does not settle) while
                   C_I = 0.5, 0.7 settle""",
          paper="unstable (Figure 2 B, G, L, Q)",
          rule="""running-pressure range over the second half of the run, (max - min) /
                  mean, at C_I = 0.1 against the same C_E's largest C_I >= 0.5: the excess
                  range(0.1) - range(reference) over >= 2 seeds each with its Welch t
                  interval: above 0 -> reproduced, below 0 -> not reproduced; holding 0, or
                  one seed, not resolved"""),
    Claim("gravity_helps", lambda groups: [with_dumps(at(0.1)(groups))] if with_dumps(
        at(0.1)(groups)) else [], judge_gravity_helps, none=NO_CI_01,
          short="C_I = 0.1: gravity raises R^2",
          margin="R^2 change over the C_E range above 0 (the paper gives a direction)",
          claim="""(e) C_I = 0.1: a larger C_E stabilises the system and raises R^2
                   towards Maxwell-Boltzmann""",
          paper="R^2 rises with C_E (Figure 4 b, C_I = 0.1)",
          rule="""the change of R^2 across the C_E range at C_I = 0.1 (least-squares slope
                  of R^2 against C_E over every seed, times the range), 95% t interval:
                  above 0 -> reproduced; below 0 -> not reproduced; else, or fewer than 2
                  gravities, not resolved"""),
    Claim("gravity_independent", several_gravities_with_dumps, judge_gravity_independent,
          short="C_I >= 0.3: R^2 same for all C_E", steady=True,
          none="fewer than two C_E with dumps at any C_I >= 0.3",
          margin="R^2 change over the C_E range inside +-0.01 (the paper's R^2 precision)",
          claim="""(d) For C_I >= 0.3 the MB agreement does not depend on the gravity C_E
                   (0-5 %)""",
          paper="same R^2 for every C_E",
          rule="""change of R^2 across the C_E range (slope x range, 95% t interval) inside
                  +-0.01 -> reproduced; disjoint from +-0.01 -> not reproduced; else not
                  resolved"""),
    Claim("energy", every, judge_energy, paper_only=False,
          short="energy error <= 5e-6",
          margin="relative energy error at most 5e-6 (the paper's, at C_I = 0)",
          claim="""Relative total-energy error at most the paper's 5e-6 (its C_I = 0 run,
                   5e7 steps of 1e-5 over 500 time units), here in every case""",
          paper="<= 5e-6 (0.0005 %)",
          rule="""max over rows and seeds: <= 5e-6 -> reproduced, > 5e-6 -> not reproduced
                  (the max only grows with the run)"""),
    Claim("collision_probability", interacting, judge_collision_probability,
          short="interacting fraction = C_I^2", paper_only=False,
          none="no case with C_I > 0",
          margin="C_I^2 +- 0.005 (the paper's '49 %' to the percent)",
          claim="""p = C_I^2 of the encounters interact (paper: '49 % ... collided on
                   average when C_I = 0.7')""",
          paper="p = C_I^2 (0.49 at C_I = 0.7)",
          rule="""encounters drawn to interact / encounters begun, pooled over seeds, Wilson
                  interval: inside C_I^2 +- 0.005 -> reproduced, outside -> not reproduced,
                  else or fewer than 30 encounters -> not resolved"""),
    Claim("identity", every, judge_identity, paper_only=False,
          short="exact wall momentum balance", margin="residual <= 1e-8 (round-off)",
          claim=identity_claim, paper="exact (round-off)", rule=identity_rule),
    Claim("excess_pressure", eos_scope, judge_excess_pressure, none="no 2D case",
          paper_only=False, steady=True, margin=EOS_MARGIN,
          claim=EOS_CLAIM, paper=EOS_PAPER, rule=EOS_RULE, short=EOS_SHORT),
)


def all_findings(groups: list[Group]) -> list[Finding]:
    """Every finding of doc/model.md 2 judged on these case groups (the rows of :data:`CLAIMS`)."""
    plumbing = plumbing_check(groups)
    return [judge_claim(c, scope, plumbing) for c in CLAIMS for scope in c.scopes(groups)]


#: the columns of ``OUT/findings.csv``
FINDINGS_COLUMNS = ("id", "claim", "margin", "value", "interval", "cases", "verdict", "reason")


def findings_rows(findings: list[Finding]) -> list[dict]:
    """One row per finding for ``OUT/findings.csv``: its id, claim, margin, this run's value
    and interval(s) (one per item, ``;``-separated), the runs behind it and the verdict."""
    rows = []
    for f in findings:
        values = "; ".join(fmt(ci.value, ".6g") for ci in f.intervals)
        bounds = "; ".join(bounds_text(ci, ".6g") for ci in f.intervals)
        reason = f.ours[0] if f.verdict == NOT_APPLICABLE and f.ours else f.thin
        rows.append({"id": f.key, "claim": " ".join(f.claim.split()), "margin": f.margin,
                     "value": values or f.summary, "interval": bounds, "cases": f.cases,
                     "verdict": f.verdict, "reason": reason})
    return rows
