"""Faults never lose a result or fake one: kill -9, a LAMMPS error, a full disk.

Every test runs the real CLI (``python -m workflow run``) on the real LAMMPS
and plugin, with the smoke preset and short runs, and provokes the fault for
real: the sweep's process group killed with SIGKILL, a case whose atoms leave
the box (LAMMPS stops with "Lost atoms"), a file size limit (setrlimit
RLIMIT_FSIZE in the sweep's process: writes past it fail with EFBIG, as a
full disk fails them with ENOSPC), an obstacle where summary.csv must go.
Outputs cut short are checked against ``workflow.results.summarize`` on a
real case folder that the test truncates.
"""

from __future__ import annotations

import csv
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from workflow.render import prepare
from workflow.results import LOG_TAIL_LINES, summarize
from workflow.schema import load_scene, parse_sets
from process_support import processes_mentioning

pytestmark = pytest.mark.lammps

REPO = Path(__file__).resolve().parent.parent
TWO_CASES = REPO / "tests" / "golden" / "two_cases.toml"  # C_E 0.05, C_I 0 and 0.5, dumps
TWO_IDS = ["CE0.05_CI0.5_seed1", "CE0.05_CI0_seed1"]
LIVENESS_SECONDS = 120  # an upper bound on waiting for an event, never a timing assertion


def command(scene, out, *extra):
    return [sys.executable, "-m", "workflow", "run", str(scene), "--preset", "smoke", "--out",
            str(out), "--no-bars", *map(str, extra)]


def workflow(scene, out, *extra, preexec_fn=None):
    return subprocess.run(command(scene, out, *extra), cwd=REPO, capture_output=True,
                          text=True, timeout=300, preexec_fn=preexec_fn)


def summary(out: Path, case_id: str) -> dict:
    return json.loads((out / case_id / "summary.json").read_text())


def done_lines(stderr: str) -> list[str]:
    """Case ids of the ``done <id>: ...`` lines: one per case computed to the end."""
    return [ln.split()[1].rstrip(":") for ln in stderr.splitlines() if ln.startswith("done ")]


def case_folders(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if p.is_dir() and not p.name.startswith("."))


