"""The same scene and seed give the same numbers; another seed gives others.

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


# ---------------------------------------------------------------------------
# particles.start and particles.seeding through the real CLI, LAMMPS and plugin


@pytest.fixture(scope="module")
def starts(tmp_path_factory):
    """The two smoke cases (C_E = 0.05, C_I = 0 and 0.5) with seeds per case, from a
    start of random directions and from a jittered one."""
    where = tmp_path_factory.mktemp("starts")
    for name, start in (("random", "random_directions"), ("jittered", "jittered")):
        result = subprocess.run(
            [sys.executable, "-m", "workflow", "run", str(SCENE), "--preset", "smoke", "--out",
             str(where / name), "--no-bars", "--set", f"particles.start={start}",
             "--set", "particles.seeding=per_case", "--set", "seed=2"],
            cwd=REPO, capture_output=True, text=True, timeout=240)
        assert result.returncode == 0, result.stdout + result.stderr
    return where


def _documented_case_seed(seed: int, C_E: float, C_I: float) -> int:
    """doc/model.md 1: 1 + (first 8 bytes of SHA-256("seed C_E C_I") mod 2^31 - 1)."""
    import hashlib
    digest = hashlib.sha256(f"{seed} {C_E!r} {C_I!r}".encode()).digest()
    return 1 + int.from_bytes(digest[:8], "big") % (2**31 - 1)


def _first_row(folder: Path) -> dict:
    import csv
    with (folder / "walls.csv").open(newline="") as fh:
        return next(csv.DictReader(fh))


def test_per_case_seeds_reach_the_data_file_the_pair_style_and_the_summary(starts):
    folders = {ci: starts / "random" / f"CE0.05_CI{ci}_seed2" for ci in ("0", "0.5")}
    data = {ci: (f / "data.lammps").read_text().split("\n", 1)[1] for ci, f in folders.items()}
    assert data["0"] != data["0.5"]  # each case its own initial state
    for ci, f in folders.items():
        s = physics(f)
        assert (s["seed"], s["seeding"], s["start"], s["jitter"]) == (2, "per_case",
                                                                       "random_directions", None)
        assert s["case_seed"] == _documented_case_seed(2, 0.05, float(ci))
        assert f"default_rng({s['case_seed']})" in (f / "data.lammps").read_text()[:300]
    pair = [ln.split() for ln in (folders["0.5"] / "in.lammps").read_text().splitlines()
            if ln.startswith("pair_style")]
    assert pair == [["pair_style", "harmonic/stochastic", "0.5",
                     str(_documented_case_seed(2, 0.05, 0.5)), "vicinity", "2"]]
    s = physics(folders["0.5"])
    assert s["encounters"] > 100 and s["interacting_encounters"] > 0


def test_random_directions_start_with_the_lattice_energy_and_run(starts):
    for ci in ("0", "0.5"):
        f = starts / "random" / f"CE0.05_CI{ci}_seed2"
        row = _first_row(f)
        # LAMMPS's kinetic energy at t = 0 is the lattice's N d m v0^2 / 2 = 400
        assert float(row["time"]) == 0.0
        assert float(row["ke"]) == pytest.approx(400.0, rel=1e-12)
        s = physics(f)
        assert s["momentum_residual"] <= 1e-9 and min(s["hits"].values()) > 0


def test_jittered_start_runs_with_its_jitter_recorded(starts):
    for ci in ("0", "0.5"):
        f = starts / "jittered" / f"CE0.05_CI{ci}_seed2"
        s = physics(f)
        assert (s["start"], s["jitter"], s["seeding"]) == ("jittered", 0.01, "per_case")
        assert s["case_seed"] == _documented_case_seed(2, 0.05, float(ci))
        assert float(_first_row(f)["ke"]) == pytest.approx(400.0, rel=1e-12)
        assert s["momentum_residual"] <= 1e-9
    # the jittered start keeps the lattice's velocities: the same Velocities section as the
    # lattice of the same case seed, other positions
    from workflow.render import render_data
    from workflow.schema import load_scene
    (case,) = load_scene(SCENE, "smoke", [("C_I", 0.5), ("seed", 2),
                                          ("particles.seeding", "per_case")]).cases()
    lattice = render_data(case)
    jittered = (starts / "jittered" / "CE0.05_CI0.5_seed2" / "data.lammps").read_text()
    assert lattice.split("Velocities")[1] == jittered.split("Velocities")[1]
    assert lattice.split("Velocities")[0].split("Atoms")[1] != \
        jittered.split("Velocities")[0].split("Atoms")[1]
