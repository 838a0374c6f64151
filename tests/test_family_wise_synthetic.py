"""The family-wise rule of the findings on synthetic 20-case families (no LAMMPS).

A true claim judged per case at 95% fails the whole finding whenever one case
in the family falls outside its interval, which for 20 independent cases
happens in 1 - 0.95^20 = 64% of runs. The findings' driver
(:func:`analysis.findings.judge_claim`) puts each of a finding's m items at
1 - 0.05 / m instead; this checks, over many repeated families drawn with the
claim true, that the finding then stays reproduced at least 95% of the time,
and that the per-case rule does not.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats as sps

from analysis.ensemble import Group
from analysis.findings import (CLAIMS, NOT_REPRODUCED, REPRODUCED, Claim, combine,
                               judge_claim)
from analysis.stats import family_level, t_interval, wilson_interval

FAMILIES = 1500
CASES = 20


def test_family_level_synthetic_bonferroni():
    assert family_level(1) == 0.95
    assert math.isclose(family_level(20), 1 - 0.0025)
    # all m intervals hold together with probability >= 1 - sum of the misses
    assert (1 - (1 - family_level(20))) ** 20 >= 0.95


def t_claim() -> Claim:
    """A claim 'the mean is 0' per case, each case five seeds: the t interval at the level
    the driver gives holds 0 -> reproduced, else not reproduced."""
    def judge(item, groups, level):
        return (REPRODUCED if t_interval(item, level).contains(0.0) else NOT_REPRODUCED,
                "case")
    return Claim("mean_zero", lambda groups: groups, judge, claim="mean 0", paper="0",
                 rule="t interval holds 0", paper_only=False)


def test_family_wise_synthetic_keeps_a_true_claim_reproduced():
    rng = np.random.default_rng(11)
    claim = t_claim()
    fam = per_case = 0
    for _ in range(FAMILIES):
        family = list(rng.normal(0.0, 1.0, size=(CASES, 5)))  # the claim is true in every case
        fam += judge_claim(claim, family).verdict == REPRODUCED
        per_case += combine([REPRODUCED if t_interval(x, 0.95).contains(0.0) else
                             NOT_REPRODUCED for x in family]) == REPRODUCED
    # expected (1 - 0.0025)^20 = 0.951 and 0.95^20 = 0.358
    fw = wilson_interval(fam, FAMILIES)
    pc = wilson_interval(per_case, FAMILIES)
    assert fw.hi >= 0.95, fw
    assert pc.hi < 0.5, pc
    assert abs(pc.value - 0.95 ** CASES) < 4 * math.sqrt(0.36 * 0.64 / FAMILIES)


def binomial_group(rng, C_I: float, seeds: int = 5, encounters: int = 500_000) -> Group:
    """A group whose cases hold only what judge_collision_probability reads."""
    class Case:
        def __init__(self, k):
            self.k = k

        def value(self, dotted):
            return {"encounters": encounters, "interacting_encounters": self.k}[dotted]
    ks = rng.binomial(encounters, C_I ** 2, size=seeds)
    return Group(0.0, C_I, [Case(int(k)) for k in ks])


def test_family_wise_synthetic_collision_probability_finding():
    """The real finding p = C_I^2 on 20 groups drawn with p = C_I^2 exactly (binomial)."""
    claim = next(c for c in CLAIMS if c.key == "collision_probability")
    rng = np.random.default_rng(5)
    c_is = np.linspace(0.1, 0.8, CASES)
    fam = per_case = 0
    n = 500
    for _ in range(n):
        groups = [binomial_group(rng, ci) for ci in c_is]
        f = judge_claim(claim, groups)
        fam += f.verdict == REPRODUCED
        per_case += all(g.interacting_fraction(0.95).contains(g.C_I ** 2) for g in groups)
    assert len(f.ours) == CASES and "99.75%" in f.ours[0]
    fw = wilson_interval(fam, n)
    assert fw.hi >= 0.95, fw
    assert wilson_interval(per_case, n).hi < 0.5
    # and the family-wise interval still refutes a false claim: p off by 10% in one case
    groups = [binomial_group(rng, ci) for ci in c_is]
    groups[7] = binomial_group(rng, math.sqrt(1.10) * c_is[7])
    groups[7].C_I = c_is[7]
    assert judge_claim(claim, groups).verdict == NOT_REPRODUCED
    # the level: the z of 1 - 0.05 / 20
    assert math.isclose(sps.norm.ppf(1 - 0.0025 / 2), 3.0233, rel_tol=1e-4)