def assert_summary_csv_agrees_with_the_folders(out: Path) -> list[dict]:
    """summary.csv has one row per case folder, and its values are the folder's summary.json."""
    with (out / "summary.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["case_id"] for r in rows] == case_folders(out)
    for row in rows:
        data = summary(out, row["case_id"])
        assert row["status"] == data["status"] and row["code_version"] == data["code_version"]
        assert int(row["seed"]) == data["seed"] and float(row["v0"]) == data["v0"]
        if data["status"] == "completed":
            for wall, p in data["pressure"].items():
                assert float(row[f"pressure_{wall}"]) == p
                assert int(row[f"hits_{wall}"]) == data["hits"][wall]
            assert float(row["momentum_residual"]) == data["momentum_residual"]
            assert int(row["encounters"]) == data["encounters"]
        else:
            assert row["error"] == data["error"] and "log_tail" not in row
    return rows




def wait_for(condition, what: str):
    deadline = time.monotonic() + LIVENESS_SECONDS
    while not (found := condition()):
        assert time.monotonic() < deadline, f"waited {LIVENESS_SECONDS} s for {what}"
        time.sleep(0.01)
    return found


# ---------------------------------------------------------------------------
# kill -9


KILL_STEPS = 100_000  # duration 10 at dt 1e-4: about a second a case at C_I = 0


def _running_case_before_its_end(out: Path):
    for progress in out.glob(".tmp-*/progress.json"):
        try:
            if json.loads(progress.read_text())["step"] <= 0.6 * KILL_STEPS:
                return progress.parent
        except (OSError, ValueError):
            pass  # being replaced
    return None


def test_sweep_killed_by_sigkill_resumes_without_losing_or_repeating_a_case(tmp_path):
    scene = tmp_path / "three.toml"
    scene.write_text('name = "three"\n[sweep]\nseed = [1, 2, 3]\n')
    ids = [f"CE0_CI0_seed{s}" for s in (1, 2, 3)]
    out = tmp_path / "OUT"
    args = command(scene, out, "--set", "duration=10", "--jobs", "1")
    first_err = tmp_path / "first.err"
    with first_err.open("w") as err:
        # its own process group, as a shell job: kill -9 -PGID hits the sweep
        sweep = subprocess.Popen(args, cwd=REPO, stdout=subprocess.DEVNULL, stderr=err,
                                 start_new_session=True)
    try:
        wait_for(lambda: case_folders(out) if out.is_dir() else [], "the first case's folder")
        # a second sweep into the same OUT would delete the running case: refused
        second = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2 and second.stderr.count("\n") == 1, second.stderr
        assert f"--out {out}: another sweep is writing there" in second.stderr
        wait_for(lambda: _running_case_before_its_end(out), "a case in mid-run")
        os.killpg(sweep.pid, signal.SIGKILL)
    finally:
        if sweep.poll() is None:
            os.killpg(sweep.pid, signal.SIGKILL)
        sweep.wait()
    assert sweep.returncode == -signal.SIGKILL
    # the case's own process group was not killed: it must notice and end by itself
    wait_for(lambda: processes_mentioning(str(out)) == [], "the orphaned case to end")
    (running,) = out.glob(".tmp-*")  # the case the kill interrupted (one at a time)
    assert not (running / "run.json").exists()  # it stopped before its end
    assert json.loads((running / "progress.json").read_text())["step"] < KILL_STEPS
    assert "the sweep that started this case" in (running / "runner.err").read_text()

    before = case_folders(out)
    assert 1 <= len(before) < 3 and running.name.removeprefix(".tmp-") not in before
    assert done_lines(first_err.read_text()) == before
    kept = {cid: ((out / cid / "summary.json").read_bytes(),
                  (out / cid / "summary.json").stat().st_mtime_ns,
                  (out / cid / "log.lammps").stat().st_ino) for cid in before}

    rerun = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    n = len(before)
    assert f"3 of 3 cases completed ({n} cached, {3 - n} run), 0 failed" in rerun.stdout
    # each case computed exactly once over the two sweeps
    assert sorted(done_lines(first_err.read_text()) + done_lines(rerun.stderr)) == ids
    assert case_folders(out) == ids and not list(out.glob(".*"))
    for cid, (text, mtime, inode) in kept.items():
        assert (out / cid / "summary.json").read_bytes() == text
        assert (out / cid / "summary.json").stat().st_mtime_ns == mtime
        assert (out / cid / "log.lammps").stat().st_ino == inode  # LAMMPS did not run it again
    for cid in ids:
        data = summary(out, cid)
        assert data["status"] == "completed" and data["steps"] == KILL_STEPS
        assert min(data["hits"].values()) > 0
    assert_summary_csv_agrees_with_the_folders(out)


# ---------------------------------------------------------------------------
# a LAMMPS error in one case


def test_lammps_error_fails_its_case_alone_with_the_log_tail(tmp_path):
    # v0 = 1e6 at dt = 1e-4: atoms cross the box of side 20 in one step, LAMMPS stops with
    # "Lost atoms"; the two others run at the same time (--jobs 2) and finish
    scene = tmp_path / "blowup.toml"
    scene.write_text('name = "blowup"\n[sweep]\n"particles.v0" = [1.0, 1e6, 1.5]\n')
    out = tmp_path / "OUT"
    bad = "CE0_CI0_seed1_v01e+06"
    good = ["CE0_CI0_seed1_v01", "CE0_CI0_seed1_v01.5"]
    result = workflow(scene, out, "--jobs", "2")
    assert result.returncode == 1, result.stdout + result.stderr
    assert "2 of 3 cases completed (0 cached, 2 run), 1 failed" in result.stdout
    assert f"failed: {bad}" in result.stderr and "Traceback" not in result.stderr
    failed = summary(out, bad)
    assert failed["status"] == "failed" and "ERROR: Lost atoms" in failed["error"]
    log = (out / bad / "log.lammps").read_text().splitlines()
    assert failed["log_tail"] == "\n".join(log[-LOG_TAIL_LINES:])
    assert "ERROR: Lost atoms: original 400" in failed["log_tail"]
    assert not (out / bad / "walls.csv").exists() and "pressure" not in failed
    for cid in good:
        data = summary(out, cid)
        assert data["status"] == "completed" and data["momentum_residual"] <= 1e-9
        assert min(data["hits"].values()) > 0
    rows = assert_summary_csv_agrees_with_the_folders(out)
    assert [r["status"] for r in rows] == ["completed", "completed", "failed"]

    # a failed case is not a result: the same command computes it again, and only it
    stamps = {cid: (out / cid / "summary.json").stat().st_mtime_ns for cid in good + [bad]}
    again = workflow(scene, out, "--jobs", "2")
    assert again.returncode == 1
    assert "2 of 3 cases completed (2 cached, 0 run), 1 failed" in again.stdout
    assert (out / bad / "summary.json").stat().st_mtime_ns != stamps[bad]
    assert all((out / cid / "summary.json").stat().st_mtime_ns == stamps[cid] for cid in good)


# ---------------------------------------------------------------------------
# a full disk


FILE_LIMIT = 16384  # bytes: in.lammps fits, data.lammps (about 23 kB) does not


def _files_stop_at_the_limit():
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_LIMIT, FILE_LIMIT))


