"""The outputs of a case as the workflow writes them with LAMMPS's own commands
(lammps_inputs/wall_data.lmp, dumps.lmp; doc/output_format.md), and the plugin's compute
velocity/moments that they carry.

The wall rows of fix ave/time over one sample must be the doubles fix print's
$(...:%.17g) gives, bit for bit; the dump's stride schedule must give the frames of its
window, each the frame a plain dump writes at that step; a run split by ``run N upto`` must
write every row and every frame once.
"""

from __future__ import annotations

import numpy as np
import pytest

from plugin_support import (box_commands, lammps_instance, paper_state, run_on_ranks, stiffness,
                            write_data)

from workflow.lammpstrj import read_dump

pytestmark = pytest.mark.lammps

# the values of a walls_raw.csv row (lammps_inputs/wall_data.lmp), with computes in place
# of the thermo keywords so that fix print and fix ave/time read the same numbers
VALUES = ["step", "time", "f_walls[1]", "f_walls[2]", "f_walls[3]", "f_walls[10]",
          "c_momentum[1]", "c_momentum[2]", "c_kinetic", "c_thermo_pe", "v_etotal",
          "c_encounters[1]", "c_encounters[2]", "f_integrate[1]", "f_integrate[9]"]
COLUMNS = "step,time,I_A,hits_A,P_A,I_D,px,py,ke,pe,etotal,encounters,interacting,contacts,exact"
COLUMNS_DUMP = "id type x y z vx vy vz v_contacts"


def gas_commands(datafile, dt: float = 0.05) -> list[str]:
    """The paper's box and springs under fix nve/subcycle, C_E = 0.05, C_I = 0.7."""
    return [
        *box_commands(datafile, dt, skin=1.4),
        "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE",
        "pair_style harmonic/stochastic 0.7 1 vicinity 2",
        f"pair_coeff * * {stiffness()!r}",
        "compute encounters all pair harmonic/stochastic",
        "variable contacts atom f_HARMONIC_STOCHASTIC_ENCOUNTERS",
        "fix gravity all gravity 0.00125 vector 1 0 0",
        "fix_modify gravity energy yes",
        "fix integrate all nve/subcycle",
        "fix flat all enforce2d",
        "compute momentum all momentum",
        "compute kinetic all ke",
        "variable etotal equal c_kinetic+c_thermo_pe",
        "thermo 1000",
    ]


@pytest.fixture
def gas_data(tmp_path):
    x, v = paper_state(seed=1)
    return write_data(tmp_path / "gas.data", x, v)


def read_csv_lines(lines):
    return np.array([[float(s) for s in line.split(",")] for line in lines[1:]])


def read_csv(path):
    lines = path.read_text().splitlines()
    return lines[0], read_csv_lines(lines)


def test_wall_rows_of_fix_ave_time_are_fix_prints_doubles_and_a_split_run_writes_each_once(
        gas_data, tmp_path):
    """lammps_inputs/wall_data.lmp's fix ave/time over one sample, format ,%.17g: the doubles
    fix print's $(...:%.17g) gives, row for row, in a run split into the runner's pieces."""
    ours, theirs = tmp_path / "ours.csv", tmp_path / "theirs.csv"
    # fix print's $(v_etotal) would pass the variable through its %.15g text, so it gets
    # the variable's formula; fix ave/time reads the variable's double itself
    row = ",".join("$(step)" if v == "step" else "$(c_kinetic+c_thermo_pe:%.17g)"
                   if v == "v_etotal" else f"$({v}:%.17g)" for v in VALUES)
    values = " ".join("v_time_row" if v == "time" else v for v in VALUES[1:])
    with lammps_instance() as lmp:
        lmp.commands_list([
            *gas_commands(gas_data),
            "variable time_row equal time",
            f"fix rows all ave/time 1 1 2 {values} file {ours} format ,%.17g "
            f"title1 \"# rows\" title2 \"{COLUMNS}\"",
            f"fix print all print 2 \"{row}\" file {theirs} screen no title \"{COLUMNS}\"",
            # pieces as the workflow's runner makes them: no row may come twice
            "run 150",
            "run 301 upto pre no post no",
            "run 400 upto pre no",
        ])
    text = ours.read_text().splitlines()
    assert text[0] == "# rows"
    head, a = text[1], read_csv_lines(text[1:])
    head_b, b = read_csv(theirs)
    assert head == head_b == COLUMNS
    assert a.shape == b.shape == (201, len(VALUES))
    assert np.array_equal(a[:, 0], np.arange(0, 401, 2))
    # every number the same double (NaN never appears: P_W is 0 at t = 0)
    assert np.array_equal(a, b)
    last = dict(zip(COLUMNS.split(","), a[-1]))
    # the events the rows count happened: wall hits, encounters, contacts
    assert last["hits_A"] > 10 and last["encounters"] > 100 and last["contacts"] > 10
    assert abs(last["etotal"] - a[0, COLUMNS.split(",").index("etotal")]) < 1e-8 * 400
    # %.17g: the time of step 2 is written 0.10000000000000001, which reads back as 0.1
    assert text[3].split(",")[1] == "0.10000000000000001"


def frames(path):
    """(step, time, box, columns, atom rows) of every frame of a text dump (read_dump)."""
    d = read_dump(path)
    assert d.has_written_time
    return [(int(d.steps[k]), float(d.times[k]), d.box[k], d.columns, d.values[k])
            for k in range(d.n_frames)]


def frames_by_step(path):
    """{step: (header, atom rows)} of a text dump's frames; the header (time, box bounds,
    columns) as a tuple that compares by value."""
    return {step: ((time, tuple(box.ravel()), columns), rows)
            for step, time, box, columns, rows in frames(path)}


