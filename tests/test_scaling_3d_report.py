"""The analysis report on real 3D cases: six walls, the identity along z, the paper's 3D forms.

scenes/paper_3d.toml shrunk with ``--set`` to a cube of side 10 with 125
spheres of r = 0.2 (C_E = 0.05, C_I = 0.7, two seeds, 40 time units at
dt = 1e-3 with delta_max = r / 10: 22 steps per contact, a second per case)
runs through the workflow, then ``python -m report``. The report
must check the momentum identity on each of the three axes (I_F - I_E =
-(Pz(t) - Pz(0)) along z), compare P_B - P_A with N m g / L^2 (walls of area
L^2) and P_B with the modified equation of state P_B V = N kT + N m g L
(V = L^3).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from report_support import evidence, summary_row
from workflow.files import read_table

pytestmark = pytest.mark.lammps

REPO = Path(__file__).resolve().parent.parent
CASES = ["CE0.05_CI0.7_seed1", "CE0.05_CI0.7_seed2"]
N, L, M, R, C_I = 125, 10.0, 1.0, 0.2, 0.7
G = 0.05 / (2 * L)  # g = C_E v0^2 / (2 L)


@pytest.fixture(scope="module")
def cube_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("cube") / "OUT"
    sets = ["box.L=10", "N=125", "particles.C_r=0.02", "C_E=0.05", "C_I=0.7", "seed=1,2",
            "duration=40", "dt=1e-3", "effects.collisions.delta_max_over_r=0.1"]
    run = subprocess.run([sys.executable, "-m", "workflow", "run", "scenes/paper_3d.toml",
                          "--out", str(out), "--no-bars",
                          *[a for s in sets for a in ("--set", s)]],
                         cwd=REPO, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    report = subprocess.run([sys.executable, "-m", "report", str(out), "--quiet",
                             "--null-draws", "50"], cwd=REPO, capture_output=True, text=True,
                            timeout=300)
    assert report.returncode == 0, report.stderr
    return out


def summary(out: Path, case_id: str) -> dict:
    """The case's record (summary.json) with its analysis results (analysis.json) over it."""
    return {**json.loads((out / case_id / "summary.json").read_text()),
            **json.loads((out / case_id / "analysis.json").read_text())}


@pytest.mark.parametrize("case_id", CASES)
def test_identity_checked_on_each_axis_including_z(cube_out, case_id):
    s = summary(cube_out, case_id)
    assert s["dimension"] == 3 and s["N"] == N and s["r"] == pytest.approx(R)
    assert min(s["hits"][w] for w in "ABCDEF") > 50
    axes = s["analysis"]["identity_axes"]
    assert set(axes) == {"x", "y", "z"} and max(axes.values()) <= 1e-9
    # along z, recomputed here: I_F - I_E = -(Pz(t) - Pz(0)), relative to the terms' sizes
    w = read_table(cube_out / case_id / "walls.csv")
    residual = (w["I_F"] - w["I_E"]) + (w["pz"] - w["pz"][0])
    scale = np.abs(w["I_F"]) + np.abs(w["I_E"]) + np.abs(w["pz"]) + abs(w["pz"][0])
    assert w["I_F"][-1] > 0 and w["pz"].std() > 0  # z momentum changed, by the walls only
    assert axes["z"] == pytest.approx(np.max(np.abs(residual) / np.where(scale > 0, scale, 1)),
                                      rel=1e-9, abs=1e-18)


def test_report_judges_the_identity_with_the_z_axis(cube_out):
    md = (cube_out / "report.md").read_text()
    number = next(int(ln.split(".")[0][4:]) for ln in md.splitlines()
                  if ln.startswith("### ") and "momentum balance" in ln.lower())
    assert summary_row(md, number)[-1] == "● reproduced"
    section = evidence(md, number)
    assert "in 3D also I_F - I_E = -(Pz(t) - Pz(0))" in section
    assert "- (C_E, C_I) = (0.05, 0.7) (3D): residual" in section


def test_report_compares_with_the_papers_3d_forms(cube_out):
    md = (cube_out / "report.md").read_text()
    assert "## 3D cases: the paper's 3D forms" in md
    # P_B - P_A = N m g / L^2: 125 x 0.0025 / 100
    theory = N * M * G / L**2
    assert theory == pytest.approx(0.003125)
    section = evidence(md, 1)
    assert "P_B - P_A = N m g / L^2 in steady state" in section and "P_B L^3 = N kT" in section
    assert f"N m g / L^2 = {theory:.4g}" in section
    table = [ln for ln in md.split("## 3D cases")[1].splitlines() if ln.startswith("| CE")]
    assert [ln.split("|")[1].strip() for ln in table] == CASES
    for case_id, line in zip(CASES, table):
        s = summary(cube_out, case_id)
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        assert cells[2] == f"{s['hits']['E']} / {s['hits']['F']}"
        assert cells[5] == f"{theory:.4g}"
        assert s["delta_p_theory"] == pytest.approx(theory, rel=1e-12)
        # P_B V = N kT + N m g L, V = L^3, kT from the v_x fit (C_I > 0)
        eos = s["eos"]
        assert eos["kT_source"] == "mb" and eos["kT"] == pytest.approx(s["mb"]["kT"])
        expected = (N * eos["kT"] + N * M * G * L) / L**3
        assert eos["P_B_modified_eos"] == pytest.approx(expected, rel=1e-12)
        assert eos["P_B_over_eos"] == pytest.approx(s["pressure_steady"]["B"] / expected,
                                                    rel=1e-12)
        assert cells[7] == f"{expected:.4g}" and cells[8] == f"{eos['P_B_over_eos']:.4f}"
        # the many-body term the form leaves out: C_I^2 (2 pi / 3) (2r)^3 N / L^3
        assert cells[9] == f"{C_I**2 * 2 * math.pi / 3 * (2 * R)**3 * N / L**3:.3g}"
        # and the steady P_B is a real pressure: of the order of N kT / V
        assert 0.5 < eos["P_B_over_eos"] < 1.5