def test_disk_full_while_writing_a_case_fails_it_and_nothing_passes_for_a_result(tmp_path):
    out = tmp_path / "OUT"
    result = workflow(TWO_CASES, out, "--jobs", "1", preexec_fn=_files_stop_at_the_limit)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "0 of 2 cases completed (0 cached, 0 run), 2 failed" in result.stdout
    assert "Traceback" not in result.stderr
    for cid in TWO_IDS:
        data = summary(out, cid)
        assert data["status"] == "failed"
        assert data["error"] == f"cannot write the case's files in {out}: File too large"
        # the write really stopped at the limit, and nothing was computed from it
        assert (out / cid / "data.lammps").stat().st_size == FILE_LIMIT
        assert not (out / cid / "log.lammps").exists()
        assert not (out / cid / "walls.csv").exists()
    rows = assert_summary_csv_agrees_with_the_folders(out)
    assert [r["status"] for r in rows] == ["failed", "failed"]

    # with room again, the same command computes both (a failed case is never cached)
    again = workflow(TWO_CASES, out, "--jobs", "2")
    assert again.returncode == 0, again.stderr
    assert "2 of 2 cases completed (0 cached, 2 run), 0 failed" in again.stdout
    assert [r["status"] for r in assert_summary_csv_agrees_with_the_folders(out)] == \
        ["completed", "completed"]


@pytest.fixture(scope="module")
def two_cases_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("faults") / "OUT"
    result = workflow(TWO_CASES, out, "--jobs", "2")
    assert result.returncode == 0, result.stdout + result.stderr
    return out


def test_summary_csv_that_cannot_be_written_is_an_error_and_no_stale_table_stays(
        two_cases_out, tmp_path):
    out = tmp_path / "OUT"
    shutil.copytree(two_cases_out, out)
    (out / "summary.csv.tmp").mkdir()  # where summary.csv is written before its rename
    result = workflow(TWO_CASES, out)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "2 of 2 cases completed (2 cached, 0 run), 0 failed" in result.stdout
    assert all(w in result.stderr for w in ("error: ", str(out / "summary.csv"), "cannot write",
                                            "Is a directory")), result.stderr
    assert not (out / "summary.csv").exists()  # the old one would not agree any more
    (out / "summary.csv.tmp").rmdir()
    again = workflow(TWO_CASES, out)
    assert again.returncode == 0 and (out / "summary.csv").exists()
    assert len(assert_summary_csv_agrees_with_the_folders(out)) == 2


