"""The same scene and seed give the same numbers; another seed gives others (issue 6).

One smoke case of the paper's box with gravity and collisions (C_E = 0.05,
C_I = 0.5, 5000 steps, snapshots) runs through the real CLI as a sweep over
seeds 1 and 2, and seed 1 again alone into a fresh OUT. The seed draws the
initial velocity signs (numpy) and the encounter decisions (the plugin).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.lammps

REPO = Path(__file__).resolve().parent.parent
SCENE = REPO / "tests" / "golden" / "two_cases.toml"
COST_KEYS = {"wall_seconds", "steps_per_second"}  # of the machine, not of the physics


def run(out: Path, seeds: str):
    result = subprocess.run(
        [sys.executable, "-m", "workflow", "run", str(SCENE), "--preset", "smoke", "--out",
         str(out), "--no-bars", "--set", "C_I=0.5", "--set", f"seed={seeds}"],
        cwd=REPO, capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout + result.stderr
    return result


@pytest.fixture(scope="module")
def outs(tmp_path_factory):
    where = tmp_path_factory.mktemp("repro")
    run(where / "both", "1,2")
    run(where / "again", "[1]")  # a sweep over seed 1 alone: the same case
    return where


def case(out: Path, seed: int) -> Path:
    return out / ("CE0.05_CI0.5_seed%d" % seed)


def physics(folder: Path) -> dict:
    data = json.loads((folder / "summary.json").read_text())
    assert data["status"] == "completed"
    return {k: v for k, v in data.items() if k not in COST_KEYS}


def test_same_scene_and_seed_give_identical_numbers(outs):
    first, again = case(outs / "both", 1), case(outs / "again", 1)
    a, b = physics(first), physics(again)
    assert a == b  # every number, exactly; swept values aside, the same case
    assert a["encounters"] > 100 and min(a["hits"].values()) > 0  # a run with events in it
    for name in ("walls.csv", "walls_raw.csv", "dump.lammpstrj", "data.lammps", "in.lammps"):
        assert (first / name).read_bytes() == (again / name).read_bytes(), name


def test_different_seed_gives_different_numbers(outs):
    one, two = physics(case(outs / "both", 1)), physics(case(outs / "both", 2))
    # the same case but for the seed
    same = ("C_E", "C_I", "N", "K", "dt", "steps", "g", "delta_p_theory")
    assert {k: one[k] for k in same} == {k: two[k] for k in same}
    assert one["seed"] == 1 and two["seed"] == 2
    # one checkout, one code version; the run's identity differs by its data file
    assert one["code_version"] == two["code_version"]
    assert one["cache_key"] != two["cache_key"]
    for wall in "ABCD":
        assert one["pressure"][wall] != two["pressure"][wall]
    assert one["hits"] != two["hits"] and one["encounters"] != two["encounters"]
    assert one["energy_rel_error"] != two["energy_rel_error"]
    # both obey the momentum identity of doc/model.md 2 all the same
    assert max(one["momentum_residual"], two["momentum_residual"]) <= 1e-9
