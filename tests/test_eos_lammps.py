"""The excess pressure from a small real run (exact preset, real LAMMPS and plugin).

Three seeds at C_I = 0.5 and 1 (C_E = 0), 100 time units each: every case's
Z - 1 from its four walls (steady window 50-100) against the laws of
doc/eos.md, the finding's row on the real groups, and ``python -m studies eos``. Per case the noise of
Z - 1 over 50 time units is about 0.007 (doc/eos.md); the bounds are 5 to 6
times that.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest
from process_support import run_sweep

import physics
from analysis import eos
from analysis.case import analyse_case
from analysis.ensemble import make_groups
from analysis.findings import CLAIMS, judge_claim
from analysis.io import case_folders

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def run_out(tmp_path_factory):
    return run_sweep(tmp_path_factory.mktemp("eos") / "OUT", "--preset", "exact",
                     "--set", "C_E=0", "--set", "C_I=0.5,1", "--set", "seed=1,2,3",
                     "--set", "duration=100")


@pytest.fixture(scope="module")
def groups(run_out):
    cases = [analyse_case(f, n_null=0, write=False) for f in case_folders(run_out)]
    return make_groups(cases, n_null=0)


@pytest.mark.lammps
def test_excess_pressure_of_real_cases(groups):
    eta = physics.packing_fraction(400, 0.2, 20.0)
    expected = {0.5: physics.stochastic_virial_excess(0.5, eta), 1.0: physics.henderson_z(eta) - 1}
    assert [g.C_I for g in groups] == [0.5, 1.0]
    for g in groups:
        for c in g.cases:
            # the events: every wall hit, collisions drawn
            assert min(c.pressure.hits[w] for w in "ABCD") > 500
            assert c.summary["interacting_encounters"] > 1000
            assert c.pressure.steady_window == (50.0, 100.0)
            assert eos.case_excess(c) == pytest.approx(expected[g.C_I], abs=0.04)


@pytest.mark.lammps
def test_finding_on_real_groups(groups):
    # both groups pass the steady-state test (their kurtosis relaxed long before t = 50),
    # and 3 seeds give intervals wider than the law's margin: judged, not resolved, thin
    f = judge_claim(CLAIMS[-1], groups)
    assert f.verdict == "not resolved", f.ours
    assert f.thin and "3 seed(s) per case" in f.thin
    header, rows = f.evidence
    assert [r[:2] for r in rows] == [["0.5", "3"], ["1", "3"]]
    # the C_I = 1 row is the Henderson comparison of the summary line
    assert any("vs Henderson 0.3107" in ln for ln in f.ours)
    assert f.summary.startswith("(Z - 1) / law ")
    assert "family-wise 95% over 2 C_I" in f.protocol
    z = [float(r[3].split()[0]) for r in rows]
    assert 0.04 < z[0] < 0.09 and 0.27 < z[1] < 0.35


@pytest.mark.lammps
def test_eos_command(run_out, groups, tmp_path):
    cmd = [sys.executable, "-m", "studies", "eos", str(run_out), "--csv",
           str(tmp_path / "eos.csv"), "--figure", str(tmp_path / "eos")]
    res = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "finding: " in res.stdout and "vs Henderson 0.3107" in res.stdout
    rows = list(csv.DictReader((tmp_path / "eos.csv").open()))
    assert [(float(r["C_I"]), int(r["cases"])) for r in rows] == [(0.5, 3), (1.0, 3)]
    # the CSV holds the same means as the finding's points
    means = [p.interval.value for p in eos.eos_points(groups)]
    assert [float(r["z_minus_1"]) for r in rows] == pytest.approx(means, rel=1e-12)
    assert (tmp_path / "eos.png").stat().st_size > 10_000
    assert (tmp_path / "eos.svg").stat().st_size > 10_000
    bad = subprocess.run([sys.executable, "-m", "studies", "eos", str(run_out),
                          str(tmp_path / "missing")], cwd=REPO, capture_output=True, text=True,
                         timeout=600)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "does not exist" in bad.stderr
