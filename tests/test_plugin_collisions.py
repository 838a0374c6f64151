"""pair_style harmonic/stochastic on the real LAMMPS: collisions, statistics, energy.

A head-on pair that interacts or passes through, C_I = 1 against gran/hooke, the
interacting fraction C_I^2, energy conservation, newton on/off and two instances
under pair hybrid. Every test checks that its event happened
(encounters begun, contacts seen) before it checks the physics.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from plugin_support import (
    MASS,
    RADIUS,
    atoms_by_id,
    box_commands,
    contact_time,
    encounter_counts,
    gravity_of,
    lammps_instance,
    paper_state,
    stiffness,
    write_data,
)

pytestmark = pytest.mark.lammps

K_PAPER = stiffness()  # 1e6, delta_max = r / 100


def head_on(tmp_path, ci: float, dt: float, k: float = K_PAPER, speed: float = 1.0):
    """Two spheres 4 apart approaching head-on along x; returns the run's record."""
    x = np.array([[8.0, 10.0, 0.0], [12.0, 10.0, 0.0]])
    v = np.array([[speed, 0.0, 0.0], [-speed, 0.0, 0.0]])
    data = write_data(tmp_path / "two.data", x, v)
    gap_time = (4.0 - 2 * RADIUS) / (2 * speed)
    steps = int(math.ceil((gap_time + 0.7) / dt))
    with lammps_instance() as lmp:
        lmp.commands_list(box_commands(data, dt, skin=0.1))
        lmp.commands_list(
            [
                f"pair_style harmonic/stochastic {ci} 7",
                f"pair_coeff * * {k!r}",
                "fix integrate all nve",
                "fix flat all enforce2d",
                "variable gap equal 2*0.2-(x[2]-x[1])",
                "run 0",
            ]
        )
        e0 = lmp.get_thermo("etotal")
        # sample the overlap during the contact to find the deepest penetration
        deepest = 0.0
        done = 0
        chunk = max(1, int(contact_time(k) / dt / 20))
        while done < steps:
            n = min(chunk, steps - done)
            lmp.command(f"run {n} pre no post no")
            done += n
            deepest = max(deepest, lmp.extract_variable("gap"))
        return {
            "x": atoms_by_id(lmp, "x"),
            "v": atoms_by_id(lmp, "v"),
            "counts": encounter_counts(lmp),
            "energy": (e0, lmp.get_thermo("etotal")),
            "deepest": deepest,
        }


def test_head_on_interacting_pair_exchanges_velocities(tmp_path):
    k = K_PAPER
    dt = contact_time(k) / 50
    out = head_on(tmp_path, ci=1.0, dt=dt)
    begun, interacting, overlapped = out["counts"]
    assert (begun, interacting, overlapped) == (1, 1, 0)
    # the contact happened: the spheres penetrated by about v_rel / omega
    omega = math.sqrt(2 * k / MASS)
    assert out["deepest"] == pytest.approx(2.0 / omega, rel=0.02)
    # elastic, equal masses: velocities exchanged
    v = out["v"]
    assert v[0, 0] == pytest.approx(-1.0, rel=1e-4)
    assert v[1, 0] == pytest.approx(1.0, rel=1e-4)
    assert abs(v[:, 1]).max() == 0.0
    e0, e1 = out["energy"]
    assert abs(e1 - e0) / e0 <= 1e-4


def test_head_on_non_interacting_pair_passes_through(tmp_path):
    out = head_on(tmp_path, ci=0.0, dt=contact_time(K_PAPER) / 50)
    begun, interacting, _ = out["counts"]
    assert (begun, interacting) == (1, 0)
    # they overlapped fully and came out the other side, untouched
    assert out["deepest"] > 2 * RADIUS
    assert out["x"][0, 0] > out["x"][1, 0]
    np.testing.assert_array_equal(out["v"][:, 0], [1.0, -1.0])


