"""analysis/eos.py on constructed cases: the excess pressure's definition, the law fit, the verdict.

Pure Python on synthetic wall pressures (no LAMMPS): each case is a
namespace with the attributes analysis/eos.py reads from a real
:class:`analysis.case.CaseResult` (``summary``, ``pressure.steady``,
``pressure.kT_kinetic``, ``pressure.steady_window``, ``seed``).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import physics
from analysis import eos
from analysis.ensemble import Group
from analysis.findings import (CLAIMS, NOT_APPLICABLE, NOT_REPRODUCED, NOT_RESOLVED, REPRODUCED,
                               judge_claim)

N, L, R, M = 400, 20.0, 0.2, 1.0
ETA = physics.packing_fraction(N, R, L)


def synthetic_case(C_E: float, C_I: float, seed: int, z_minus_1: float, kT: float = 1.0):
    """A 2D case whose four-wall mean pressure is (1 + z_minus_1) N kT / (L (L - 2r)).

    Gravity's share of the pressure, +- N m g / (2 L), goes to B and A as in the
    steady state; C and D get the mean.
    """
    p0 = (1.0 + z_minus_1) * N * kT / (L * (L - 2 * R))
    g = C_E / (2 * L)
    half = physics.delta_p_theory(N, M, g, L) / 2
    steady = {"A": p0 - half, "B": p0 + half, "C": p0, "D": p0}
    summary = {"N": N, "L": L, "r": R, "m": M, "C_E": C_E, "C_I": C_I, "seed": seed,
               "dimension": 2, "preset": "exact", "dt": 0.01, "duration": 500.0, "K": 1e6,
               "g": g}
    pressure = SimpleNamespace(steady=steady, kT_kinetic=kT, steady_window=(250.0, 500.0))
    return SimpleNamespace(summary=summary, pressure=pressure, seed=seed, C_E=C_E, C_I=C_I)


def synthetic_groups(law, C_I_values, seeds=(1, 2, 3, 4, 5), C_E_values=(0.0,), noise=1e-3,
                     rng_seed=0):
    """Groups (one per (C_E, C_I)) whose cases follow ``law(C_I)`` plus Gaussian noise."""
    rng = np.random.default_rng(rng_seed)
    groups = []
    for ce in C_E_values:
        for ci in C_I_values:
            cases = [synthetic_case(ce, ci, s, law(ci) + noise * rng.standard_normal())
                     for s in seeds]
            groups.append(Group(ce, ci, cases))
    return groups


def hypothesis(ci):
    return physics.excess_pressure_hypothesis(ci, ETA)


def test_excess_pressure_definition_synthetic():
    # a constructed case: Z - 1 comes back from P L (L - 2r) / (N kT) - 1, any kT
    c = synthetic_case(0.0, 0.7, 1, 0.125, kT=1.7)
    assert eos.case_excess(c) == pytest.approx(0.125, rel=1e-12)
    assert physics.compressibility_factor(N * 1.7 / (L * (L - 2 * R)), N, 1.7, L, R) == \
        pytest.approx(1.0, rel=1e-14)
    # gravity's +- N m g / (2 L) on B and A cancels in the four-wall mean ...
    g = synthetic_case(0.05, 0.7, 1, 0.125)
    assert g.pressure.steady["B"] - g.pressure.steady["A"] == pytest.approx(0.025)
    assert eos.case_excess(g) == pytest.approx(0.125, rel=1e-12)
    # ... which wall B alone would not give: it holds gravity's term
    zb = physics.compressibility_factor(g.pressure.steady["B"], N, 1.0, L, R) - 1
    assert zb - 0.125 == pytest.approx(0.0125 * L * (L - 2 * R) / N, rel=1e-9)
    # a missing wall or a 3D case: no value
    g.pressure.steady.pop("D")
    assert math.isnan(eos.case_excess(g))
    c3 = synthetic_case(0.0, 0.7, 1, 0.1)
    c3.summary["dimension"] = 3
    assert math.isnan(eos.case_excess(c3))


def test_henderson_and_virial_law_synthetic():
    # Henderson at the paper's packing; the second-order law is its series weighted by C_I^2 bonds
    assert ETA == pytest.approx(math.pi / 100 * 4, rel=1e-12)  # 400 pi 0.04 / 400
    assert physics.henderson_z(ETA) - 1 == pytest.approx(0.31069, abs=1e-5)
    z = physics.henderson_z(1e-3) - 1
    assert z == pytest.approx(2e-3 + 25 / 8 * 1e-6, rel=1e-5)
    assert physics.stochastic_virial_excess(1.0, 1e-3) == pytest.approx(z, rel=1e-5)
    assert physics.stochastic_virial_excess(0.5, ETA) == pytest.approx(
        0.25 * 2 * ETA + 0.25**3 * 25 / 8 * ETA**2, rel=1e-14)


@pytest.mark.parametrize("b_true", [2.0, 2.3])
def test_power_law_fit_recovers_b_synthetic(b_true):
    rng = np.random.default_rng(7)
    ci = np.array([0.1, 0.3, 0.5, 0.7, 0.85, 1.0])
    sigma = 0.002 * np.ones_like(ci)
    y = 0.31 * ci**b_true + sigma * rng.standard_normal(ci.size)
    law = eos.fit_power_law(ci, y, sigma)
    assert law.b.contains(b_true), law.b
    assert law.a.contains(0.31), law.a
    assert law.b.half_width < 0.1  # precise enough to tell 2 from 2.3
    assert law.b.contains(2.0) == (b_true == 2.0)
    assert law.dof == 4 and law.p_value > 0.01


def test_power_law_interval_coverage_synthetic():
    # the 95% interval of b holds the true exponent in about 95% of noisy data sets
    rng = np.random.default_rng(3)
    ci = np.array([0.3, 0.5, 0.7, 1.0])
    sigma = np.array([0.002, 0.002, 0.003, 0.003])
    hits = sum(eos.fit_power_law(ci, 0.3 * ci**2 + sigma * rng.standard_normal(4),
                                 sigma).b.contains(2.0) for _ in range(400))
    assert 0.92 <= hits / 400 <= 0.98


def test_power_law_needs_two_points_synthetic():
    law = eos.fit_power_law([0.5], [0.06], [0.001])
    assert not law.b.defined and math.isnan(law.chi2)


def supported(ci: float) -> float:
    """The law the finding claims: the stochastic gas's in the finite box (Henderson's with
    the box's treatment at C_I = 1)."""
    return physics.finite_box_excess(ci, N, R, L)


