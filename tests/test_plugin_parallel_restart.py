"""Decisions and trajectories independent of the MPI decomposition and of restarts.

The decision of an encounter is a function of
(SEED, IDs, start step) and its state travels with the atoms, so 1 and 2 ranks,
and a run split by write_restart / read_restart, must agree.
"""

from __future__ import annotations

import numpy as np
import pytest

from plugin_support import (
    atoms_by_id,
    box_commands,
    encounter_counts,
    gravity_of,
    lammps_instance,
    paper_state,
    read_sorted_dump,
    run_lmp,
    run_on_ranks,
    stiffness,
    wall_data,
    write_data,
)

pytestmark = pytest.mark.lammps

MODEL = [
    "pair_style harmonic/stochastic 0.5 2024",
    f"pair_coeff * * {stiffness()!r}",
    "compute contacts all reduce sum f_HARMONIC_STOCHASTIC_ENCOUNTERS",
    "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE",
    "fix integrate all nve",
    f"fix gravity all gravity {gravity_of(0.05)!r} vector 1 0 0",
    "fix flat all enforce2d",
]


@pytest.mark.mpi
def test_one_and_two_ranks_give_the_same_decisions_and_trajectories(tmp_path):
    x, v = paper_state(seed=12)
    data = write_data(tmp_path / "box.data", x, v)
    runs = run_on_ranks(tmp_path, (1, 2), lambda ranks: [
        # the 2-rank grid cuts the box at x = L/2, between two grid columns
        f"processors {ranks} 1 1",
        *box_commands(data, 2e-5),
        *MODEL,
        "thermo_style custom step c_contacts",
        "run 40000",
        'print "$(f_HARMONIC_STOCHASTIC_ENCOUNTERS[1]) $(f_HARMONIC_STOCHASTIC_ENCOUNTERS[2])'
        ' $(f_walls[1]:%.17g) $(f_walls[4]:%.17g)" file counts.txt screen no',
        "write_dump all custom final.dump id x y vx vy modify sort id format float %.17g",
    ])
    results = {}
    for ranks, (run_dir, proc) in runs.items():
        assert f"{ranks} by 1 by 1 MPI processor grid" in proc.stdout
        results[ranks] = (np.loadtxt(run_dir / "counts.txt"), read_sorted_dump(run_dir / "final.dump"))
    (counts1, dump1), (counts2, dump2) = results[1], results[2]
    assert counts1[1] >= 50, f"only {counts1[1]} interacting encounters"
    np.testing.assert_array_equal(counts1[:2], counts2[:2])
    np.testing.assert_allclose(counts1[2:], counts2[2:], rtol=1e-12)
    np.testing.assert_array_equal(dump1[:, 0], dump2[:, 0])
    np.testing.assert_allclose(dump1[:, 1:], dump2[:, 1:], rtol=0, atol=1e-10)