def run_paper_box(tmp_path, pair_lines, fix_lines, dt, steps, sample_every, seed=3, c_e=0.05):
    """The 400-particle paper box; returns final x, v and every pair seen in contact."""
    x, v = paper_state(seed)
    data = write_data(tmp_path / f"box{seed}.data", x, v)
    seen = set()
    with lammps_instance() as lmp:
        lmp.commands_list(box_commands(data, dt))
        lmp.commands_list(pair_lines)
        lmp.commands_list(
            [
                # fix wall/reflect at r from each edge: the walls of the paper, uncounted
                "variable wlo equal xlo+0.2",
                "variable whi equal xhi-0.2",
                *fix_lines,
                "fix walls all wall/reflect xlo v_wlo xhi v_whi ylo v_wlo yhi v_whi",
                f"fix gravity all gravity {gravity_of(c_e)!r} vector 1 0 0",
                "fix flat all enforce2d",
                "run 0",
            ]
        )
        done = 0
        while done < steps:
            lmp.command(f"run {sample_every} pre no post no")
            done += sample_every
            pos = atoms_by_id(lmp, "x")[:, :2]
            seen |= cKDTree(pos).query_pairs(2 * RADIUS)
        return atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v"), seen


def test_ci_one_matches_gran_hooke_on_paper_box(tmp_path):
    """CI = 1 is the deterministic soft-sphere gas: LAMMPS's gran/hooke, kn = K, all else 0."""
    dt, steps, every = 2e-5, 50000, 25
    ours = run_paper_box(
        tmp_path,
        ["pair_style harmonic/stochastic 1.0 11", f"pair_coeff * * {K_PAPER!r}"],
        ["fix integrate all nve"],
        dt,
        steps,
        every,
    )
    theirs = run_paper_box(
        tmp_path,
        [f"pair_style gran/hooke {K_PAPER!r} 0.0 0.0 0.0 0.0 0", "pair_coeff * *", "comm_modify vel yes"],
        ["fix integrate all nve/sphere"],
        dt,
        steps,
        every,
    )
    assert len(ours[2]) >= 100, f"only {len(ours[2])} contacts in the window"
    assert ours[2] == theirs[2]
    np.testing.assert_allclose(ours[0], theirs[0], rtol=0, atol=1e-8)
    np.testing.assert_allclose(ours[1], theirs[1], rtol=0, atol=1e-8)


@pytest.mark.parametrize("ci", [0.1, 0.5, 0.7])
def test_fraction_of_interacting_encounters_is_ci_squared(tmp_path, ci):
    """Each encounter interacts with probability CI^2: binomial, 3 standard errors."""
    k = 1.0e4  # softer springs so that dt = 1e-3 resolves contacts (22 steps each)
    x, v = paper_state(seed=5)
    data = write_data(tmp_path / "box.data", x, v)
    with lammps_instance() as lmp:
        lmp.commands_list(box_commands(data, 1e-3))
        lmp.commands_list(
            [
                f"pair_style harmonic/stochastic {ci} {int(ci * 1000) + 17}",
                f"pair_coeff * * {k!r}",
                "fix integrate all nve",
                "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE",
                "fix flat all enforce2d",
                "run 60000",
            ]
        )
        begun, interacting, _ = encounter_counts(lmp)
    p = ci**2
    assert begun >= 3000, f"only {begun} encounters"
    se = math.sqrt(p * (1 - p) / begun)
    assert abs(interacting / begun - p) <= 3 * se, (interacting, begun, p)


