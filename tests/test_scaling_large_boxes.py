"""Large boxes on MPI ranks: N = 1e5 in 2D and 3D, one rank against two.

scenes/large_2d.toml (N = 102400) and scenes/large_3d.toml (N = 100000, six
walls) run through ``python -m workflow run`` on 1 and on 2 ranks for 500
steps, shortened with ``--set``: dt = 1e-3 and delta_max = r / 10 (K = 1e4,
22 steps per contact, omega dt = 0.14) so that within 0.5 time units the
first encounters begin (t = 0.1 for neighbours approaching head-on), contacts
load their springs (t = 0.3) and every wall is hit (t = 0.3 to 0.425). About
1e5 atom-steps x 500 per run, a few seconds each.

The physics must not depend on the decomposition: the momentum identity of
doc/model.md 2 on every walled axis to 1e-9, the total energy inside velocity
Verlet's bound, the fraction of interacting encounters C_I^2, and the same
encounters, decisions and wall hits row by row on 1 and 2 ranks.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workflow.files import read_table

pytestmark = [pytest.mark.lammps, pytest.mark.mpi]

REPO = Path(__file__).resolve().parent.parent
CASE = "CE0.05_CI0.7_seed1"
DT = 1e-3
SHORT = ["--set", f"dt={DT}", "--set", "duration=0.5", "--set", "outputs.wall_interval=0.02",
         "--set", "effects.collisions.delta_max_over_r=0.1"]
C_I = 0.7


def run_scene(scene: str, out: Path, ranks: int):
    result = subprocess.run(
        [sys.executable, "-m", "workflow", "run", str(REPO / "scenes" / f"{scene}.toml"),
         "--out", str(out), "--ranks", str(ranks), "--jobs", "1", "--no-bars", *SHORT],
        cwd=REPO, capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout + result.stderr
    folder = out / CASE
    return {"summary": json.loads((folder / "summary.json").read_text()),
            "walls": read_table(folder / "walls.csv"),
            "input": (folder / "in.lammps").read_text(),
            "log": (folder / "log.lammps").read_text()}


@pytest.fixture(scope="module", params=["large_2d", "large_3d"])
def runs(request, tmp_path_factory):
    where = tmp_path_factory.mktemp(request.param)
    return request.param, {ranks: run_scene(request.param, where / f"np{ranks}", ranks)
                           for ranks in (1, 2)}


def test_large_box_is_rendered_for_its_dimension(runs):
    scene, by_ranks = runs
    dim = 3 if scene.endswith("3d") else 2
    walls = "ABCDEF"[:2 * dim]
    for ranks, run in by_ranks.items():
        s = run["summary"]
        assert s["N"] >= 100_000 and s["dimension"] == dim and s["ranks"] == ranks
        assert s["walls"] == dict(zip(walls, ["xlo", "xhi", "ylo", "yhi", "zlo", "zhi"]))
        # every wall was hit, so each identity below is about real impulses
        assert min(s["hits"][w] for w in walls) > 0
        grid = "1 by 1 by 1" if ranks == 1 else ("2 by 1 by 1" if dim == 2 else "1 by 1 by 2")
        assert f"{grid} MPI processor grid" in run["log"]
        assert f"dimension       {dim}" in run["input"]
        if dim == 3:
            assert "boundary        f f f" in run["input"]
            assert "enforce2d" not in run["input"]
            assert "zlo EDGE zhi EDGE" in run["input"]
            # P_B - P_A = N m g / L^2 in 3D: walls of area L^2
            assert s["delta_p_theory"] == pytest.approx(s["N"] * s["m"] * s["g"] / s["L"]**2,
                                                        rel=1e-12)
        else:
            assert "boundary        f f p" in run["input"] and "enforce2d" in run["input"]
            assert s["delta_p_theory"] == pytest.approx(s["N"] * s["m"] * s["g"] / s["L"],
                                                        rel=1e-12)


@pytest.mark.parametrize("ranks", [1, 2])
def test_momentum_identity_on_every_walled_axis(runs, ranks):
    scene, by_ranks = runs
    run = by_ranks[ranks]
    s, w = run["summary"], run["walls"]
    assert s["momentum_residual"] <= 1e-9
    # doc/model.md 2, recomputed here: I_hi - I_lo = N m g_axis t - (P(t) - P(0))
    t, total_mass = w["time"], s["N"] * s["m"]
    axes = [("A", "B", "px", s["g"]), ("C", "D", "py", 0.0)]
    if s["dimension"] == 3:
        axes.append(("E", "F", "pz", 0.0))
    for lo, hi, p, g in axes:
        lhs = w[f"I_{hi}"] - w[f"I_{lo}"]
        rhs = total_mass * g * t - (w[p] - w[p][0])
        scale = np.max(w[f"I_{lo}"] + w[f"I_{hi}"])
        assert scale > 0
        assert np.max(np.abs(lhs - rhs)) <= 1e-9 * scale, (lo, hi)


@pytest.mark.parametrize("ranks", [1, 2])
def test_energy_stays_within_the_velocity_verlet_bound(runs, ranks):
    _, by_ranks = runs
    s = by_ranks[ranks]["summary"]
    w = by_ranks[ranks]["walls"]
    # springs were loaded: interacting pairs came within contact distance (the
    # potential energy rises above gravity's alone at some row)
    assert s["interacting_encounters"] > 1000
    # velocity Verlet with omega dt = sqrt(2 K / m) dt: the total energy swings
    # by at most (omega dt)^2 / 4 of the contacts' energy (tests/test_stability.py)
    omega_dt = math.sqrt(2 * s["K"] / s["m"]) * DT
    assert s["K"] == pytest.approx(1e4) and omega_dt == pytest.approx(0.1414, rel=1e-3)
    assert 0 < s["energy_rel_error"] <= omega_dt**2 / 4
    assert np.max(np.abs(w["etotal"] - w["etotal"][0])) / abs(w["etotal"][0]) == \
        pytest.approx(s["energy_rel_error"], rel=1e-12)


@pytest.mark.parametrize("ranks", [1, 2])
def test_fraction_of_interacting_encounters_is_ci_squared(runs, ranks):
    _, by_ranks = runs
    s = by_ranks[ranks]["summary"]
    n, k = s["encounters"], s["interacting_encounters"]
    assert n > 20_000
    p = C_I**2
    # binomial: within 3 standard errors (99.7%)
    assert abs(k / n - p) <= 3 * math.sqrt(p * (1 - p) / n)


def test_decisions_and_hits_do_not_depend_on_the_decomposition(runs):
    scene, by_ranks = runs
    one, two = by_ranks[1]["walls"], by_ranks[2]["walls"]
    assert list(one) == list(two) and len(one["step"]) == 26
    # encounters begun and drawn to interact, row by row over the run's window
    assert one["encounters"][-1] - one["encounters"][0] > 20_000
    for name in ("step", "encounters", "interacting"):
        np.testing.assert_array_equal(one[name], two[name], err_msg=name)
    for w in "ABCDEF"[:2 * by_ranks[1]["summary"]["dimension"]]:
        np.testing.assert_array_equal(one[f"hits_{w}"], two[f"hits_{w}"], err_msg=w)
        np.testing.assert_allclose(one[f"I_{w}"], two[f"I_{w}"], rtol=1e-12, atol=0)
    # a sum over N atoms taken in another order differs by up to N eps of its terms
    n_eps = by_ranks[1]["summary"]["N"] * np.finfo(float).eps
    np.testing.assert_allclose(one["etotal"], two["etotal"], rtol=n_eps, atol=0)
    # and the momentum, a sum of N terms of size m v0
    s = by_ranks[1]["summary"]
    for p in ("px", "py", "pz"):
        if p in one:
            np.testing.assert_allclose(one[p], two[p], rtol=0, atol=n_eps * s["N"] * s["m"] * s["v0"])
