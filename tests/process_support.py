"""Helpers of the tests that start sweeps as processes and watch them stop."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def run_sweep(out: Path, *args: str, scene: str = "scenes/paper.toml",
              timeout: float = 600) -> Path:
    """``python -m workflow run SCENE ARGS --out OUT --no-bars`` from the repository, which
    must succeed; OUT."""
    run = subprocess.run([sys.executable, "-m", "workflow", "run", scene, *args, "--out",
                          str(out), "--no-bars"], cwd=REPO, capture_output=True, text=True,
                         timeout=timeout)
    assert run.returncode == 0, run.stderr
    return out


def processes_mentioning(text: str) -> list[int]:
    """PIDs of the processes whose command line contains `text` (Linux /proc)."""
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            if text.encode() in (proc / "cmdline").read_bytes():
                pids.append(int(proc.name))
        except OSError:
            pass
    return pids


def wait_until(parent: subprocess.Popen, done, what: str, timeout: float = 120.0) -> None:
    """Wait until ``done()``; the sweep ``parent`` must live meanwhile, and ``what`` is the
    failure's message after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not done():
        assert parent.poll() is None, parent.communicate()
        assert time.monotonic() < deadline, what
        time.sleep(0.02)


def wait_for_progress(parent: subprocess.Popen, case_tmp: Path, timeout: float = 120.0) -> None:
    """Wait until the running case in `case_tmp` has written progress.json; the sweep must live."""
    wait_until(parent, (case_tmp / "progress.json").exists,
               f"{case_tmp} wrote no progress.json in {timeout:g} s", timeout)