def test_energy_conserved_paper_box_ci07_ce005(tmp_path):
    """Kinetic + gravitational + spring energy over 1e5 steps at dt = 1e-5 (paper's settings)."""
    x, v = paper_state(seed=2)
    data = write_data(tmp_path / "box.data", x, v)
    log = tmp_path / "energy.txt"
    with lammps_instance() as lmp:
        lmp.commands_list(box_commands(data, 1e-5))
        lmp.commands_list(
            [
                "pair_style harmonic/stochastic 0.7 21",
                f"pair_coeff * * {K_PAPER!r}",
                "compute ncontact all reduce sum f_HARMONIC_STOCHASTIC_ENCOUNTERS",
                "fix integrate all nve",
                "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE",
                f"fix gravity all gravity {gravity_of(0.05)!r} vector 1 0 0",
                "fix_modify gravity energy yes",
                "fix flat all enforce2d",
                "variable et equal etotal",
                "variable pe equal pe",
                "variable nc equal c_ncontact",
                f'fix record all print 50 "$(step) ${{et}} ${{pe}} ${{nc}}" file {log} screen no',
                "run 100000",
            ]
        )
        begun, interacting, overlapped = encounter_counts(lmp)
    rows = np.loadtxt(log, comments="#")
    etotal, contacts = rows[:, 1], rows[:, 3]
    assert interacting >= 50 and overlapped == 0
    assert contacts.max() >= 2  # springs were loaded while energy was sampled
    rel = np.abs(etotal - etotal[0]) / abs(etotal[0])
    assert rel.max() <= 1e-5, rel.max()


def test_newton_on_and_off_give_the_same_trajectory(tmp_path):
    x, v = paper_state(seed=4)
    data = write_data(tmp_path / "box.data", x, v)
    results = []
    for newton in ("on", "off"):
        with lammps_instance() as lmp:
            lmp.command(f"newton {newton}")
            lmp.commands_list(box_commands(data, 2e-5))
            lmp.commands_list(
                [
                    "pair_style harmonic/stochastic 0.7 5",
                    f"pair_coeff * * {K_PAPER!r}",
                    "fix integrate all nve",
                    "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE",
                    "fix flat all enforce2d",
                    "run 30000",
                ]
            )
            results.append((atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v"), encounter_counts(lmp)))
    assert results[0][2][1] >= 50
    np.testing.assert_array_equal(results[0][2], results[1][2])
    np.testing.assert_allclose(results[0][0], results[1][0], rtol=0, atol=1e-10)
    np.testing.assert_allclose(results[0][1], results[1][1], rtol=0, atol=1e-10)


def test_two_instances_under_pair_hybrid_keep_their_own_encounters(tmp_path):
    """pair hybrid with two harmonic/stochastic sub-styles: each instance has its own
    encounter fix (HARMONIC_STOCHASTIC_ENCOUNTERS, then ..._2), so neither sees the
    other's encounters; each counts its one head-on collision, and both collide."""
    x = np.array([[8.0, 10.0, 0.0], [12.0, 10.0, 0.0], [8.0, 5.0, 0.0], [12.0, 5.0, 0.0]])
    v = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    data = write_data(tmp_path / "four.data", x, v)
    text = data.read_text().replace("1 atom types", "2 atom types")
    lines = text.splitlines()
    start = lines.index("Atoms # sphere") + 2
    for k in (2, 3):  # atoms 3 and 4 are type 2
        fields = lines[start + k].split()
        fields[1] = "2"
        lines[start + k] = " ".join(fields)
    data.write_text("\n".join(lines) + "\n")
    dt = contact_time(K_PAPER) / 50
    with lammps_instance("-screen", "none") as lmp:
        lmp.commands_list(box_commands(data, dt, skin=0.1)[:-1] + [
            "set type 2 mass 1.0",
            "pair_style hybrid harmonic/stochastic 1.0 7 harmonic/stochastic 1.0 9",
            f"pair_coeff 1 1 harmonic/stochastic 1 {K_PAPER!r}",
            f"pair_coeff 2 2 harmonic/stochastic 2 {K_PAPER!r}",
            "pair_coeff 1 2 none",
            "fix integrate all nve",
            "fix flat all enforce2d",
            f"run {int(math.ceil((1.6 + 0.7) / dt))}",
        ])
        first = [lmp.extract_fix("HARMONIC_STOCHASTIC_ENCOUNTERS", 0, 1, i) for i in range(3)]
        second = [lmp.extract_fix("HARMONIC_STOCHASTIC_ENCOUNTERS_2", 0, 1, i) for i in range(3)]
        vx = atoms_by_id(lmp, "v")[:, 0]
    assert first == [1.0, 1.0, 0.0]
    assert second == [1.0, 1.0, 0.0]
    assert vx == pytest.approx([-1.0, 1.0, -1.0, 1.0], rel=1e-4)
