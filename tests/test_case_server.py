"""The sweep's case servers, ``python -m workflow.runner --serve FD OUT``, on the real LAMMPS
and plugin: one process runs a slot's single-rank cases in turn, each in a new LAMMPS
instance.

- A case run by a server after other cases writes the same bytes as the same case run by a
  process of its own (``python -m workflow.runner CASE``).
- A case that fails ends its server: the cases after it are not run by it.
- A server killed in mid-case (SIGKILL, as a crash would end it) fails that case alone, with
  the signal in its error, and the sweep's next case runs in a new server.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from workflow.render import prepare
from workflow.schema import load_scene, parse_sets
from process_support import processes_mentioning

pytestmark = pytest.mark.lammps

REPO = Path(__file__).resolve().parent.parent
TWO_CASES = REPO / "tests" / "golden" / "two_cases.toml"  # C_E 0.05, C_I 0 and 0.5, dumps
#: what a case leaves that depends on its numbers alone (log.lammps has timings)
OUTPUTS = ("walls_raw.csv", "dump.lammpstrj")
LIVENESS_SECONDS = 120  # an upper bound on waiting for an event, never a timing assertion


def render(folder: Path, sets: list[tuple[str, object]]) -> Path:
    (case,) = load_scene(TWO_CASES, "smoke", sets).cases()
    prepare(case).write(folder)
    return folder


def servers_of(out: Path) -> list[int]:
    """PIDs of the running server processes of the sweep into ``out``."""
    pids = []
    for pid in processes_mentioning("--serve"):
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:  # it ended meanwhile
            continue
        if b"workflow.runner" in cmdline and str(out).encode() in cmdline:
            pids.append(pid)
    return pids


def start_sweep(tmp_path: Path, seeds: int, duration: float) -> tuple[subprocess.Popen, Path]:
    """A sweep of ``seeds`` smoke cases one at a time, started; it and its OUT."""
    scene = tmp_path / "seeds.toml"
    scene.write_text(f'name = "seeds"\n[sweep]\nseed = {list(range(1, seeds + 1))}\n')
    out = tmp_path / "OUT"
    sweep = subprocess.Popen([sys.executable, "-m", "workflow", "run", str(scene), "--preset",
                              "smoke", "--set", f"duration={duration}", "--jobs", "1", "--out",
                              str(out), "--no-bars"], cwd=REPO, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    return sweep, out


def serve(folders: list[Path], cwd: Path) -> tuple[list[str], int]:
    """Run ``folders`` through one server; its replies and exit status."""
    read, write = os.pipe()
    proc = subprocess.Popen([sys.executable, "-m", "workflow.runner", "--serve", str(write),
                             str(cwd)], stdin=subprocess.PIPE, pass_fds=(write,), text=True,
                            cwd=REPO)
    os.close(write)
    with os.fdopen(read) as replies:
        proc.stdin.write("".join(f"{f}\n" for f in folders))
        proc.stdin.close()
        lines = replies.read().splitlines()
    return lines, proc.wait(timeout=LIVENESS_SECONDS)


def test_server_cases_write_the_bytes_of_cases_run_alone(tmp_path):
    sets = [parse_sets([f"C_I={ci}", f"seed={seed}"]) for ci, seed in
            [(0.5, 1), (0.0, 2), (0.5, 3)]]
    served = [render(tmp_path / "served" / str(i), s) for i, s in enumerate(sets)]
    alone = [render(tmp_path / "alone" / str(i), s) for i, s in enumerate(sets)]
    replies, status = serve(served, tmp_path)
    assert replies == ["0", "0", "0"] and status == 0
    for one in alone:
        run = subprocess.run([sys.executable, "-m", "workflow.runner", str(one)], cwd=REPO,
                             capture_output=True, text=True, timeout=LIVENESS_SECONDS)
        assert run.returncode == 0, run.stderr
    for a, b in zip(served, alone):
        assert json.loads((a / "run.json").read_text())["steps"] == \
            json.loads((b / "run.json").read_text())["steps"] > 0
        for name in OUTPUTS:
            assert (a / name).read_bytes() == (b / name).read_bytes(), (a, name)
        assert (a / "runner.err").read_text() == ""
    # the cases differ, so equal bytes mean each was run as itself
    assert (served[0] / "walls_raw.csv").read_bytes() != (served[2] / "walls_raw.csv").read_bytes()


def test_a_failed_case_ends_its_server(tmp_path):
    good = render(tmp_path / "good", parse_sets(["C_I=0"]))
    # atoms cross the box in one step: LAMMPS stops with "Lost atoms"
    bad = render(tmp_path / "bad", parse_sets(["C_I=0", "particles.v0=1e6"]))
    after = render(tmp_path / "after", parse_sets(["C_I=0", "seed=2"]))
    replies, status = serve([good, bad, after], tmp_path)
    assert replies == ["0", "1"] and status == 1
    assert "ERROR: Lost atoms" in (bad / "runner.err").read_text()
    assert (good / "run.json").is_file() and not (after / "log.lammps").exists()


def test_a_server_killed_in_a_case_fails_that_case_alone(tmp_path):
    sweep, out = start_sweep(tmp_path, 3, 10)
    try:
        deadline = time.monotonic() + LIVENESS_SECONDS
        first = out / ".tmp-CE0_CI0_seed1"
        while not (first / "progress.json").exists():  # seed 1 in mid-run
            assert sweep.poll() is None and time.monotonic() < deadline
            time.sleep(0.02)
        (server,) = servers_of(out)
        os.kill(server, signal.SIGKILL)
        stdout, stderr = sweep.communicate(timeout=LIVENESS_SECONDS)
    finally:
        if sweep.poll() is None:
            sweep.kill()
    assert sweep.returncode == 1, stdout + stderr
    assert "2 of 3 cases completed (0 cached, 2 run), 1 failed" in stdout
    summaries = {p.parent.name: json.loads(p.read_text()) for p in out.glob("*/summary.json")}
    failed = [cid for cid, s in summaries.items() if s["status"] == "failed"]
    # the case in mid-run when the kill came (seed 1, unless it had just ended)
    assert len(summaries) == 3 and len(failed) == 1, summaries
    assert f"status {-signal.SIGKILL}" in summaries[failed[0]]["error"]
    for cid, done in summaries.items():
        if cid not in failed:
            assert done["status"] == "completed" and min(done["hits"].values()) > 0
    assert processes_mentioning(str(out)) == []  # no server outlives its sweep
    shutil.rmtree(out)


def test_one_server_runs_all_the_cases_of_a_slot(tmp_path):
    sweep, out = start_sweep(tmp_path, 4, 5)
    seen: set[int] = set()
    deadline = time.monotonic() + LIVENESS_SECONDS
    while sweep.poll() is None:  # every server process of the sweep, while it runs
        seen.update(servers_of(out))
        assert time.monotonic() < deadline
        time.sleep(0.01)
    stdout, stderr = sweep.communicate()
    assert sweep.returncode == 0, stdout + stderr
    assert "4 of 4 cases completed (0 cached, 4 run), 0 failed" in stdout
    assert len(seen) == 1, seen
