"""Helpers of the tests that start sweeps as processes and watch them stop."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path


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


def wait_for_progress(parent: subprocess.Popen, case_tmp: Path, timeout: float = 120.0) -> None:
    """Wait until the running case in `case_tmp` has written progress.json; the sweep must live."""
    deadline = time.monotonic() + timeout
    while not (case_tmp / "progress.json").exists():
        assert parent.poll() is None, parent.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.02)
