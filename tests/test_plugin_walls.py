"""fix wall/impulse on the real LAMMPS: reflection, impulse accounting, pressure.

The walls move atoms exactly as fix wall/reflect placed
at r from each edge, and the impulses satisfy the exact momentum balance of
doc/model.md section 2 to round-off.
"""

from __future__ import annotations

import numpy as np
import pytest

from plugin_support import (
    L,
    MASS,
    NX,
    WALLS,
    atoms_by_id,
    box_commands,
    encounter_counts,
    gravity_of,
    lammps_instance,
    paper_state,
    stiffness,
    wall_data,
    write_data,
)

pytestmark = pytest.mark.lammps


def free_flight(tmp_path, wall_lines, dt=1e-3, steps=3000, c_e=0.05):
    x, v = paper_state(seed=8)
    data = write_data(tmp_path / "box.data", x, v)
    with lammps_instance() as lmp:
        lmp.commands_list(box_commands(data, dt))
        lmp.commands_list(
            [
                "variable wlo equal xlo+0.2",
                "variable whi equal xhi-0.2",
                *wall_lines,
                "fix integrate all nve",
                f"fix gravity all gravity {gravity_of(c_e)!r} vector 1 0 0",
                "fix flat all enforce2d",
                f"run {steps}",
            ]
        )
        walls = wall_data(lmp) if "wall/impulse" in wall_lines[0] else None
        return atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v"), walls


def test_walls_move_atoms_as_wall_reflect_at_r_from_the_edges(tmp_path):
    ours = free_flight(tmp_path, ["fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE"])
    ref = free_flight(tmp_path, ["fix walls all wall/reflect xlo v_wlo xhi v_whi ylo v_wlo yhi v_whi"])
    hits = sum(ours[2][w]["hits"] for w in WALLS)
    assert hits >= 100, hits
    assert min(ours[2][w]["hits"] for w in WALLS) > 0
    np.testing.assert_allclose(ours[0], ref[0], rtol=0, atol=1e-8)
    np.testing.assert_allclose(ours[1], ref[1], rtol=0, atol=1e-8)


def test_impulse_per_hit_is_twice_the_normal_momentum(tmp_path):
    """Without gravity or collisions every |v_n| stays v0: each hit gives 2 m v0 exactly."""
    _, _, walls = free_flight(tmp_path, ["fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE"], c_e=0.0)
    for w in WALLS:
        assert walls[w]["hits"] > 0
        assert walls[w]["impulse"] == pytest.approx(2 * MASS * 1.0 * walls[w]["hits"], rel=1e-12)
        # running pressure: I / (L t) with t = 3 time units since the fix was defined
        assert walls[w]["pressure"] == pytest.approx(walls[w]["impulse"] / (L * 3.0), rel=1e-12)


def test_momentum_balance_with_gravity_and_collisions(tmp_path):
    """I_B - I_A = N m g t - dPx and I_D - I_C = -dPy, to round-off (doc/model.md 2)."""
    c_e, dt, steps = 0.05, 2e-5, 60000
    g = gravity_of(c_e)
    x, v = paper_state(seed=9)
    data = write_data(tmp_path / "box.data", x, v)
    n = NX * NX
    with lammps_instance() as lmp:
        lmp.commands_list(box_commands(data, dt))
        lmp.commands_list(
            [
                "pair_style harmonic/stochastic 0.7 99",
                f"pair_coeff * * {stiffness()!r}",
                "fix integrate all nve",
                "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE",
                f"fix gravity all gravity {g!r} vector 1 0 0",
                "fix flat all enforce2d",
                "run 0",
            ]
        )
        p0 = MASS * atoms_by_id(lmp, "v").sum(axis=0)
        lmp.command(f"run {steps}")
        p1 = MASS * atoms_by_id(lmp, "v").sum(axis=0)
        walls = wall_data(lmp)
        begun, interacting, _ = encounter_counts(lmp)
    t = steps * dt
    assert interacting >= 50
    assert all(walls[w]["hits"] >= 10 for w in WALLS)
    lhs_x = walls["B"]["impulse"] - walls["A"]["impulse"]
    rhs_x = n * MASS * g * t - (p1[0] - p0[0])
    scale_x = walls["B"]["impulse"] + walls["A"]["impulse"]
    assert abs(lhs_x - rhs_x) / scale_x <= 1e-9, (lhs_x, rhs_x)
    lhs_y = walls["D"]["impulse"] - walls["C"]["impulse"]
    rhs_y = -(p1[1] - p0[1])
    scale_y = walls["D"]["impulse"] + walls["C"]["impulse"]
    assert abs(lhs_y - rhs_y) / scale_y <= 1e-9, (lhs_y, rhs_y)


def test_sphere_placed_inside_the_contact_zone_keeps_the_momentum_balance(tmp_path):
    """A sphere overlapping wall A and moving away is flipped like fix wall/reflect does;
    the impulse counted is the momentum the wall really gave, so dPx = I_A - I_B holds."""
    x = np.array([[0.1, 10.0, 0.0], [10.0, 10.0, 0.0]])
    v = np.array([[0.5, 0.0, 0.0], [1.0, 0.0, 0.0]])
    data = write_data(tmp_path / "two.data", x, v)
    with lammps_instance() as lmp:
        lmp.commands_list(box_commands(data, 1e-3))
        lmp.commands_list(["fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE",
                           "fix integrate all nve", "fix flat all enforce2d", "run 30000"])
        walls = wall_data(lmp)
        p1 = MASS * atoms_by_id(lmp, "v").sum(axis=0)
    assert walls["A"]["hits"] >= 2 and walls["B"]["hits"] >= 1
    assert p1[0] - MASS * v[:, 0].sum() == pytest.approx(walls["A"]["impulse"] - walls["B"]["impulse"], abs=1e-12)