def test_dump_on_a_stride_schedule_writes_each_frame_once_on_one_and_two_ranks(
        gas_data, tmp_path):
    """lammps_inputs/dumps.lmp's schedule, dump_modify every v_ of stride(first, last, every):
    from a first step that is no multiple of the interval to a last before the run's end, and
    from step 0 with first yes, in a run split into the runner's pieces; each frame the
    frame a dump of every 10 steps writes at that step, header and numbers."""
    runs = run_on_ranks(tmp_path, (1, 2), lambda n: [
        *gas_commands(gas_data),
        "variable late equal stride(50,190,20)",
        f"dump late all custom 20 late.lammpstrj {COLUMNS_DUMP}",
        "dump_modify late sort id time yes every v_late format float %.17g",
        "variable early equal stride(0,100,40)",
        f"dump early all custom 40 early.lammpstrj {COLUMNS_DUMP}",
        "dump_modify early sort id time yes every v_early first yes format float %.17g",
        f"dump all all custom 10 all.lammpstrj {COLUMNS_DUMP}",
        "dump_modify all sort id time yes format float %.17g",
        # pieces as the workflow's runner makes them (110 ends one on a frame of late):
        # no frame may come twice or be lost
        "run 50",
        "run 110 upto pre no post no",
        "run 260 upto pre no"])
    contacts_seen = 0
    for n, (folder, _proc) in runs.items():
        every = frames_by_step(folder / "all.lammpstrj")
        assert sorted(every) == list(range(0, 261, 10)), n
        for name, steps in (("late", range(50, 191, 20)), ("early", (0, 40, 80))):
            ours = frames_by_step(folder / f"{name}.lammpstrj")
            assert (folder / f"{name}.lammpstrj").read_text().count("ITEM: TIMESTEP") == \
                len(steps), (n, name)
            assert sorted(ours) == list(steps), (n, name, sorted(ours))
            for step, (header, rows) in ours.items():
                assert header == every[step][0], (n, name, header)
                assert rows.shape == (400, 9)
                assert np.array_equal(rows[:, 0], np.arange(1, 401))    # sorted by id
                assert np.array_equal(rows, every[step][1]), (n, name, step)
                contacts_seen += int(rows[:, 8].sum())
    # the per-atom column is the pair style's contacts: some were seen
    assert contacts_seen > 0


def test_velocity_moments_equal_the_sums_of_the_dumped_velocities_on_one_and_two_ranks(
        gas_data, tmp_path):
    """compute velocity/moments (doc/compute_velocity_moments.md) against numpy's sums of
    v_x^k, v_y^k over the atoms of the same steps' dump, and against compute reduce of
    atom-style variables; from the +-v0 start (excess kurtosis of v_x exactly -2) into the
    collisions that change it."""
    powers = [(f"v{c}", k) for c in "xy" for k in (2, 3, 4)]
    runs = run_on_ranks(tmp_path, (1, 2), lambda n: [
        *gas_commands(gas_data),
        *[f"variable {c}{k} atom {'*'.join([c] * k)}" for c, k in powers],
        "compute moments all velocity/moments",
        "compute reduced all reduce sum vx v_vx2 v_vx3 v_vx4 vy v_vy2 v_vy3 v_vy4",
        "fix rows all ave/time 1 1 20 " + " ".join(f"c_moments[{k}]" for k in range(1, 9))
        + " " + " ".join(f"c_reduced[{k}]" for k in range(1, 9)) + " file m.csv format ,%.17g",
        "dump snaps all custom 20 v.lammpstrj id vx vy",
        "dump_modify snaps sort id format float %.17g",
        "run 200"])
    for n, (folder, _proc) in runs.items():
        rows = np.loadtxt(folder / "m.csv", delimiter=",", ndmin=2)
        dump = read_dump(folder / "v.lammpstrj", dt=1.0)
        assert dump.columns == ("id", "vx", "vy") and dump.n_atoms == 400
        assert len(rows) == dump.n_frames == 11, n
        kurtosis = []
        for row, v in zip(rows, dump.values):
            expected = [np.sum(v[:, c] ** k) for c in (1, 2) for k in (1, 2, 3, 4)]
            # the same doubles up to the order of the additions over atoms and ranks
            np.testing.assert_allclose(row[1:9], expected, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(row[1:9], row[9:17], rtol=1e-12, atol=1e-12)
            vx = v[:, 1]
            mu2, mu4 = np.mean((vx - vx.mean()) ** 2), np.mean((vx - vx.mean()) ** 4)
            kurtosis.append(mu4 / mu2**2 - 3.0)
        # the start: every v_x is +-v0, so <v_x^4> / <v_x^2>^2 = 1 exactly, and about
        # the mean (p of them +v0, 1 - p of them -v0) 1 / (p (1 - p)) - 6, near -2
        assert rows[0][4] * 400 / rows[0][2] ** 2 == pytest.approx(1.0, abs=1e-14)
        share = (1 + rows[0][1] / 400) / 2    # v0 = 1
        assert kurtosis[0] == pytest.approx(1 / (share * (1 - share)) - 6, abs=1e-12)
        assert abs(kurtosis[-1] + 2.0) > 1e-6, kurtosis


def test_velocity_moments_takes_no_arguments(tmp_path):
    x, v = paper_state(seed=1, nx=4)
    data = write_data(tmp_path / "small.data", x, v)
    text = error_of([*box_commands(data, 1e-3), "compute m all velocity/moments 2"])
    assert text.startswith("ERROR") and "expected 'compute ID group-ID velocity/moments' (no " \
        "arguments)" in text.splitlines()[0], text


def error_of(commands: list[str]) -> str:
    with lammps_instance() as lmp:
        with pytest.raises(Exception) as caught:
            lmp.commands_list(commands)
        return str(caught.value)
