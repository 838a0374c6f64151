"""Seed ensembles: cases that differ only in ``seed``, with Student-t intervals over seeds.

A per-seed number becomes a mean and a 95% confidence interval over seeds;
with one seed the interval is the single run's own (for P_B - P_A, from the
gas momentum fluctuation) or undefined. Velocity histograms are also pooled
over seeds and fitted once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .case import CaseResult
from .maxwell import MBFit, fit_maxwell_boltzmann, null_r2_band
from .stats import Interval, normal_interval, t_interval, wilson_interval

#: parameters that, with C_E and C_I, make two cases the same physics (all but seed, and how
#: the seed was derived); the start is the physics of the transient (doc/model.md 1)
GROUP_KEYS = ("scene", "preset", "C_E", "C_I", "N", "L", "r", "m", "v0", "dt", "duration", "K",
              "dimension", "start", "jitter")


@dataclass
class Group:
    """The cases of one (C_E, C_I) that differ only by seed.

    Attributes
    ----------
    C_E, C_I : float
        The paper's energy ratio and interaction parameter.
    cases : list of CaseResult
        One per seed, sorted by seed.
    pooled : MBFit or None
        Fit of the v_x histogram pooled over seeds.
    pooled_r2_null : ndarray
        5/50/95% R^2 of a perfect Maxwellian with the pooled data (-).
    """

    C_E: float
    C_I: float
    cases: list
    pooled: MBFit | None = None
    pooled_r2_null: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))

    @property
    def n_seeds(self) -> int:
        return len(self.cases)

    @property
    def label(self) -> str:
        return f"(C_E, C_I) = ({self.C_E:g}, {self.C_I:g})"

    @property
    def first(self) -> CaseResult:
        return self.cases[0]

    def values(self, dotted: str) -> np.ndarray:
        """The number ``dotted`` of every seed (nan where absent)."""
        return np.array([c.value(dotted) for c in self.cases], dtype=float)

    def interval(self, dotted: str, level: float = 0.95) -> Interval:
        """Mean over seeds with its Student-t interval (undefined bounds with one seed)."""
        return t_interval(self.values(dotted), level)

    def delta_p(self, level: float = 0.95) -> Interval:
        """P_B - P_A over the steady window: Student t over seeds, or the single run's
        normal interval from its momentum fluctuation."""
        if self.n_seeds >= 2:
            return t_interval(self.values("analysis.delta_p"), level)
        ci = self.first.delta_p_ci
        return normal_interval(ci.value, self.first.value("delta_p_err"), level, n=1,
                               method=ci.method)

    def delta_p_theory(self) -> float:
        return self.first.value("delta_p_theory") if np.isfinite(
            self.first.value("delta_p_theory")) else self.first.pressure.delta_p_theory

    def interacting_fraction(self, level: float = 0.95) -> Interval:
        """Encounters drawn to interact / encounters begun, pooled over seeds (Wilson)."""
        succ = np.nansum(self.values("interacting_encounters"))
        trials = np.nansum(self.values("encounters"))
        return wilson_interval(int(succ), int(trials), level=level)

    def has_velocity(self) -> bool:
        return all(c.velocity is not None for c in self.cases)

    def pool(self, n_null: int = 200) -> None:
        """Fit the v_x histogram pooled over every seed (needs every seed's dump)."""
        if not self.has_velocity():
            return
        c0 = self.first
        samples = np.concatenate([c.velocity.samples["vx"].astype(float) for c in self.cases])
        m = float(c0.summary["m"])
        d = int(c0.summary.get("dimension", 2))
        bins = len(c0.velocity.vx.pdf)
        self.pooled = fit_maxwell_boltzmann(samples, m, "component", d, bins)
        n_eff = int(sum(c.velocity.n_eff for c in self.cases))
        self.pooled.extra = {"n_eff": n_eff}
        if self.n_seeds == 1:
            # the same histogram as the case's own: its band applies
            self.pooled_r2_null = np.asarray(c0.velocity.r2_null)
        elif n_null:
            self.pooled_r2_null = null_r2_band(self.pooled, n_eff, n_null)


def start_of(summary: dict) -> str:
    """A case's initial state (``particles.start``; a record without it had the lattice)."""
    return str(summary.get("start") or "lattice")


def has_steady_state(C_I: float) -> bool:
    """Whether a gas at this C_I reaches a steady state: only with collisions (C_I > 0). At
    C_I = 0 it bounces coherently with one period, so a window's wall pressures, and its
    P_B - P_A, are set by the phase of that bounce at the window's ends, the same for every
    seed (doc/model.md)."""
    return C_I > 1e-12


def group_key(case: CaseResult) -> tuple:
    return tuple(case.summary.get(k) for k in GROUP_KEYS)


def make_groups(cases: list[CaseResult], n_null: int = 200) -> list[Group]:
    """Group cases over seeds, sorted by (C_E, C_I); pooled fits made."""
    by_key: dict[tuple, list[CaseResult]] = {}
    for c in cases:
        by_key.setdefault(group_key(c), []).append(c)
    groups = []
    for members in by_key.values():
        members.sort(key=lambda c: (str(type(c.seed)), c.seed if c.seed is not None else 0))
        g = Group(members[0].C_E, members[0].C_I, members)
        g.pool(n_null)
        groups.append(g)
    groups.sort(key=lambda g: (g.C_E, g.C_I, str(g.first.summary.get("scene"))))
    return groups


def grid_layout(groups: list[Group]):
    """The paper's panel grid: columns C_E, rows C_I, letters running down the columns.

    Returns
    -------
    (list of float, list of float, dict)
        Sorted C_E values (columns), sorted C_I values (rows), and
        ``(C_E, C_I) -> (row, column, letter)``. With the paper's 4 x 5 sweep the
        letters are its panels A-T (A-E: C_E = 0, C_I rising).
    """
    ces = sorted({g.C_E for g in groups})
    cis = sorted({g.C_I for g in groups})
    cells = {}
    for j, ce in enumerate(ces):
        for i, ci in enumerate(cis):
            k = j * len(cis) + i
            letter = chr(ord("A") + k) if k < 26 else f"A{k - 25}"
            cells[(ce, ci)] = (i, j, letter)
    return ces, cis, cells