def test_judge_supported_law_holds_synthetic():
    # noise 2e-4 per case: intervals well inside the law's margin, max(5%, 0.002)
    groups = synthetic_groups(supported, (0.0, 0.3, 0.5, 0.7, 1.0), noise=2e-4)
    j = eos.judge_excess_pressure(groups, groups)
    verdict, lines, extra = j.verdict, j.lines, vars(j)
    assert verdict == REPRODUCED, lines
    header, rows = extra["evidence"]
    assert [r[0] for r in rows] == ["0", "0.3", "0.5", "0.7", "1"]
    assert all(r[9] == REPRODUCED for r in rows[1:])  # the virial law, Henderson at 1
    assert [r[6] for r in rows[1:4]] == [NOT_REPRODUCED] * 3  # not the simple scaling
    assert rows[4][6] == REPRODUCED  # at C_I = 1 the scaling is Henderson itself
    # C_I = 0: no steady state, shown but not judged; the level is over the 4 C_I > 0
    assert rows[0][6] == rows[0][9] == eos.NOT_JUDGED
    assert "98.75%" in header[3]
    assert any("Henderson 0.3107" in ln and ln.startswith("in short: b = ") for ln in lines)
    assert extra["summary"].startswith("(Z - 1) / law ") and "over 4 C_I" in extra["summary"]
    # Bonferroni over the four C_I > 0: each interval at 98.75%
    assert "family-wise 95% over 4 C_I > 0" in extra["protocol"]


def test_judge_simple_scaling_refutes_the_law_synthetic():
    # a gas that followed the simple scaling C_I^2 (Z_HD - 1): the virial law, about 1 / 0.83
    # of it, is refuted at every C_I
    groups = synthetic_groups(hypothesis, (0.3, 0.5, 0.7))
    j = eos.judge_excess_pressure(groups, groups)
    verdict, lines, extra = j.verdict, j.lines, vars(j)
    assert verdict == NOT_REPRODUCED
    assert [r[9] for r in extra["evidence"][1]] == [NOT_REPRODUCED] * 3
    assert [r[6] for r in extra["evidence"][1]] == [REPRODUCED] * 3
    assert any("no C_I = 1 case for Henderson" in ln for ln in lines)


