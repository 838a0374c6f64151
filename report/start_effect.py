"""What belongs to the start: the C_I = 0.1 quantities with the paper's lattice start and with
a start without its degeneracy, side by side (doc/model.md 1, doc/verdicts.md).

The lattice start puts every particle on the grid with each velocity component +-v0. Two
particles that have not yet collided can then meet only head-on, along an axis or a
diagonal, and such a contact merely swaps their velocities; gravity (curved paths), the
walls and the finite duration of a soft contact break this degeneracy. At C_I = 0.1, with
about 3.6 interacting collisions per particle before the window, the start still shows.
A scene whose sweep has ``particles.start`` over the lattice and another start at C_I = 0.1
gets this section: per start and C_E, R^2 of v_x and the running-pressure range with their
intervals, and per start the change of R^2 over the C_E range (finding gravity_helps's
statistic), so the report can say which of the paper's C_I = 0.1 effects the start makes.
"""

from __future__ import annotations

from analysis.ensemble import Group, start_of
from analysis.findings import R2_RISE, R2_SAME, above_or_below, at, r2_change, r2_interval, reference, \
    with_dumps
from analysis.stats import ci_text, fmt, welch_interval

HEADER = ["start", "C_E", "seeds", "R^2 of v_x", "R^2 deficit to the reference",
          "running-pressure range"]


def group_start(g: Group) -> str:
    return start_of(g.first.summary)


def start_groups(groups: list[Group]) -> dict[str, list[Group]]:
    """The C_I = 0.1 groups with dumps, by start; empty unless there are two starts."""
    by: dict[str, list[Group]] = {}
    for g in with_dumps(at(0.1)(groups)):
        by.setdefault(group_start(g), []).append(g)
    return by if len(by) >= 2 and "lattice" in by else {}


def start_blocks(groups: list[Group]) -> list:
    """The report's section (blocks of :mod:`report.document`), or none."""
    by = start_groups(groups)
    if not by:
        return []
    lattice = [g for g in groups if group_start(g) == "lattice"]
    rows, changes = [], []
    for start, members in by.items():
        for g in sorted(members, key=lambda g: g.C_E):
            ref = reference(lattice, g.C_E)
            deficit = (welch_interval(ref.values("mb.r2"), g.values("mb.r2"))
                       if ref is not None and ref.has_velocity() else None)
            rows.append([start, fmt(g.C_E, "g"), str(g.n_seeds),
                         ci_text(r2_interval(g), ".4f"),
                         ci_text(deficit, ".4f") if deficit is not None else "no reference",
                         ci_text(g.interval("running_range"), ".3g")])
        change, ces = r2_change(members, 0.95)
        verdict = above_or_below(change, R2_RISE) if len(ces) >= 2 else "not resolved"
        changes.append(f"{start} start: R^2 change over C_E {fmt(ces[0], 'g')}-"
                       f"{fmt(ces[-1], 'g')} = {ci_text(change, '.3g')} from {change.n} runs "
                       f"(gravity_helps's statistic: {verdict} against a rise above 0)")
    others = [k for k in by if k != "lattice"]
    for other in others:
        for name, dotted, what in (("R^2", "mb.r2", "the R^2 of v_x"),
                                   ("range", "running_range", "the running-pressure range")):
            diffs = []
            for g in by["lattice"]:
                h = next((x for x in by[other] if abs(x.C_E - g.C_E) < 1e-12), None)
                if h is not None:
                    diffs.append(welch_interval(h.values(dotted), g.values(dotted)))
            if not diffs:
                continue
            apart = sum(1 for d in diffs if d.defined and (d.lo > 0 or d.hi < 0))
            lo = min(d.value for d in diffs)
            hi = max(d.value for d in diffs)
            owner = ("the start makes it" if apart == len(diffs) else
                     "it belongs to the gas" if apart == 0 else "partly the start's")
            changes.append(f"{what}, {other} minus lattice: {fmt(lo, '.3g')} to {fmt(hi, '.3g')} "
                           f"over the {len(diffs)} C_E, the 95% Welch interval excluding 0 at "
                           f"{apart} of them: {owner}")
    return [("h", 2, "What belongs to the start (C_I = 0.1)"),
            ("p", "The same C_I = 0.1 cases with the paper's lattice start and with a start "
                  "without its degeneracy (particles.start; doc/model.md). On the lattice, "
                  "each velocity component is +-v0 and two particles that have not collided "
                  "can meet only head-on, which merely swaps their velocities; gravity, the "
                  "walls and the soft contact break that. An effect that differs between the "
                  "starts belongs to the start; one that both show belongs to the gas. The "
                  "reference of the deficit is the same C_E's largest C_I >= 0.5 (lattice). "
                  f"95% intervals; the paper's R^2 precision is {R2_SAME:g}."),
            ("table", HEADER, rows), ("list", changes)]


