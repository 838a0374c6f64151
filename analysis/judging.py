"""The verdict rules every finding uses: the four verdicts, an interval against a margin or a
threshold, and parameters compared within round-off (doc/verdicts.md).

A leaf of :mod:`analysis`: :mod:`analysis.findings` and :mod:`analysis.eos` both build on it,
and it imports neither.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .stats import Interval

REPRODUCED = "reproduced"
NOT_REPRODUCED = "not reproduced"
NOT_RESOLVED = "not resolved"
NOT_APPLICABLE = "not applicable"
#: the verdicts in the report's order
VERDICTS = (REPRODUCED, NOT_REPRODUCED, NOT_RESOLVED, NOT_APPLICABLE)

#: C_E or C_I values this close are the same parameter (math.isclose)
PARAMETER_REL_TOL = 1e-9
PARAMETER_ABS_TOL = 1e-12


@dataclass
class Judged:
    """What a judge says of one item of a finding.

    Attributes
    ----------
    verdict : str
        The item's verdict.
    lines : list of str
        Its numbers in words (a single str is one line).
    row : dict or None
        Its row of the finding's evidence table, column -> text.
    summary, evidence, protocol
        The finding's own summary line, whole evidence table ``(header, rows)`` and
        protocol, for a judge of a finding's single item (empty: made by the driver).
    ci : Interval or None
        The item's deciding interval (for ``findings.csv``).
    """

    verdict: str
    lines: list
    row: dict | None = None
    summary: str = ""
    evidence: tuple | None = None
    protocol: str = ""
    ci: Interval | None = None

    def __post_init__(self):
        if isinstance(self.lines, str):
            self.lines = [self.lines]
        else:
            self.lines = list(self.lines)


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


def nonzero_and_holds(ci: Interval, expected: float) -> str:
    """Claim ``X = expected > 0``: holding it and excluding 0 reproduced, excluding it not."""
    if not ci.defined:
        return NOT_RESOLVED
    if not ci.contains(expected):
        return NOT_REPRODUCED
    if ci.lo > 0:
        return REPRODUCED
    return NOT_RESOLVED


def above_or_below(ci: Interval, threshold: float) -> str:
    """Claim ``X > threshold``: the interval above it reproduced, below it not reproduced."""
    if not ci.defined:
        return NOT_RESOLVED
    if ci.lo > threshold:
        return REPRODUCED
    if ci.hi < threshold:
        return NOT_REPRODUCED
    return NOT_RESOLVED


def sign_of(d: Interval) -> str:
    """Claim ``D > 0``: interval above 0 reproduced, below 0 not reproduced, else not resolved."""
    if not d.defined:
        return NOT_RESOLVED
    if d.lo > 0:
        return REPRODUCED
    if d.hi < 0:
        return NOT_REPRODUCED
    return NOT_RESOLVED


def point_interval(x: float, method: str = "single run") -> Interval:
    """A single value as a zero-width interval (for values whose noise is judged separately)."""
    return Interval(float(x), float(x), float(x), 1, method)


def then(verdict: str, text: str) -> tuple[str, str]:
    """A verdict and its line, the line ending ``-> verdict``."""
    return verdict, f"{text} -> {verdict}"


def same(a: float, b: float) -> bool:
    """The same C_E or C_I, within round-off."""
    return math.isclose(a, b, rel_tol=PARAMETER_REL_TOL, abs_tol=PARAMETER_ABS_TOL)


def at_least(a: float, b: float) -> bool:
    """``a >= b`` within round-off."""
    return a >= b or same(a, b)


def levels(values) -> list[float]:
    """The distinct values, sorted, those within round-off of a smaller one dropped."""
    out: list[float] = []
    for v in sorted(values):
        if not (out and same(v, out[-1])):
            out.append(v)
    return out
