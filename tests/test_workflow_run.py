"""The workflow on the real LAMMPS and plugin: ``python -m workflow run`` end to end.

Two smoke cases of the paper's box (tests/golden/two_cases.toml, 5000 steps
each, gravity C_E = 0.05, C_I = 0 and 0.5) run once through the CLI; the tests
check the output folder against doc/output_format.md, the momentum identity of
doc/model.md 2, that the rendered input alone (``lmp -in``) gives the same wall
data, that a second run recomputes nothing, that an interrupted sweep resumes
with only the missing case, that a failing case is reported while the other
goes on, and that ``--ranks 2`` gives the 1-rank results.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from workflow.lammpstrj import read_dump
from workflow.files import read_table
from process_support import default_sigint, processes_mentioning, wait_for_progress

pytestmark = pytest.mark.lammps

REPO = Path(__file__).resolve().parent.parent
SCENE = REPO / "tests" / "golden" / "two_cases.toml"
LMP = Path(sys.prefix) / "bin" / "lmp"
CASES = ["CE0.05_CI0.5_seed1", "CE0.05_CI0_seed1"]

# doc/output_format.md
SUMMARY_KEYS = {"status", "case_id", "scene", "preset", "C_E", "C_I", "seed", "start", "jitter",
                "seeding", "case_seed", "dt", "steps",
                "duration", "N", "L", "r", "m", "v0", "g", "K", "dimension", "pressure",
                "steady_window", "delta_p", "delta_p_theory", "momentum_residual",
                "energy_rel_error", "encounters", "interacting_encounters", "wall_seconds",
                "steps_per_second", "code_version"}
WALLS_COLUMNS = (["step", "time"]
                 + [f"{q}_{w}" for w in "ABCD" for q in ("I", "hits", "P", "Pwin")]
                 + ["px", "py", "ke", "pe", "etotal", "encounters", "interacting"]
                 # compute velocity/moments: the relaxation of the velocity distribution
                 + [f"sum_v{a}{k}" for a in "xy" for k in ("", "2", "3", "4")])


def workflow(*args, timeout=240, cwd=REPO):
    return subprocess.run([sys.executable, "-m", "workflow", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def smoke_run(out: Path, *extra, cwd=REPO):
    return workflow("run", SCENE, "--preset", "smoke", "--out", out, "--no-bars", *extra,
                    cwd=cwd)


def summary(out: Path, case_id: str) -> dict:
    return json.loads((out / case_id / "summary.json").read_text())


@pytest.fixture(scope="module")
def smoke_out(tmp_path_factory):
    where = tmp_path_factory.mktemp("workflow")
    out = where / "OUT"
    # a relative --out, as make run gives it
    result = smoke_run(Path("OUT"), "--jobs", "2", cwd=where)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "2 of 2 cases completed (0 cached, 2 run), 0 failed" in result.stdout
    return out


def test_case_folders_hold_the_contract_files(smoke_out):
    assert sorted(p.name for p in smoke_out.iterdir()) == sorted(CASES + ["summary.csv"])
    for case_id in CASES:
        names = {p.name for p in (smoke_out / case_id).iterdir()}
        assert {"in.lammps", "data.lammps", "log.lammps", "walls.csv", "dump.lammpstrj",
                "summary.json"} <= names
        assert not any(n.endswith(".tmp") for n in names)
        data = summary(smoke_out, case_id)
        assert SUMMARY_KEYS <= set(data), SUMMARY_KEYS - set(data)
        assert data["status"] == "completed" and data["case_id"] == case_id
        assert data["steps"] == 5000 and data["N"] == 400 and data["K"] == pytest.approx(1e6)
        assert set(data["pressure"]) == set("ABCD")


@pytest.mark.parametrize("case_id", CASES)
def test_momentum_identity_holds_and_walls_were_hit(smoke_out, case_id):
    data = summary(smoke_out, case_id)
    # doc/model.md 2: exact up to round-off
    assert data["momentum_residual"] <= 1e-9
    walls = read_table(smoke_out / case_id / "walls.csv")
    for w in "ABCD":
        assert walls[f"hits_{w}"][-1] > 0
    # recompute the x identity here, independently of workflow.results
    t, mass = walls["time"], 400 * 1.0
    lhs = walls["I_B"] - walls["I_A"]
    rhs = mass * data["g"] * t - (walls["px"] - walls["px"][0])
    assert np.max(np.abs(lhs - rhs)) <= 1e-9 * np.max(walls["I_A"] + walls["I_B"])
    assert data["delta_p_theory"] == pytest.approx(400 * 0.00125 / 20, rel=1e-12)


def test_walls_csv_columns_and_pressures(smoke_out):
    case_id = "CE0.05_CI0.5_seed1"
    path = smoke_out / case_id / "walls.csv"
    header = path.read_text().splitlines()[0].split(",")
    assert header == WALLS_COLUMNS
    walls = read_table(path)
    data = summary(smoke_out, case_id)
    t = walls["time"]
    assert t[0] == 0 and len(t) == 51 and t[-1] == pytest.approx(0.5, rel=1e-15)
    for w in "ABCD":
        assert math.isnan(walls[f"Pwin_{w}"][0]) and walls[f"P_{w}"][0] == 0
        assert walls[f"P_{w}"][-1] == pytest.approx(walls[f"I_{w}"][-1] / (20 * t[-1]), rel=1e-14)
        assert data["pressure"][w] == walls[f"P_{w}"][-1]
        # the windows tile the run: the time average of Pwin is the final running P
        mean_pwin = np.sum(walls[f"Pwin_{w}"][1:] * np.diff(t)) / t[-1]
        assert mean_pwin == pytest.approx(walls[f"P_{w}"][-1], rel=1e-12)
    i0, i1 = (np.searchsorted(t, x) for x in data["steady_window"])
    expected = ((walls["I_B"][i1] - walls["I_B"][i0]) - (walls["I_A"][i1] - walls["I_A"][i0])) \
        / (20 * (t[i1] - t[i0]))
    assert data["delta_p"] == pytest.approx(expected, rel=1e-12)


def test_encounters_counted_only_with_collisions(smoke_out):
    on = summary(smoke_out, "CE0.05_CI0.5_seed1")
    off = summary(smoke_out, "CE0.05_CI0_seed1")
    assert off["encounters"] == 0 and off["interacting_encounters"] == 0
    n, k = on["encounters"], on["interacting_encounters"]
    assert n > 100
    # each encounter interacts with probability C_I^2 = 0.25; 4 sigma binomial bound
    assert abs(k - 0.25 * n) <= 4 * math.sqrt(n * 0.25 * 0.75)
    # C_I = 0 with gravity: velocity Verlet is exact for a constant force, walls are
    # elastic: the paper's energy criterion 5e-6 holds with room to spare
    assert off["energy_rel_error"] < 5e-6
    assert on["energy_rel_error"] > off["energy_rel_error"]


def test_dump_has_the_window_frames_with_their_time(smoke_out):
    path = smoke_out / "CE0.05_CI0.5_seed1" / "dump.lammpstrj"
    dump = read_dump(path)
    # window [0.5, 1] of 0.5 time units every 0.05: steps 2500, 3000, ..., 5000
    assert dump.has_written_time and dump.steps.tolist() == list(range(2500, 5001, 500))
    assert dump.times == pytest.approx([s * 1e-4 for s in dump.steps], rel=1e-12)
    assert dump.columns == ("id", "type", "x", "y", "z", "vx", "vy", "vz", "v_contacts")
    # floats at %.17g (doc/output_format.md): the doubles come back exactly; the text of
    # the first atom line of the first frame (after its 11 header lines, with ITEM: TIME)
    first_atom = path.read_text().splitlines()[11].split()
    x, vx = first_atom[2], first_atom[5]
    assert float(repr(float(x))) == float(x) and len(x.replace(".", "").lstrip("0")) >= 16
    assert abs(float(vx)) != 1.0 and len(vx.replace("-", "").replace(".", "").lstrip("0")) >= 16


def test_summary_csv_has_one_sorted_row_per_case(smoke_out):
    rows = (smoke_out / "summary.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert len(rows) == 3
    assert [r.split(",")[header.index("case_id")] for r in rows[1:]] == sorted(CASES)
    assert {"pressure_A", "pressure_D", "momentum_residual", "code_version"} <= set(header)


def test_rendered_input_alone_gives_the_same_walls_data(smoke_out, tmp_path):
    case_id = "CE0.05_CI0.5_seed1"
    alone = tmp_path / "alone"
    rendered = workflow("render", SCENE, "--preset", "smoke", "--set", "C_I=0.5", "--dir", alone)
    assert rendered.returncode == 0, rendered.stderr
    case = smoke_out / case_id
    for name in ("in.lammps", "data.lammps"):
        assert (alone / name).read_bytes() == (case / name).read_bytes()
    run = subprocess.run([str(LMP), "-in", "in.lammps", "-screen", "none"], cwd=alone,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    a, b = read_table(alone / "walls_raw.csv"), read_table(case / "walls_raw.csv")
    assert list(a) == list(b) and len(a["step"]) == 51
    assert a["hits_A"][-1] > 0 and a["encounters"][-1] > 0
    for name in a:
        if name == "time" or name.startswith("P_"):
            # LAMMPS's elapsed time is summed per run command: round-off differs
            assert np.allclose(a[name], b[name], rtol=1e-13, atol=0), name
        else:
            assert np.array_equal(a[name], b[name]), name
    dump_a, dump_b = read_dump(alone / "dump.lammpstrj"), read_dump(case / "dump.lammpstrj")
    assert dump_a.n_frames == dump_b.n_frames == 6 and dump_a.n_atoms == 400
    assert dump_a.has_written_time and dump_b.has_written_time
    assert dump_a.columns == dump_b.columns and np.array_equal(dump_a.steps, dump_b.steps)
    # LAMMPS's elapsed time is summed per run command: round-off differs; all else is equal
    assert dump_a.times == pytest.approx(dump_b.times, rel=1e-13)
    assert np.array_equal(dump_a.box, dump_b.box)
    assert np.array_equal(dump_a.values, dump_b.values)


def test_second_run_recomputes_nothing_and_a_lost_case_is_rerun_alone(smoke_out, tmp_path):
    out = tmp_path / "OUT"
    shutil.copytree(smoke_out, out)  # copy2 keeps the mtimes
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/*")}
    again = smoke_run(out)
    assert again.returncode == 0, again.stderr
    assert "2 of 2 cases completed (2 cached, 0 run)" in again.stdout
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/*")} == stamps

    # a sweep killed during a case leaves only its temporary folder, never a result
    shutil.rmtree(out / "CE0.05_CI0.5_seed1")
    stale = out / ".tmp-CE0.05_CI0.5_seed1"
    stale.mkdir()
    (stale / "walls_raw.csv").write_text("step,time\n0,0\n")
    resumed = smoke_run(out)
    assert resumed.returncode == 0, resumed.stderr
    assert "2 of 2 cases completed (1 cached, 1 run)" in resumed.stdout
    assert not stale.exists()
    kept = [p for p in stamps if p.parent.name == "CE0.05_CI0_seed1"]
    assert all(p.stat().st_mtime_ns == stamps[p] for p in kept)
    assert summary(out, "CE0.05_CI0.5_seed1")["status"] == "completed"




def test_interrupt_stops_the_case_cleanly_and_the_rerun_computes_only_it(tmp_path):
    out = tmp_path / "OUT"
    args = [sys.executable, "-m", "workflow", "run", str(SCENE), "--preset", "smoke", "--out",
            str(out), "--no-bars", "--jobs", "1", "--set", "C_I=0", "--set", "duration=0.5,5"]
    parent = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, preexec_fn=default_sigint)
    long_tmp = out / ".tmp-CE0.05_CI0_seed1_T5"
    wait_for_progress(parent, long_tmp)
    parent.send_signal(signal.SIGINT)  # what Ctrl-C sends
    stdout, stderr = parent.communicate(timeout=60)
    assert parent.returncode == 130, stdout + stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert summary(out, "CE0.05_CI0_seed1_T0.5")["status"] == "completed"
    assert not (out / "CE0.05_CI0_seed1_T5").exists() and not long_tmp.exists()
    assert processes_mentioning(str(long_tmp)) == []

    stamp = (out / "CE0.05_CI0_seed1_T0.5" / "summary.json").stat().st_mtime_ns
    rerun = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=240)
    assert rerun.returncode == 0, rerun.stderr
    assert "2 of 2 cases completed (1 cached, 1 run)" in rerun.stdout
    assert (out / "CE0.05_CI0_seed1_T0.5" / "summary.json").stat().st_mtime_ns == stamp
    assert summary(out, "CE0.05_CI0_seed1_T5")["steps"] == 50_000


def test_failed_case_is_reported_with_its_log_and_the_other_goes_on(tmp_path):
    out = tmp_path / "OUT"
    # v0 = 1e6: atoms cross the box in one step and LAMMPS stops with "Lost atoms"
    result = smoke_run(out, "--set", "C_I=0", "--set", "particles.v0=1,1e6")
    assert result.returncode == 1
    assert "1 of 2 cases completed (0 cached, 1 run), 1 failed" in result.stdout
    failed = summary(out, "CE0.05_CI0_seed1_v01e+06")
    assert failed["status"] == "failed" and "Lost atoms" in failed["error"]
    assert "ERROR: Lost atoms" in failed["log_tail"]
    assert "Lost atoms" in result.stderr
    assert summary(out, "CE0.05_CI0_seed1_v01")["status"] == "completed"
    with (out / "summary.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["status"] for r in rows] == ["completed", "failed"]
    assert "Lost atoms" in rows[1]["error"] and "log_tail" not in rows[1]


@pytest.mark.mpi
def test_two_ranks_per_case_give_the_one_rank_results(smoke_out, tmp_path):
    out = tmp_path / "OUT"
    result = smoke_run(out, "--ranks", "2", "--jobs", "1")
    assert result.returncode == 0, result.stdout + result.stderr
    for case_id in CASES:
        assert "2 by 1 by 1 MPI processor grid" in (out / case_id / "log.lammps").read_text()
        two, one = summary(out, case_id), summary(smoke_out, case_id)
        assert two["ranks"] == 2 and one["ranks"] == 1
        assert two["code_version"] == one["code_version"]
        assert two["momentum_residual"] <= 1e-9
        assert two["encounters"] == one["encounters"]
        a = read_table(out / case_id / "walls.csv")
        b = read_table(smoke_out / case_id / "walls.csv")
        for w in "ABCD":
            assert np.array_equal(a[f"hits_{w}"], b[f"hits_{w}"])
            assert np.allclose(a[f"I_{w}"], b[f"I_{w}"], rtol=1e-12, atol=0)
        # momentum sums differ in the order of summation only
        assert np.allclose(a["px"], b["px"], rtol=0, atol=1e-12)


def test_cube_in_3d_has_six_walls_and_the_momentum_identity_on_each_axis(tmp_path):
    out = tmp_path / "OUT"
    result = workflow("run", REPO / "tests" / "golden" / "cube.toml", "--out", out, "--no-bars")
    assert result.returncode == 0, result.stdout + result.stderr
    data = summary(out, "CE0.05_CI0.7_seed1")
    assert data["dimension"] == 3 and data["N"] == 125
    assert set(data["pressure"]) == set("ABCDEF") and min(data["hits"].values()) > 0
    assert data["encounters"] > 0 and data["momentum_residual"] <= 1e-9
    walls = read_table(out / "CE0.05_CI0.7_seed1" / "walls.csv")
    # doc/model.md 2 along z: I_F - I_E = -(Pz(t) - Pz(0)); walls are faces of area L^2
    lhs = walls["I_F"] - walls["I_E"]
    assert np.max(np.abs(lhs + walls["pz"] - walls["pz"][0])) <= 1e-9 * np.max(walls["I_F"])
    assert walls["P_E"][-1] == pytest.approx(walls["I_E"][-1] / (100 * 2.0), rel=1e-14)
    assert data["delta_p_theory"] == pytest.approx(125 * 0.05 / 20 / 100, rel=1e-12)
