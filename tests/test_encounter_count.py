"""The encounters pair harmonic/stochastic counts under fix nve/subcycle, against an exact count.

An encounter begins at every entry of a pair into the vicinity F (r_i + r_j), also one
that begins and ends between two step ends (a grazing pass), which only fix nve/subcycle,
which follows the paths inside the step, can see. At C_I = 0 no sphere touches another:
every sphere flies its parabola under gravity between specular wall hits, and
tests/vicinity_reference.py counts the entries exactly, event-driven. The plugin's count
must match it to 0.1 % over thousands of encounters, on 1 and 2 ranks alike, while a
count at the step ends only misses more than that.
"""

from __future__ import annotations

import numpy as np
import pytest

from plugin_support import box_commands, encounter_counts, fix_vector, lammps_instance, run_lmp, write_data
from vicinity_reference import FreePaths, exact_count, step_end_count

BOX = 8.0
N = 64
RADIUS = 0.2
G = 0.05  # along +x: curved paths, the same for every sphere
DT = 0.05  # the exact preset's step
STEPS = 2000  # 100 time units
K = 1.0e6
SPEED = 1.5  # per component: the fastest move 0.3 a step, 0.75 of what the step check allows


def free_gas(seed: int = 5):
    """N spheres at random places in the box (overlaps allowed: they pass through each
    other) with normal velocity components of standard deviation SPEED."""
    rng = np.random.default_rng(seed)
    x = np.zeros((N, 3))
    x[:, :2] = rng.uniform(RADIUS, BOX - RADIUS, size=(N, 2))
    v = np.zeros((N, 3))
    v[:, :2] = rng.normal(0.0, SPEED, size=(N, 2))
    return x, v


def free_input(data, ranks: int = 1) -> list[str]:
    return [
        *([f"processors {ranks} 1 1"] if ranks > 1 else []),
        *box_commands(data, DT),
        "pair_style harmonic/stochastic 0.0 1 vicinity 2.0",
        f"pair_coeff * * {K!r}",
        "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE",
        f"fix gravity all gravity {G!r} vector 1 0 0",
        "fix integrate all nve/subcycle",
        "fix flat all enforce2d",
    ]


@pytest.fixture(scope="module")
def reference():
    x, v = free_gas()
    paths = FreePaths(x[:, :2], v[:, :2], RADIUS, (G, 0.0), BOX, STEPS * DT)
    return x, v, paths, exact_count(paths), step_end_count(paths, DT, STEPS)


@pytest.mark.lammps
def test_free_spheres_encounters_equal_the_exact_count(tmp_path, reference):
    """C_I = 0, 64 spheres in a box of side 8, 100 time units at dt = 0.05: the encounters
    begun equal the exact count of vicinity entries to 0.1 %, and the count at the step
    ends alone is short by more than that (the grazing passes, which vector [12] of
    fix nve/subcycle counts)."""
    x, v, paths, exact, at_step_ends = reference
    assert exact >= 5000
    missed = exact - at_step_ends
    assert missed > 0.003 * exact, (exact, at_step_ends)  # what the test is about happens
    data = write_data(tmp_path / "free.data", x, v, radius=RADIUS, box=BOX)
    with lammps_instance() as lmp:
        lmp.commands_list(free_input(data))
        lmp.command(f"run {STEPS}")
        begun, interacting, _ = encounter_counts(lmp)
        fix = fix_vector(lmp, "integrate", 13)
    assert interacting == 0
    assert fix[4] == paths.hits()  # the same wall hits: the same paths
    assert abs(begun - exact) <= 0.001 * exact, (begun, exact, at_step_ends)
    # the encounters within a step are those the step ends miss
    assert abs(fix[11] + fix[12] - missed) <= 0.001 * exact, (fix[11], fix[12], missed)


@pytest.mark.lammps
@pytest.mark.mpi
def test_free_spheres_count_the_same_on_two_ranks(tmp_path, reference):
    """The same gas on 1 and 2 ranks (pairs across the cut seen on both): the same counts."""
    x, v, _, exact, _ = reference
    data = write_data(tmp_path / "free.data", x, v, radius=RADIUS, box=BOX)
    print_counts = ('print "$(f_HARMONIC_STOCHASTIC_ENCOUNTERS[1]) $(f_integrate[12]) '
                    '$(f_integrate[13]) $(f_integrate[5])" file counts.txt screen no')
    counts = {}
    for ranks in (1, 2):
        folder = tmp_path / f"np{ranks}"
        folder.mkdir()
        proc = run_lmp("\n".join([*free_input(data, ranks), f"run {STEPS}", print_counts]), folder,
                       ranks=ranks, timeout=300, extra_env={"MPIR_CVAR_ENABLE_HEAVY_YIELD": "1"})
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        counts[ranks] = np.loadtxt(folder / "counts.txt")
    assert counts[2][1] > 0  # encounters within a step were found
    np.testing.assert_array_equal(counts[2], counts[1])
    assert abs(counts[1][0] - exact) <= 0.001 * exact


@pytest.mark.lammps
def test_a_pair_that_leaves_and_comes_back_within_a_step_has_a_new_encounter(tmp_path):
    """Sphere B starts inside the vicinity 0.8 of sphere A (at rest), at 0.79, moving away
    at speed 1; C comes at it head-on. B leaves A's vicinity at t = 0.01, touches C at
    t = 0.015 (B at 0.805 from A), bounces back (equal masses: the velocities swap, the
    contact lasting t_c = 2.2e-3) and is inside again at t = 0.0222, all within the first
    step of 0.05. So A and B have two encounters: the one begun at the setup and a new one
    begun within step 1 (vector [13] of fix nve/subcycle), which then touches at t = 0.42.
    With B and C's, begun at the setup: 3 in the first time unit (C_I = 1: all interact);
    the step ends alone see A and B inside at both ends of step 1, 2."""
    x = np.array([[10.0, 10.0, 0.0], [10.79, 10.0, 0.0], [11.23, 10.0, 0.0]])
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    data = write_data(tmp_path / "three.data", x, v, radius=RADIUS, box=20.0)
    with lammps_instance() as lmp:
        lmp.commands_list([
            *box_commands(data, DT), "pair_style harmonic/stochastic 1.0 1 vicinity 2.0",
            f"pair_coeff * * {K!r}", "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE",
            "fix integrate all nve/subcycle", "fix flat all enforce2d"])
        lmp.command("run 1")
        after_step = encounter_counts(lmp)[0], fix_vector(lmp, "integrate", 13)
        lmp.command("run 19")
        begun, interacting, overlapped = encounter_counts(lmp)
        fix = fix_vector(lmp, "integrate", 13)
        vx = np.asarray(lmp.numpy.extract_atom("v"))[:3, 0].copy()
        ids = np.asarray(lmp.numpy.extract_atom("id"))[:3].copy()
    assert after_step[0] == 3 and after_step[1][12] == 1  # renewed at the end of step 1
    assert fix[0] == 2  # contacts: B with C, then A with B
    assert (begun, interacting, overlapped) == (3, 3, 0)
    assert fix[11] == 0 and fix[12] == 1
    # after both contacts A carries B's speed away, B is at rest, C moves on at 1
    np.testing.assert_allclose(vx[np.argsort(ids)], [-1.0, 0.0, 1.0], atol=1e-9)
