"""A scene of one's own gets the checks that fit any scene, in its own window; the paper's
findings are not applicable there (doc/verdicts.md). Real sweep and report (LAMMPS, plugin)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.lammps

#: N = 100 in a box of side 10 (r = 0.2 as the paper's), 1500 time units, dumps over the
#: second half: nothing of it is the paper's 250-500
SCENE = """
name = "mine"
[box]
L = 10.0
[particles]
grid = [10, 10]
C_r = 0.02
seed = 1
[effects.gravity]
C_E = 0.05
[effects.collisions]
C_I = 0.7
[outputs]
wall_interval = 0.5
[outputs.dumps]
window = [0.5, 1.0]
interval = 5.0
[run]
duration = 1500.0
[sweep]
seed = [1, 2]
"""


def test_own_scene_uses_its_window_and_the_paper_findings_are_not_applicable(tmp_path):
    scene = tmp_path / "mine.toml"
    scene.write_text(SCENE)
    out = tmp_path / "OUT"
    # the exact preset's integrator and step; its 500 time units replaced by the scene's own
    run = subprocess.run([sys.executable, "-m", "workflow", "run", str(scene), "--preset",
                          "exact", "--set", "duration=1500", "--set",
                          "outputs.dumps.interval=5", "--set", "outputs.wall_interval=0.5",
                          "--out", str(out), "--no-bars"], cwd=REPO,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    report = subprocess.run([sys.executable, "-m", "report", str(out), "--quiet",
                             "--null-draws", "50"], cwd=REPO, capture_output=True, text=True,
                            timeout=600)
    assert report.returncode == 0, report.stderr
    for case in ("CE0.05_CI0.7_seed1", "CE0.05_CI0.7_seed2"):
        analysis = json.loads((out / case / "analysis.json").read_text())
        # no --window: the scene's own dump window, 750-1500, not the paper's 250-500
        assert analysis["analysis"]["velocity_window"] == pytest.approx([750.0, 1500.0])
        assert analysis["mb"]["r2"] > 0.9  # a histogram was made from those frames
    with (out / "findings.csv").open(newline="") as fh:
        findings = {r["id"]: r for r in csv.DictReader(fh)}
    paper_only = ("periodic", "free_flight", "r2_poor", "steady", "r2_mid",
                  "r2_low", "unsteady", "gravity_helps", "gravity_independent")
    for key in paper_only:
        assert findings[key]["verdict"] == "not applicable", findings[key]
        assert findings[key]["reason"].startswith("not the paper's scene (N = 100"), \
            findings[key]
    # the slope of P_B - P_A fits any scene, but needs two gravities: this one has one
    slope = findings["delta_p_slope"]
    assert slope["verdict"] == "not applicable", slope
    assert "fewer than two gravities" in slope["reason"], slope
    # the checks of any scene are judged: P_B - P_A against N m g / L of its own gravity
    # (N m g / L = 100 x 0.05 / 20 / 10 = 0.025, margin N m g / L at C_E = 0.01 = 0.005),
    # the momentum identity, the energy, the interacting fraction at C_I = 0.7, the MB fit
    dp = findings["delta_p_CE0.05"]
    assert dp["verdict"] in ("reproduced", "not reproduced", "not resolved"), dp
    assert dp["margin"].startswith("[0.02, 0.03]"), dp
    assert int(dp["cases"]) == 2
    for key in ("identity", "energy", "collision_probability", "r2_high"):
        assert findings[key]["verdict"] != "not applicable", findings[key]
    assert findings["identity"]["verdict"] == "reproduced"
    # two seeds: the verdicts over seeds say they are thin
    assert "a thin verdict" in findings["collision_probability"]["reason"]
    md = (out / "report.md").read_text()
    assert "not applicable" in md and "Scene mine" in md
