"""The power calculation (analysis.power, studies.power) on synthetic pilots, and on the project's pilot.

The synthetic pilot is made by hand so that each predicted half-width follows
from its closed form; the project's pilot (analysis/protocol_pilot.csv, measured
with the exact preset) must predict that make run's protocol decides every
finding and that the paper's protocol (one seed) does not.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
from scipy import stats as sps

from analysis.power import PILOT, TARGET, predict, read_pilot
from studies.power import protocols, seeds_of_protocol, write_pilot

REPO = Path(__file__).resolve().parents[1]


def synthetic_pilot() -> list[dict]:
    rows = []
    for ce in (0.0, 0.05):
        for ci in (0.0, 0.1, 0.3, 0.5, 0.7):
            rows.append({"C_E": ce, "C_I": ci, "seeds": 5,
                         "r2_mean": 0.05 if ci == 0 else (0.95 + 0.2 * ce if ci == 0.1 else 0.998),
                         "r2_sd": 0.02 if ci == 0.1 else 0.001,
                         "range_mean": 0.02 if ci == 0.1 else 0.012, "range_sd": 0.004,
                         "memory_mean": 0.9 if ci == 0 else 0.0, "memory_sd": 0.05,
                         "memory_noise": 0.1, "delta_p_err": 0.006, "delta_p_sd": 0.006,
                         "delta_p_theory": 0.025 if ce else 0.0,
                         "delta_p_mean": 0.025 if ce else 0.0})
    return rows


def test_power_synthetic_closed_forms():
    preds = {p.key: p for p in predict(synthetic_pilot(), seeds_of_protocol(5))}
    # P_B - P_A: the 3 steady C_I >= 0.3 x 5 seeds, each 0.006: 1.96 x 0.006 / sqrt 15,
    # against the margin N m g / L +- 0.005 (the pilot's value on the theory: 0.005 to go)
    assert preds["delta_p_CE0.05"].half_width == pytest.approx(
        sps.norm.ppf(0.975) * 0.006 / math.sqrt(15), rel=1e-12)
    assert preds["delta_p_CE0.05"].margin == pytest.approx(0.005)
    assert preds["delta_p_CE0"].margin == 0.005 and preds["delta_p_CE0.05"].decided
    # r2_high: 4 cases at 1 - 0.05 / 4, t with 4 degrees of freedom
    p = preds["r2_high"]
    assert p.level == pytest.approx(0.9875)
    assert p.half_width == pytest.approx(sps.t.ppf(1 - 0.0125 / 2, 4) * 0.001 / math.sqrt(5))
    assert p.margin == pytest.approx(0.008) and p.decided
    # r2_low: Welch with equal n: dof = 4 (1 + k)^2 / (1 + k^2), k = (0.001 / 0.02)^2
    p = preds["r2_low"]
    va, vb = 0.02 ** 2 / 5, 0.001 ** 2 / 5
    dof = (va + vb) ** 2 / (va ** 2 / 4 + vb ** 2 / 4)
    assert p.half_width == pytest.approx(sps.t.ppf(1 - 0.025 / 2, dof) * math.sqrt(va + vb))
    # the worse gravity, C_E = 0.05: its deficit beyond the margin 0.01
    assert p.margin == pytest.approx(0.998 - 0.96 - 0.01)
    # gravity_helps: slope 0.2 x span 0.05; slope se from 10 runs at two gravities
    p = preds["gravity_helps"]
    assert p.value == pytest.approx(0.2 * 0.05, rel=1e-9)
    sxx = 10 * 0.025 ** 2
    assert p.half_width == pytest.approx(sps.t.ppf(0.975, 8) * 0.02 * 0.05 / math.sqrt(sxx))
    # more seeds, narrower
    ten = {q.key: q for q in predict(synthetic_pilot(), seeds_of_protocol(10))}
    assert all(ten[k].half_width < preds[k].half_width for k in preds)
    one = {q.key: q for q in predict(synthetic_pilot(), seeds_of_protocol(1))}
    # one seed: the single-run rules (R^2's value itself, no interval for a difference)
    assert one["r2_high"].half_width == 0 and one["r2_high"].power == pytest.approx(
        sps.norm.cdf(0.008 / 0.001))
    assert math.isinf(one["r2_low"].half_width) and one["r2_low"].power == 0


def test_power_synthetic_pilot_round_trip(tmp_path):
    rows = synthetic_pilot()
    back = read_pilot(write_pilot(rows, tmp_path / "pilot.csv"))
    assert back == rows


def test_power_project_pilot_under_make_runs_protocol():
    """The committed pilot (make run's blocks of seeds: every (C_E, C_I) with 15 seeds or more,
    C_I = 1 at C_E = 0): under the decisive protocol every finding with an interval is
    expected decided, each with a chance of at least TARGET (99%) of the pilot's verdict
    (doc/protocol.md); the paper's protocol leaves five or more undecided, and five seeds per
    case leave gravity_helps below TARGET."""
    pilot = read_pilot(PILOT)
    pairs = {(r["C_E"], r["C_I"]) for r in pilot}
    assert pairs == {(ce, ci) for ce in (0.0, 0.01, 0.03, 0.05)
                     for ci in (0.0, 0.1, 0.3, 0.5, 0.7)} | {(0.0, 1.0)}
    assert min(r["seeds"] for r in pilot) >= 15
    decisive = predict(pilot, protocols()["decisive (make run's)"])
    assert len(decisive) == 13
    weak = {p.key: round(p.power, 4) for p in decisive if not p.decided or p.power < TARGET}
    assert not weak, weak
    five = {p.key: p.power for p in predict(pilot, protocols()["5 seeds"])}
    assert five["gravity_helps"] < TARGET
    paper = predict(pilot, protocols()["paper (1 seed)"])
    assert sum(not p.decided for p in paper) >= 5


def test_power_command_prints_the_table_and_refuses_a_bad_pilot(tmp_path):
    ok = subprocess.run([sys.executable, "-m", "studies", "power", "--pilot", str(PILOT)],
                        capture_output=True, text=True, cwd=REPO)
    assert ok.returncode == 0, ok.stderr
    assert "decisive (make run's): half-width (chance decided)" in ok.stdout
    assert ok.stdout.count("\n") >= 12
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    res = subprocess.run([sys.executable, "-m", "studies", "power", "--pilot", str(bad)],
                         capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "not a pilot CSV" in res.stderr
