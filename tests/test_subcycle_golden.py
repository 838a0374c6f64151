"""fix nve/subcycle's trajectories bit for bit against a golden file, on the real LAMMPS.

A restructuring of the integrator (moving code between functions, classes and
sources) must not change one bit of what it computes: the floating-point
operations and their order stay. This test runs the paper's box (400 atoms,
the walls, C_E = 0.05, dt = 0.05 as in the exact preset) for 10 time units at
C_I = 0.7 and at C_I = 1 (where clusters grow past 16 atoms and spans are
halved) and compares every atom's final position and velocity, and the fix's
counters, with tests/golden/subcycle_trajectories.json: the counters exactly,
the state by the SHA-256 of its bytes (ordered by atom ID).

The golden file was written by the plugin of the code before fix nve/subcycle
was split into its parts. A change that means to alter the numbers (a new
rounding, another order of sums) regenerates it with
``UPDATE_GOLDEN=1 .venv/bin/python -m pytest tests/test_subcycle_golden.py``
and says so in its commit.
"""

from __future__ import annotations

import hashlib
import json
import os

import numpy as np
import pytest
from plugin_support import (REPO, atoms_by_id, fix_vector, gravity_of, lammps_instance,
                            paper_state, write_data)

pytestmark = pytest.mark.lammps

GOLDEN = REPO / "tests" / "golden" / "subcycle_trajectories.json"
NCOUNTS = 13  # fix nve/subcycle's vector (doc/fix_nve_subcycle.md)
CONTACTS, SUBSTEPS, EXACT, SPLITS = 0, 1, 8, 10
STEPS = 200  # 10 time units at dt = 0.05


def commands(data, ci: float) -> list[str]:
    """The paper's box under gravity C_E = 0.05 with walls, integrated by fix nve/subcycle."""
    return [
        "units lj", "dimension 2", "atom_style sphere", "boundary f f p", "atom_modify map array",
        f"read_data {data}", "set type 1 mass 1.0",
        # the exact preset's skin at dt = 0.05, 7 r
        "neighbor 1.4 bin", "neigh_modify every 1 delay 0 check yes",
        "timestep 0.05",
        f"pair_style harmonic/stochastic {ci!r} 2024", "pair_coeff * * 1000000.0",
        "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE",
        f"fix gravity all gravity {gravity_of(0.05)!r} vector 1 0 0",
        "fix integrate all nve/subcycle",
        "fix flat all enforce2d",
        f"run {STEPS}",
    ]


def trajectory(tmp_path, ci: float) -> dict:
    x, v = paper_state(seed=12)
    data = write_data(tmp_path / f"box_{ci}.data", x, v)
    with lammps_instance("-screen", "none") as lmp:
        lmp.commands_list(commands(data, ci))
        state = np.hstack([atoms_by_id(lmp, "x")[:, :2], atoms_by_id(lmp, "v")[:, :2]])
        counts = fix_vector(lmp, "integrate", NCOUNTS)
    return {"state_sha256": hashlib.sha256(np.ascontiguousarray(state, dtype="<f8").tobytes()).hexdigest(),
            "counts": [float(c).hex() for c in counts],
            "state_first_atom": [float(c).hex() for c in state[0]]}


@pytest.mark.parametrize("ci", [0.7, 1.0])
def test_trajectory_bit_for_bit(tmp_path, ci):
    got = trajectory(tmp_path, ci)
    counts = [float.fromhex(c) for c in got["counts"]]
    # the events happened: contacts, most solved exactly, RK4 sub-steps; spans halved at C_I = 1
    assert counts[CONTACTS] > 1000 and counts[EXACT] > 0.5 * counts[CONTACTS], counts
    assert counts[SUBSTEPS] > 0, counts
    assert (counts[SPLITS] > 0) == (ci == 1.0), counts
    key = f"CI{ci!r}"
    if os.environ.get("UPDATE_GOLDEN") == "1":
        golden = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
        golden[key] = got
        GOLDEN.write_text(json.dumps(golden, indent=1, sort_keys=True) + "\n")
    want = json.loads(GOLDEN.read_text())[key]
    assert [float.fromhex(c) for c in want["counts"]] == counts
    assert got["state_first_atom"] == want["state_first_atom"]
    assert got["state_sha256"] == want["state_sha256"]
