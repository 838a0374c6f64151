"""The findings table (analysis.findings.CLAIMS) and its driver on synthetic case groups (no LAMMPS).

Every case is made by hand: the numbers a finding reads are set so that its
verdict follows from its rule by a line of arithmetic (given beside each
group), and the driver must give exactly those verdicts. The intervals the
findings use (scipy.stats) are checked against their closed forms.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats as sps

from analysis.case import CaseResult
from analysis.ensemble import Group
from analysis.findings import (CLAIMS, NOT_APPLICABLE, NOT_REPRODUCED, NOT_RESOLVED, REPRODUCED,
                               Finding,
                               all_findings, at, by_gravity, judge_claim, levels)
from analysis.stats import Interval, ci_text, fmt, slope_interval, t_bounds, t_interval, \
    wilson_interval

N, L, R, M, V0 = 400, 20.0, 0.2, 1.0, 1.0


def nmg_over_l(C_E: float) -> float:
    return N * M * (C_E * V0 ** 2 / (2 * L)) / L


#: per C_I: (mean R^2, its seed offset, 5% null R^2, periodic memory, memory seed offset,
#: running-pressure range, range seed offset); five seeds at mean + offset x (-1, -1, 0, 1,
#: 1): standard deviation = offset, a t interval at level q is mean +- t_(4, q) offset / sqrt 5
PER_C_I = {
    0.0: (0.05, 0.001, 0.98, 0.9, 0.02, 0.05, 0.001),
    0.1: (0.95, 0.002, 0.90, 0.3, 0.02, 0.05, 0.001),
    0.3: (0.98, 0.0005, 0.995, 0.1, 0.02, 0.02, 0.001),
    0.5: (0.998, 0.0001, 0.998, 0.0, 0.01, 0.01, 0.001),
    0.7: (0.999, 0.0001, 0.998, 0.0, 0.01, 0.01, 0.001),
}


def case(C_E: float, C_I: float, seed: int, *, sign: int, r2=None, dump=True, delta_p=None,
         energy=1e-7, interacting=None) -> CaseResult:
    r2_mean, r2_off, null, mem, mem_off, rng_mean, rng_off = PER_C_I[round(C_I, 6)]
    r2 = r2_mean if r2 is None else r2
    th = nmg_over_l(C_E)
    dp = th if delta_p is None else delta_p
    encounters = 0 if C_I == 0 else 10_000
    inter = round(C_I ** 2 * encounters) if interacting is None else interacting
    summary = {
        "case_id": f"CE{C_E:g}_CI{C_I:g}_seed{seed}", "seed": seed, "C_E": C_E, "C_I": C_I,
        "N": N, "L": L, "r": R, "m": M, "v0": V0, "dimension": 2, "g": C_E * V0 ** 2 / (2 * L),
        "dt": 1e-5, "duration": 500.0, "steps": 50_000_000,
        "mb": {"r2": r2 + sign * r2_off, "r2_null_p05": null} if dump else None,
        "periodic_memory": mem + sign * mem_off, "periodic_memory_noise": 0.1,
        "running_range": rng_mean + sign * rng_off,
        "free_flight_fraction": 1.0 if dump else None,
        "encounters": encounters, "interacting_encounters": inter,
        "delta_p_err": 0.005, "delta_p_theory": th,
        "analysis": {"delta_p": dp + sign * 0.0005, "momentum_residual": 1e-14,
                     "energy_rel_error": energy},
    }
    pressure = SimpleNamespace(kT_kinetic=1.0, hits={"A": 100, "B": 100, "C": 100, "D": 100},
                               steady_window=(250.0, 500.0), delta_p_theory=th,
                               delta_p_ci=Interval(dp, dp - 0.01, dp + 0.01, 1, "momentum"))
    return CaseResult(Path(summary["case_id"]), summary, pressure,
                      SimpleNamespace() if dump else None, (250.0, 500.0) if dump else None)


SIGNS = (-1, -1, 0, 1, 1)


def group(C_E: float, C_I: float, **kw) -> Group:
    return Group(C_E, C_I, [case(C_E, C_I, k + 1, sign=sign, **kw)
                            for k, sign in enumerate(SIGNS)])


def paper_grid(C_E=(0.0, 0.05), C_I=(0.0, 0.1, 0.3, 0.5, 0.7)) -> list[Group]:
    """Two gravities x five C_I, two seeds each, with the special cases below."""
    groups = []
    for ce in C_E:
        for ci in C_I:
            kw = {}
            if ci == 0.1 and ce > 0:
                kw["r2"] = 0.97  # R^2 at C_I = 0.1 rises with C_E
                kw["delta_p"] = 0.06  # t interval 0.06 +- 0.001 excludes N m g / L = 0.025
            if ci == 0.0 and ce > 0:
                kw["energy"] = 1e-5  # above the paper's 5e-6
                kw["delta_p"] = -0.5  # C_I = 0: no steady state, not judged
            if ci == 0.3 and ce > 0:
                kw["dump"] = False  # no velocity histogram
            if ci == 0.7 and ce > 0:
                kw["interacting"] = 6000  # 0.6 of the encounters, not C_I^2 = 0.49
            groups.append(group(ce, ci, **kw))
    return groups


#: the verdicts, each by its rule:
EXPECTED = {
    # C_E = 0: pooled over the 4 C_I > 0 x 5 seeds, each with error 0.005: 0 +- 1.96 x
    # 0.005 / sqrt 20 = +-0.0022 holds 0 with half-width <= 0.005 (N m g / L at C_E =
    # 0.01); each case 0 +- t_(4, 1 - 0.05 / 8) 0.0005 / sqrt 5 = +-0.001 holds 0
    "delta_p_CE0": REPRODUCED,
    # C_E = 0.05, C_I = 0.1: that case's 0.06 +- 0.001 (family-wise) excludes 0.025; the
    # C_I = 0 case's -0.5 is not judged (no steady state)
    "delta_p_CE0.05": NOT_REPRODUCED,
    # the weighted slope over C_I > 0 is pulled off 1 by the C_I = 0.1 group: (0.06 + 0.025
    # x 3) / 4 / 0.025 = 1.35, far outside its interval
    "delta_p_slope": NOT_REPRODUCED,
    # memory 0.9 +- t_(4, 0.99375) 0.02 / sqrt 5 = +-0.043 at C_I = 0: above 3 x 0.1
    "periodic": REPRODUCED,
    "free_flight": REPRODUCED,
    # R^2 = 0.05 +- 0.002 < 0.5
    "r2_poor": REPRODUCED,
    # memory 0 +- t_(4, 1 - 0.05 / 8) 0.01 / sqrt 5 = +-0.025 at C_I = 0.5, 0.7: below 0.3
    "steady": REPRODUCED,
    # R^2 0.998 +- 0.0003 and 0.999 +- 0.0003 >= 0.99
    "r2_high": REPRODUCED,
    # C_E = 0: 0.98 +- 0.0012 inside [0.97, 0.99] (null 0.995); C_E = 0.05: no dump
    "r2_mid": NOT_RESOLVED,
    # 0.95 +- 0.004 and 0.97 +- 0.004 below the C_I = 0.7 reference 0.999 +- 0.0003
    "r2_low": REPRODUCED,
    # range 0.05 +- 0.002 above the reference's 0.01 +- 0.002
    "unsteady": REPRODUCED,
    # R^2 change over C_E 0-0.05: 0.02, its interval (t with 8 degrees of freedom) above 0
    "gravity_helps": REPRODUCED,
    # C_I = 0.5, 0.7 (0.3 has one C_E with a dump): slope 0, change within +-0.0003
    "gravity_independent": REPRODUCED,
    # 1e-7 at C_E = 0, 1e-5 > 5e-6 at C_E = 0.05
    "energy": NOT_REPRODUCED,
    # C_I = 0.7, C_E = 0.05: 0.6 of 50000 encounters excludes 0.49
    "collision_probability": NOT_REPRODUCED,
    "identity": REPRODUCED,
    # no wall pressures in these cases: no excess pressure to judge
    "excess_pressure": NOT_RESOLVED,
}


def verdicts(findings: list[Finding]) -> dict:
    return {f.key: f.verdict for f in findings}


def test_findings_table_synthetic_known_verdicts():
    """The driver over the table gives the verdict each rule gives by hand."""
    findings = all_findings(paper_grid())
    assert verdicts(findings) == EXPECTED
    by_key = {f.key: f for f in findings}
    assert by_key["r2_mid"].ours[1] == "(C_E, C_I) = (0.05, 0.3): no dump -> not resolved"
    assert by_key["gravity_independent"].ours[0].startswith(
        "C_I = 0.5: R^2 change over C_E 0-0.05: ")
    assert ("(C_E, C_I) = (0.05, 0): 1.00e-05 after 500 time units (50000000 steps of 1e-05) "
            "-> not reproduced") in by_key["energy"].ours
    assert len(by_key["energy"].ours) == 10  # every group
    # one line per group the finding is about, and none for the others
    assert len(by_key["steady"].ours) == 4
    assert len(by_key["identity"].ours) == 10
    assert len(by_key["collision_probability"].ours) == 8


def test_findings_table_synthetic_empty_selections():
    """Without the C_I a finding is about, its 'none' line and not applicable."""
    findings = {f.key: f for f in all_findings(paper_grid(C_E=(0.0,), C_I=(0.5,)))}
    assert findings["r2_poor"].ours == ["no case at C_I = 0"]
    assert findings["r2_low"].ours == ["no case at C_I = 0.1"]
    assert findings["r2_mid"].ours == ["no case at C_I = 0.3"]
    assert findings["gravity_independent"].ours == [
        "fewer than two C_E with dumps at any C_I >= 0.3"]
    for key in ("r2_poor", "r2_low", "r2_mid", "unsteady", "gravity_independent"):
        assert findings[key].verdict == NOT_APPLICABLE, key
    assert findings["energy"].verdict == REPRODUCED  # about every group
    # the identity has no 'none' line: it is about every group
    assert findings["identity"].ours == ["(C_E, C_I) = (0, 0.5): residual 1.00e-14"]


def test_findings_table_synthetic_parameters_within_round_off():
    """C_E and C_I off by round-off (0.1 + 0.2 - 0.2) select and group as the exact values."""
    exact = paper_grid()
    off = paper_grid()
    for g in off:
        for c in g.cases:
            if math.isclose(g.C_I, 0.1):
                c.summary["C_I"] = (0.1 + 0.2) - 0.2  # 0.10000000000000003
            if g.C_E > 0 and g.C_I in (0.1, 0.5):
                c.summary["C_E"] = math.nextafter(0.05, 1.0)  # 0.05000000000000001
        g.C_I, g.C_E = g.first.C_I, g.first.C_E
    assert any(g.C_I != 0.1 and math.isclose(g.C_I, 0.1) for g in off)
    assert len({g.C_E for g in off}) == 3
    a, b = all_findings(exact), all_findings(off)
    assert [(f.key, f.verdict, len(f.ours)) for f in a] == \
        [(f.key, f.verdict, len(f.ours)) for f in b]
    assert [f.ours for f in a if "gravity" not in f.key] == \
        [f.ours for f in b if "gravity" not in f.key]
    assert [len(s) for s in by_gravity(off)] == [5, 5]
    assert len(at(0.1)(off)) == 2
    assert levels([0.05, 0.0, 0.05 + 1e-15, 0.0 + 1e-14]) == [0.0, 0.05]


def test_findings_table_synthetic_rows():
    """One row per finding (delta_p one per gravity); prose folded to single spaces."""
    assert [c.key for c in CLAIMS if isinstance(c.key, str)] == [
        "delta_p_slope", "periodic", "free_flight", "r2_poor", "steady", "r2_high", "r2_mid",
        "r2_low", "unsteady", "gravity_helps", "gravity_independent", "energy",
        "collision_probability", "identity", "excess_pressure"]
    groups = paper_grid()
    for c in CLAIMS:
        f = judge_claim(c, groups)
        for text in (f.claim, f.paper, f.rule):
            assert text and text == " ".join(text.split())
    rule = {c.key: c.rule for c in CLAIMS}["r2_poor"]
    assert rule == ("R^2 (interval over seeds, or the single value) below 0.5 -> reproduced; "
                    "at or above 0.5 -> not reproduced")


# --------------------------------------------------------------------------
# the intervals (scipy.stats) against their closed forms


def test_stats_synthetic_t_interval_closed_form():
    x = np.array([0.9, 1.3, 1.1, 0.7, 1.6])
    ci = t_interval(x, level=0.9)
    q = sps.t.ppf(0.95, 4)
    half = q * x.std(ddof=1) / math.sqrt(5)
    assert ci.lo == pytest.approx(x.mean() - half, rel=1e-14)
    assert ci.hi == pytest.approx(x.mean() + half, rel=1e-14)
    lo, hi = t_bounds(np.array([1.0, 2.0]), np.array([0.0, 0.5]), 3)
    assert list(lo) == [1.0, 2.0 - 0.5 * sps.t.ppf(0.975, 3)]
    assert list(hi) == [1.0, 2.0 + 0.5 * sps.t.ppf(0.975, 3)]


@pytest.mark.parametrize("k,n,level", [(0, 50, 0.95), (7, 50, 0.95), (50, 50, 0.99),
                                       (136_000, 277_604, 1 - 0.05 / 16)])
def test_stats_synthetic_wilson_closed_form(k, n, level):
    z = sps.norm.ppf(0.5 + level / 2)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    ci = wilson_interval(k, n, level)
    assert ci.value == p and ci.n == n
    assert ci.lo == pytest.approx(centre - half, rel=1e-12, abs=1e-15)
    assert ci.hi == pytest.approx(centre + half, rel=1e-12, abs=1e-15)
    assert not wilson_interval(0, 0).defined


def test_stats_synthetic_slope_closed_form():
    rng = np.random.default_rng(3)
    x = np.repeat([0.0, 0.01, 0.03, 0.05], 3)
    y = 0.2 * x + rng.normal(0, 0.003, x.size)
    xm = x - x.mean()
    sxx = float((xm ** 2).sum())
    slope = float((xm * (y - y.mean())).sum() / sxx)
    se = math.sqrt(float(((y - y.mean() - slope * xm) ** 2).sum()) / (x.size - 2) / sxx)
    q = sps.t.ppf(0.975, x.size - 2)
    ci = slope_interval(x, y)
    assert ci.value == pytest.approx(slope, rel=1e-12)
    assert ci.lo == pytest.approx(slope - q * se, rel=1e-12)
    assert ci.hi == pytest.approx(slope + q * se, rel=1e-12)
    two = slope_interval([0.0, 1.0], [1.0, 3.0])
    assert two.value == pytest.approx(2.0) and not two.defined
    assert math.isnan(slope_interval([1.0, 1.0, 1.0], [1.0, 2.0, 3.0]).value)


def test_stats_synthetic_number_text():
    """The one number formatter of the analysis."""
    assert fmt(0.0123456) == "0.01235"
    assert fmt(None) == "n/a" and fmt(math.nan) == "n/a"
    assert fmt(math.inf) == "inf" and fmt(-math.inf) == "-inf"
    assert fmt(3.0, "g") == "3"
    assert ci_text(Interval(1.0, 0.5, 1.5, 3, "student-t"), ".3g") == \
        "1 [0.5, 1.5] (t over 3 seeds)"
    assert ci_text(Interval(1.0, 1.0, 1.0, 1, "single run")) == "1 (single run)"
    assert ci_text(Interval(1.0, math.nan, math.nan, 1, "student-t")) == "1 (no interval)"
    assert ci_text(Interval(math.nan, math.nan, math.nan, 0, "student-t")) == "n/a"


def test_stats_synthetic_welch_and_weighted_mean_closed_form():
    from analysis.stats import weighted_mean_interval, welch_interval
    a = np.array([1.0, 1.4, 0.9, 1.3, 1.1])
    b = np.array([0.2, 0.5, 0.1])
    va, vb = a.var(ddof=1) / 5, b.var(ddof=1) / 3
    dof = (va + vb) ** 2 / (va ** 2 / 4 + vb ** 2 / 2)
    q = sps.t.ppf(0.99, dof)
    d = welch_interval(a, b, 0.98)
    assert d.value == pytest.approx(a.mean() - b.mean(), rel=1e-14)
    assert d.hi - d.value == pytest.approx(q * math.sqrt(va + vb), rel=1e-12)
    # scipy's Welch test gives the same interval
    ref = sps.ttest_ind(a, b, equal_var=False).confidence_interval(0.98)
    assert (d.lo, d.hi) == pytest.approx((ref.low, ref.high), rel=1e-10)
    assert not welch_interval(a, b[:1]).defined
    # inverse-variance mean: consistent values keep 1 / sqrt(sum w); scattered ones get the
    # Birge factor sqrt(chi^2 / (n - 1))
    y, s = np.array([1.0, 1.1, 0.9]), np.array([0.1, 0.2, 0.1])
    w = 1 / s ** 2
    m = float((w * y).sum() / w.sum())
    chi2 = float((w * (y - m) ** 2).sum())
    ci = weighted_mean_interval(y, s, 0.95)
    se = math.sqrt(1 / w.sum()) * math.sqrt(max(1.0, chi2 / 2))
    assert ci.value == pytest.approx(m) and ci.hi - m == pytest.approx(1.959964 * se, rel=1e-6)
    far = weighted_mean_interval([0.0, 10.0], [0.1, 0.1])
    assert far.half_width == pytest.approx(1.959964 * 0.1 / math.sqrt(2) * math.sqrt(5000),
                                           rel=1e-6)