def _case_of(case_id: str):
    scene = load_scene(TWO_CASES, "smoke", parse_sets([]))
    return next(c for c in scene.cases() if c.case_id == case_id)


RUN_INFO = {"wall_seconds": 1.0, "steps_per_second": 5000.0, "ranks": 1}


def test_outputs_cut_short_by_the_test_are_refused_by_summarize(two_cases_out, tmp_path):
    """LAMMPS's own files, truncated here as a full disk would leave them."""
    cid = "CE0.05_CI0.5_seed1"
    rendered = prepare(_case_of(cid))
    whole = tmp_path / "whole"
    shutil.copytree(two_cases_out / cid, whole)
    assert summarize(whole, rendered, RUN_INFO)["status"] == "completed"

    short_walls = tmp_path / "short_walls"
    shutil.copytree(two_cases_out / cid, short_walls)
    raw = (short_walls / "walls_raw.csv").read_text().splitlines(keepends=True)
    assert len(raw) == 53  # fix ave/time's comment, the header, rows at steps 0, ..., 5000
    (short_walls / "walls_raw.csv").write_text("".join(raw[:-1]))
    with pytest.raises(ValueError) as refused:
        summarize(short_walls, rendered, RUN_INFO)
    msg = str(refused.value)  # the file, what it holds and what was expected
    assert all(w in msg for w in ("walls_raw.csv", "50 rows", "step 4900", "51", "step 5000")), msg

    dump = (two_cases_out / cid / "dump.lammpstrj").read_bytes()
    last_frame = dump.rindex(b"ITEM: TIMESTEP")
    # frame 1 without its first atom line: the next frame's ITEM: TIME pair does not count
    first_atom = dump.index(b"\n", dump.index(b"ITEM: ATOMS")) + 1
    one_lost = dump[:first_atom] + dump[dump.index(b"\n", first_atom) + 1:]
    assert dump.startswith(b"ITEM: TIME\n")
    for name, text, whole_frames, begun in [("cut_in_a_line", dump[:-7], 5, 6),
                                            ("cut_at_a_frame", dump[:last_frame], 5, 5),
                                            ("an_atom_line_lost", one_lost, 5, 6)]:
        folder = tmp_path / name
        shutil.copytree(two_cases_out / cid, folder)
        (folder / "dump.lammpstrj").write_bytes(text)
        with pytest.raises(ValueError) as refused:
            summarize(folder, rendered, RUN_INFO)
        msg = str(refused.value)
        assert all(w in msg for w in ("dump.lammpstrj", f"{whole_frames} whole frames",
                                      "400 atoms", f"{begun} begun", "expected 6")), msg


def test_sweep_killed_between_its_two_renames_keeps_the_finished_case(two_cases_out, tmp_path):
    """The state kill -9 leaves just after a case's summary.json, before its folder's rename."""
    out = tmp_path / "OUT"
    shutil.copytree(two_cases_out, out)
    cid = TWO_IDS[0]
    stamp = (out / cid / "summary.json").stat().st_mtime_ns
    os.replace(out / cid, out / f".tmp-{cid}")
    (out / f".old-{cid}-12345").mkdir()  # the folder it was replacing, never removed
    result = workflow(TWO_CASES, out)
    assert result.returncode == 0, result.stderr
    assert "2 of 2 cases completed (2 cached, 0 run), 0 failed" in result.stdout
    assert (out / cid / "summary.json").stat().st_mtime_ns == stamp
    assert not list(out.glob(".*"))
    assert case_folders(out) == sorted(TWO_IDS)