def test_judge_pools_gravities_and_drops_repeated_runs_synthetic():
    # one seed at four C_E: four measurements per C_I; the same run given twice counts once
    groups = synthetic_groups(hypothesis, (0.3, 0.7), seeds=(1,), C_E_values=(0, 0.01, 0.03, 0.05))
    points = eos.eos_points(groups + groups[:1])
    assert [p.interval.n for p in points] == [4, 4]
    assert [p.n_gravities for p in points] == [4, 4]


def test_judge_not_resolved_without_data_synthetic():
    one_seed = synthetic_groups(hypothesis, (0.3, 0.7), seeds=(1,))
    j = eos.judge_excess_pressure(one_seed, one_seed)
    verdict, lines = j.verdict, j.lines
    assert verdict == NOT_RESOLVED  # one case per C_I: no interval
    single = synthetic_groups(hypothesis, (0.5,))
    j = eos.judge_excess_pressure(single, single)
    verdict, lines = j.verdict, j.lines
    assert verdict == NOT_RESOLVED
    assert any("fewer than two C_I > 0" in line for line in lines)


def test_finding_row_is_last_and_fills_summary_synthetic():
    assert CLAIMS[-1].key == "excess_pressure"
    groups = synthetic_groups(supported, (0.3, 0.5, 0.7, 1.0), noise=2e-4)
    # the row judged as analysis.findings.all_findings judges every row
    f = judge_claim(CLAIMS[-1], groups)
    assert f.verdict == REPRODUCED and f.summary and f.evidence and f.protocol
    # a 3D-only run: the finding says why it is not resolved
    for g in groups:
        for c in g.cases:
            c.summary["dimension"] = 3
    f3 = judge_claim(CLAIMS[-1], groups)
    assert f3.verdict == NOT_APPLICABLE and f3.ours == ["no 2D case"]


def test_two_term_fit_recovers_virial_coefficients_synthetic():
    # Z - 1 = c1 C_I^2 + c3 C_I^6 with the virial law's coefficients, noise 0.0005
    rng = np.random.default_rng(11)
    ci = np.array([0.3, 0.5, 0.7])
    sigma = np.full(3, 0.0005)
    truth = np.array([physics.stochastic_virial_excess(c, ETA) for c in ci])
    fit = eos.fit_two_term(ci, truth + sigma * rng.standard_normal(3), sigma)
    assert fit.c1.contains(2 * ETA) and fit.c3.contains(25 / 8 * ETA**2)
    assert fit.dof == 1
    # the C_I^2 (Z_HD - 1) hypothesis has c1 = Z_HD - 1, outside the interval of 2 eta
    assert not fit.c1.contains(physics.henderson_z(ETA) - 1)
    # the fit of the points in TWO_TERM_RANGE from groups, and its text
    groups = synthetic_groups(lambda c: physics.stochastic_virial_excess(c, ETA),
                              (0.1, 0.3, 0.5, 0.7, 1.0), noise=5e-4)
    two = eos.two_term_of(eos.eos_points(groups))
    assert two.c1.n == 3 and two.c1.contains(2 * ETA)
    assert "vs 2 eta = 0.2513" in eos.two_term_text(two, ETA)
    assert not eos.fit_two_term([0.5], [0.06], [0.001]).c1.defined


def test_strong_gravity_left_out_synthetic():
    # C_E = 1: m g L / kT = 0.5, whose second-order term (1%) the four-wall mean keeps
    groups = synthetic_groups(hypothesis, (0.3, 0.7), C_E_values=(0.0, 0.05, 1.0))
    assert [round(eos.gravity_parameter(g), 6) for g in groups[::2]] == [0.0, 0.025, 0.5]
    assert [g.C_E for g in groups][2:4] == [0.05, 0.05]
    points = eos.eos_points(groups)
    assert [p.interval.n for p in points] == [10, 10]  # C_E = 0 and 0.05 only
    j = eos.judge_excess_pressure(groups, groups)
    verdict, lines = j.verdict, j.lines
    assert lines[-1] == ("left out, m g L / kT > 0.1 (gravity's second-order term): "
                         "(C_E, C_I) = (1, 0.3), (C_E, C_I) = (1, 0.7)")
