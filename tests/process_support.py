"""Helpers of the tests that start sweeps as processes and watch them stop."""

from __future__ import annotations

import os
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


def default_sigint() -> None:
    """For ``subprocess.Popen(preexec_fn=...)``: the child takes Ctrl-C as a terminal's
    process would, even when the tests run with SIGINT ignored (a background job of a
    non-interactive shell inherits it ignored, and Python then never raises
    KeyboardInterrupt)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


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


def descendants(pid: int) -> list[int]:
    """``pid`` and every process below it (Linux /proc: each process's parent in its stat)."""
    parents = {}
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                stat = (proc / "stat").read_text()
            except OSError:
                continue
            parents[int(proc.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, todo = [], [pid]
    while todo:
        p = todo.pop()
        found.append(p)
        todo += [child for child, parent in parents.items() if parent == p]
    return found


def _address(hex_address: str) -> tuple[str, int]:
    """(ip, port) of a /proc/net/tcp or tcp6 address: the IP's 32-bit words in host order."""
    import ipaddress

    ip, port = hex_address.split(":")
    raw = b"".join(int(ip[i:i + 8], 16).to_bytes(4, "little") for i in range(0, len(ip), 8))
    return str(ipaddress.ip_address(raw)), int(port, 16)


def listening_sockets(pids: list[int]) -> set[tuple[str, int]]:
    """The (ip, port) where the processes ``pids`` listen for TCP connections, read from the
    system: their socket inodes (/proc/PID/fd) in /proc/net/tcp and tcp6 (state 0A, LISTEN).
    An IPv4 address that listens on every interface is "0.0.0.0", IPv6 "::"."""
    inodes = set()
    for pid in pids:
        try:
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                try:
                    target = os.readlink(fd)
                except OSError:
                    continue
                if target.startswith("socket:["):
                    inodes.add(target[len("socket:["):-1])
        except OSError:  # ended meanwhile
            pass
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:
                found.add(_address(fields[1]))
    return found
