"""fix nve/subcycle against a published equation of state.

At C_I = 1 and C_E = 0 every encounter interacts and the gas is a gas of stiff
disks at packing eta = N pi r^2 / L^2 (0.126 in the paper's box). Henderson's
equation of state for hard disks, Z = (1 + eta^2 / 8) / (1 - eta)^2
(D. Henderson, Mol. Phys. 30, 971 (1975)), times the ideal wall pressure
N kT / (L (L - 2 r)) (the centres reach a side of length L - 2 r, the impulse is
spread over the wall's length L), predicts the pressure on every wall.

Measured with `python -m workflow run scenes/paper.toml --preset exact --set C_E=0
--set C_I=1.0 --set seed=1,2,3,4,5` over the window [250, 500]: P / P_Henderson =
1.0010 +- 0.0012 (95%, 5 seeds). One run's window of 100 time units scatters by
about 0.16% (one standard deviation, from those seeds scaled to the window), so the
1% tolerance below is about six of them and also covers the softness of K = 1e6
(a penetration of about 1e-3 of the diameter at kT = 1). An ideal gas (no contacts)
would give Z = 1, 24% low.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plugin_support import (
    MASS,
    RADIUS,
    L,
    atoms_by_id,
    box_commands,
    fix_vector,
    lammps_instance,
    paper_state,
    stiffness,
    wall_data,
    write_data,
)

pytestmark = [pytest.mark.lammps]


def henderson_z(eta: float) -> float:
    """Hard-disk compressibility factor of Henderson (1975)."""
    return (1.0 + eta**2 / 8.0) / (1.0 - eta) ** 2


def test_hard_disk_wall_pressure_matches_henderson(tmp_path):
    x, v = paper_state(seed=3)
    data = write_data(tmp_path / "data.lammps", x, v)
    n = len(x)
    relax, window = 50.0, 100.0
    with lammps_instance("-screen", "none") as lmp:
        lmp.commands_list(
            box_commands(data, dt=0.01)
            + [
                "pair_style harmonic/stochastic 1.0 11 vicinity 2",
                f"pair_coeff * * {stiffness()!r}",
                "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE",
                "fix integrate all nve/subcycle substeps 200",
                "fix flat all enforce2d",
                "compute ke all ke",
                "variable ke equal c_ke",
                "fix mean_ke all ave/time 10 1 10 v_ke ave running",
                "thermo_style custom step etotal",
                "run 0",
            ]
        )
        e0 = lmp.get_thermo("etotal")
        lmp.command(f"run {round(relax / 0.01)}")
        before = wall_data(lmp)
        p_before = MASS * atoms_by_id(lmp, "v").sum(axis=0)
        lmp.command("unfix mean_ke")
        lmp.command("fix mean_ke all ave/time 10 1 10 v_ke ave running")
        lmp.command(f"run {round(window / 0.01)}")
        after = wall_data(lmp)
        mean_ke = lmp.extract_fix("mean_ke", 0, 0)
        e1 = lmp.get_thermo("etotal")
        p_after = MASS * atoms_by_id(lmp, "v").sum(axis=0)
        counts = fix_vector(lmp, "integrate", 8)

    # the event: the disks collided many times, and all contacts were resolved
    assert counts[0] > 20000
    assert counts[7] < 1.0
    # energy and the momentum identity hold while it happens
    assert abs(e1 - e0) / abs(e0) < 1e-6
    residual_x = (after["B"]["impulse"] - after["A"]["impulse"]) - (before["B"]["impulse"] - before["A"]["impulse"]) + (p_after[0] - p_before[0])
    residual_y = (after["D"]["impulse"] - after["C"]["impulse"]) - (before["D"]["impulse"] - before["C"]["impulse"]) + (p_after[1] - p_before[1])
    assert abs(residual_x) < 1e-10 * after["B"]["impulse"]
    assert abs(residual_y) < 1e-10 * after["D"]["impulse"]

    impulse = sum(after[w]["impulse"] - before[w]["impulse"] for w in "ABCD") / 4.0
    pressure = impulse / (L * window)
    kt = mean_ke / n  # 2D: KE = N kT
    eta = n * math.pi * RADIUS**2 / L**2
    expected = n * kt * henderson_z(eta) / (L * (L - 2.0 * RADIUS))
    print(f"P / P_Henderson = {pressure / expected:.5f}, contacts {counts[0]:.0f}")
    assert pressure / expected == pytest.approx(1.0, abs=0.01)
    # and clearly not the ideal gas
    assert pressure / (n * kt / (L * (L - 2.0 * RADIUS))) > 1.2


def test_example_input_with_subcycle_runs(tmp_path):
    """examples/in.paper_box_subcycle, shortened to 50 time units, through the venv's lmp."""
    from plugin_support import REPO, run_lmp, thermo_table

    text = (REPO / "examples" / "in.paper_box_subcycle").read_text()
    text = text.replace("run             50000", "run 5000").replace("thermo          5000",
                                                                      "thermo          5000\nthermo_modify   format float %.15g")
    proc = run_lmp(text, tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert "ERROR" not in proc.stdout and "WARNING" not in proc.stdout
    first, last = thermo_table(proc.stdout)[:2]
    assert last["Step"] == 5000
    # contacts happened and were resolved; walls were hit; the step was safe
    assert last["f_integrate[1]"] > 1000 and last["c_enc[2]"] > last["f_integrate[1]"]
    assert last["f_walls[2]"] + last["f_walls[5]"] + last["f_walls[8]"] + last["f_walls[11]"] > 100
    assert 0.0 < last["f_integrate[8]"] < 1.0
    assert abs(last["TotEng"] - first["TotEng"]) < 1e-6 * abs(first["TotEng"])