def test_run_split_by_restart_equals_uninterrupted_run(tmp_path):
    x, v = paper_state(seed=13)
    data = write_data(tmp_path / "box.data", x, v)
    restart = tmp_path / "split.restart"
    tail = 20000

    # uninterrupted: advance in chunks until contacts are in progress, then go on
    with lammps_instance() as lmp:
        lmp.commands_list(box_commands(data, 2e-5))
        lmp.commands_list([*MODEL, "thermo_style custom step c_contacts", "run 0"])
        split = 0
        while split < 20000 or lmp.extract_compute("contacts", 0, 0) < 2:
            lmp.command("run 500 pre no post no")
            split += 500
            assert split < 200000, "no contact in progress found"
        in_progress = lmp.extract_compute("contacts", 0, 0)
        lmp.command(f"run {tail} pre no post no")
        whole = (atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v"), encounter_counts(lmp), wall_data(lmp))

    # the same, stopped at the split and written to a restart file
    with lammps_instance() as lmp:
        lmp.commands_list(box_commands(data, 2e-5))
        lmp.commands_list([*MODEL, f"run {split}", f"write_restart {restart}"])

    with lammps_instance() as lmp:
        lmp.commands_list([f"read_restart {restart}", "neighbor 0.3 bin", "neigh_modify every 1 delay 0 check yes"])
        lmp.commands_list(["thermo_modify norm no", *MODEL[1:], f"run {tail}"])
        parts = (atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v"), encounter_counts(lmp), wall_data(lmp))

    assert in_progress >= 2
    # an encounter in contact at the split that lost its state would begin anew, overlapped
    assert parts[2][2] == 0
    np.testing.assert_array_equal(whole[2], parts[2])
    np.testing.assert_allclose(whole[0], parts[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(whole[1], parts[1], rtol=0, atol=1e-9)
    for w in "ABCD":
        assert whole[3][w]["hits"] == parts[3][w]["hits"]
        assert whole[3][w]["impulse"] == pytest.approx(parts[3][w]["impulse"], rel=1e-12)
        assert whole[3][w]["pressure"] == pytest.approx(parts[3][w]["pressure"], rel=1e-12)
    assert sum(whole[3][w]["hits"] for w in "ABCD") > 0


@pytest.mark.mpi
@pytest.mark.parametrize("restarted", [False, True])
def test_encounters_survive_a_fix_that_migrates_atoms_before_the_pair_style(tmp_path, restarted):
    """fix balance (rcb) defined first migrates atoms in its pre_exchange, before any
    other fix runs; the encounter state must already be with the atoms then. After a
    restart the internal encounter fix is created last, which must not matter either."""
    x, v = paper_state(seed=14)
    data = write_data(tmp_path / "box.data", x, v)
    finish = [
        'print "$(f_HARMONIC_STOCHASTIC_ENCOUNTERS[1]) $(f_HARMONIC_STOCHASTIC_ENCOUNTERS[2])'
        ' $(f_HARMONIC_STOCHASTIC_ENCOUNTERS[3])" file counts.txt screen no',
        "write_dump all custom final.dump id x y vx vy modify sort id format float %.17g",
    ]
    balance = ["comm_style tiled", "fix bal all balance 200 1.0 rcb"]
    outputs = {}
    for name, ranks in (("plain", 1), ("balanced", 2)):
        run_dir = tmp_path / name
        run_dir.mkdir()
        head = box_commands(data, 2e-5)
        if restarted:
            first = "\n".join([*head, *MODEL, "run 20000", "write_restart split.restart"])
            proc = run_lmp(first, run_dir, ranks=ranks)
            assert proc.returncode == 0, proc.stdout[-2000:]
            head = ["read_restart split.restart", "neighbor 0.3 bin", "neigh_modify every 1 delay 0 check yes"]
            model = ["thermo_modify norm no", *MODEL[1:]]
        else:
            model = MODEL
        lines = [*head, *(balance if name == "balanced" else []), *model, "run 40000", *finish]
        proc = run_lmp("\n".join(lines), run_dir, ranks=ranks)
        assert proc.returncode == 0, proc.stdout[-2000:]
        outputs[name] = (np.loadtxt(run_dir / "counts.txt"), read_sorted_dump(run_dir / "final.dump"))
    (counts1, dump1), (counts2, dump2) = outputs["plain"], outputs["balanced"]
    assert counts1[1] >= 50
    assert counts2[2] == 0  # no encounter in progress was lost and begun anew overlapped
    np.testing.assert_array_equal(counts1, counts2)
    np.testing.assert_allclose(dump1[:, 1:], dump2[:, 1:], rtol=0, atol=1e-9)


def test_wall_totals_follow_their_faces_across_a_restart(tmp_path):
    x, v = paper_state(seed=15)
    data = write_data(tmp_path / "box.data", x, v)
    restart = tmp_path / "walls.restart"
    with lammps_instance() as lmp:
        lmp.commands_list(box_commands(data, 1e-3))
        lmp.commands_list(["fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE",
                           "fix integrate all nve", f"fix gravity all gravity {gravity_of(1.0)!r} vector 1 0 0",
                           "fix flat all enforce2d", "run 3000", f"write_restart {restart}"])
        before = wall_data(lmp)
    with lammps_instance() as lmp:
        lmp.commands_list([f"read_restart {restart}", "fix walls all wall/impulse yhi EDGE ylo EDGE xhi EDGE xlo EDGE"])
        after = {face: [lmp.extract_fix("walls", 0, 1, 3 * k + n) for n in range(2)]
                 for k, face in enumerate("DCBA")}
    assert before["B"]["impulse"] != before["A"]["impulse"]  # gravity makes the faces differ
    for face in "ABCD":
        assert before[face]["hits"] > 0
        assert after[face] == [before[face]["impulse"], before[face]["hits"]]
    # through lmp -in: the Python module of LAMMPS 29Aug2024 and older cuts the message of the
    # exception it raises to 99 characters; the faces asked for and those the restart file has
    proc = run_lmp(f"read_restart {restart}\nfix walls all wall/impulse xlo EDGE xhi EDGE\n", tmp_path)
    assert proc.returncode != 0
    assert all(w in proc.stdout for w in ("restart", "xlo xhi,", "xlo xhi ylo yhi")), proc.stdout
