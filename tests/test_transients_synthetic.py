"""analysis.transients on made-up series with a known decay (synthetic, no LAMMPS): the
kurtosis from power sums, the 1/e time and its jackknife interval, the settle time of a
shared motion, and the steady-state gate's verdicts."""

from __future__ import annotations

import math

import numpy as np
import pytest

import physics
from analysis import transients as tr
from analysis.ensemble import Group

N = 400


class FakeCase:
    """What the transients read of a case: its summary and its series."""

    def __init__(self, C_E, C_I, seed, series):
        self.C_E, self.C_I, self.seed = C_E, C_I, seed
        self.summary = {"N": N, "m": 1.0, "v0": 1.0, "r": 0.2, "L": 20.0, "duration": 500.0,
                        "steady_window": [250.0, 500.0], "C_E": C_E, "C_I": C_I}
        self.transient = series


def made_up_group(C_I, tau, seeds=10, shared=0.0, shared_tau=50.0, noise=0.05, rate=0.13,
                  rng_seed=0):
    """Kurtosis -2 -> K_eq as exp(-t / tau) plus noise; p_x a shared damped oscillation
    of amplitude ``shared`` plus each seed's thermal noise (sd 20); collisions rate x t."""
    rng = np.random.default_rng(rng_seed)
    t = np.arange(0, 5001) * 0.1
    k_eq = tr.relaxed_kurtosis(N)
    cases = []
    for s in range(seeds):
        # noise correlated over 2 time units, as the kurtosis of 400 velocities is over
        # a few collision times
        wobble = noise * rng.standard_normal(t.size // 20 + 1).repeat(20)[:t.size]
        kx = k_eq + (-2.0 - k_eq) * np.exp(-t / tau) + wobble
        kx[0] = -2.0
        px = shared * np.exp(-t / shared_tau) * np.sin(2 * np.pi * t / 39.2) \
            + 20.0 * rng.standard_normal(t.size // 100 + 1).repeat(100)[:t.size]
        series = {"t": t, "px": px, "kx": kx, "ky": kx, "coll": rate * t}
        cases.append(FakeCase(0.05, C_I, s + 1, series))
    return Group(0.05, C_I, cases)


def test_excess_kurtosis_of_power_sums_matches_scipy_and_the_two_point_start():
    from scipy.stats import kurtosis

    rng = np.random.default_rng(3)
    for x in (rng.standard_normal(400), rng.uniform(-1, 1, 400), np.sign(rng.uniform(-1, 1, 400))):
        sums = [np.sum(x**k) for k in (1, 2, 3, 4)]
        assert tr.excess_kurtosis(*sums, len(x)) == pytest.approx(kurtosis(x), abs=1e-9)
    # exactly half +1: -2
    x = np.r_[np.ones(200), -np.ones(200)]
    assert tr.excess_kurtosis(*[np.sum(x**k) for k in (1, 2, 3, 4)], 400) == pytest.approx(-2.0)


@pytest.mark.parametrize("tau", [2.0, 20.0, 200.0])
def test_e_fold_time_recovers_a_known_exponential_within_its_interval(tau):
    g = made_up_group(0.3, tau)
    t = tr.group_transient(g)
    assert t.tau.defined and t.tau.lo < t.tau.value < t.tau.hi
    assert abs(t.tau.value / tau - 1) < 0.05, (tau, t.tau)
    # collisions at the 1/e time: rate x tau
    assert t.tau_collisions.value == pytest.approx(0.13 * tau, rel=0.05)


def test_e_fold_interval_covers_the_true_time_in_most_realizations():
    """The jackknife 95% interval over 10 seeds, in 40 made-up groups of tau = 20."""
    taus = [tr.group_transient(made_up_group(0.3, 20.0, rng_seed=100 + k)).tau
            for k in range(40)]
    covered = sum(x.lo < 20.0 < x.hi for x in taus)
    assert covered >= 32, covered      # 95% nominal; 32 of 40 is 3 sd below 38
    assert abs(np.mean([x.value for x in taus]) / 20.0 - 1) < 0.01


def test_e_fold_time_is_nan_when_the_run_is_too_short_for_it():
    t = np.arange(0, 1001) * 0.1
    k = -2 * np.exp(-t / 500.0)
    assert math.isnan(tr.e_fold_time(t, k, 0.0))


def test_settle_time_sees_a_shared_motion_and_none_without_it():
    moving = tr.group_transient(made_up_group(0.1, 200.0, seeds=20, shared=60.0,
                                              shared_tau=40.0, rng_seed=1))
    still = tr.group_transient(made_up_group(0.1, 200.0, seeds=20, shared=0.0, rng_seed=2))
    # a damped motion of 60 against a band of about 20 / sqrt(20) x 3.5: seen until it
    # falls below about 16, t = 40 ln(60 / 16) = 53, give or take a block or two
    assert 30 <= moving.settle <= 120, moving.settle
    assert still.settle == 0.0


def test_gate_passes_a_relaxed_window_and_fails_a_slow_relaxation_and_C_I_0():
    fast = made_up_group(0.3, 20.0)
    ok, why = tr.steady_state(fast)
    assert ok and why.startswith("steady:"), why
    slow = made_up_group(0.1, 200.0)
    ok, why = tr.steady_state(slow)
    assert not ok and "fewer than 4" in why, why
    # relaxed in time, but a shared motion that lasts into the window
    moving = made_up_group(0.3, 20.0, shared=200.0, shared_tau=1e9)
    ok, why = tr.steady_state(moving)
    assert not ok and "shared motion" in why, why
    ok, why = tr.steady_state(made_up_group(0.0, 1e9))
    assert not ok and "C_I = 0" in why


def test_collisions_before_window_is_the_measured_count_at_its_start():
    value, ci = tr.collisions_before_window(made_up_group(0.3, 20.0, rate=0.13))
    assert value == pytest.approx(0.13 * 250.0)
    assert ci.lo <= value <= ci.hi


def test_kinetic_rate_reduces_to_enskog_with_henderson_at_C_I_1_and_scales_as_C_I_squared():
    L, r = 20.0, 0.2
    side = L - 4 * r / 2
    eta = N * math.pi * r**2 / side**2
    enskog = 2 * (N / side**2) * 2 * r * physics.henderson_contact_value(eta) * math.sqrt(math.pi)
    cut = 1 - 4 * 2 * r / (math.pi * side)
    assert physics.interacting_collision_rate(N, r, L, 1.0, 1.0, 1.0) == pytest.approx(enskog * cut)
    # at small C_I the contact value tends to 1 (the C_I^4 term vanishes)
    low = physics.interacting_collision_rate(N, r, L, 0.01, 1.0, 1.0)
    assert low / 1e-4 == pytest.approx(enskog / physics.henderson_contact_value(eta) * cut,
                                       rel=1e-6)
    assert physics.interacting_collision_rate(N, r, L, 0.0, 1.0, 1.0) == 0.0
