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
