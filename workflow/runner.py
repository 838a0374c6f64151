"""Run one case folder's ``in.lammps`` with the LAMMPS Python module, reporting progress.

``python -m workflow.runner CASE_DIR`` (or under ``mpiexec -n K``) executes
the input up to its final ``run N`` command, then runs the N steps in pieces
(``run M upto pre no post no``) so that rank 0 can write ``progress.json``
after each piece for the parent's progress bars. With ``pre no`` LAMMPS skips
the set-up between pieces, so the trajectory, walls_raw.csv and the dumps are
those of the single ``run N`` of ``.venv/bin/lmp -in in.lammps`` (a test
checks this). The piece size depends only on N, never on timing, so that all
ranks issue the same commands.

An adaptive input (``run.adaptive``: lammps_inputs/adaptive.lmp) ends by
time, not by steps: its ``run N`` is an upper bound, ``fix end_of_run`` halts
it on the first row at or after the duration, and the pieces go on until it
has (the same steps as ``lmp -in`` alone).

``python -m workflow.runner --serve FD OUT`` runs the case folders named on its
stdin one after another, each in a new LAMMPS instance, answering each on the
file descriptor FD (:func:`serve`; OUT, the sweep's folder, is its working folder
between cases): how a sweep runs its single-rank cases, without starting Python
and the LAMMPS library for each.

At the end rank 0 writes ``run.json``: wall seconds of the run and steps/s
(and ``max_penetration``, ``max_step_safety`` if the input measures them).
A LAMMPS error is printed to stderr and the exit status is 1.

Started by a sweep (``workflow.execute``, environment ``WORKFLOW_SWEEP`` =
``host:pid``), every rank ends itself when that process ends: a sweep stops
its cases through their process groups, but one killed outright (kill -9)
cannot, and an orphaned case would run on into a folder that the next sweep
deletes and computes again.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import select
import socket
import sys
import threading
import time
from pathlib import Path

from .files import write_json_atomic
from .lmp import make_lammps

PIECES = 200
MIN_PIECE = 500

_RUN_LINE = re.compile(r"^\s*run\s+(\d+)\s*$")

SWEEP_ENV = "WORKFLOW_SWEEP"
ORPHANED_STATUS = 3


def _orphaned(pid: int) -> None:
    print(f"error: the sweep that started this case (pid {pid}) has ended; the case stops "
          "with it", file=sys.stderr, flush=True)
    os._exit(ORPHANED_STATUS)


def watch_sweep(value: str | None) -> threading.Thread | None:
    """End this process when the sweep process ``host:pid`` ends (daemon thread).

    On another host (a sweep that hands cases to remote workers) the pid means
    nothing, so nothing is watched.
    """
    if not value:
        return None
    host, _, pid_text = value.rpartition(":")
    if host != socket.gethostname() or not pid_text.isdigit():
        return None
    pid = int(pid_text)
    try:
        fd = os.pidfd_open(pid)  # Linux >= 5.3: readable once the process has exited
    except ProcessLookupError:
        _orphaned(pid)
    except (AttributeError, OSError):
        fd = None

    def wait_for_exit():
        if fd is not None:
            select.select([fd], [], [])
        else:  # no pidfd: poll (a zombie counts as alive until reaped)
            while True:
                try:
                    os.kill(pid, 0)
                except ProcessLookupError:
                    break
                time.sleep(1.0)
        _orphaned(pid)

    thread = threading.Thread(target=wait_for_exit, name="watch-sweep", daemon=True)
    thread.start()
    return thread


def split_final_run(text: str) -> tuple[str, int]:
    """Split an input into everything before its last command, ``run N``, and N.

    Raises
    ------
    ValueError
        If the last command is not a plain ``run N``.
    """
    lines = text.splitlines()
    for i in range(len(lines) - 1, -1, -1):
        stripped = lines[i].split("#", 1)[0].strip()
        if not stripped:
            continue
        match = _RUN_LINE.match(stripped)
        if not match:
            raise ValueError(f"the last command of the input is not 'run N': {lines[i]!r}")
        return "\n".join(lines[:i]) + "\n", int(match.group(1))
    raise ValueError("the input has no commands")


def piece_ends(steps: int) -> list[int]:
    """Steps at which the pieces of a run of ``steps`` steps end (the last is ``steps``)."""
    size = max(MIN_PIECE, -(-steps // PIECES))
    ends = list(range(size, steps, size))
    return ends + [steps]


def run_case(folder: Path) -> dict:
    """Run ``folder/in.lammps`` in pieces; return the run's cost (rank 0 writes files).

    Returns
    -------
    dict
        ``steps``, ``wall_seconds`` (s, the run commands only),
        ``steps_per_second`` (1/s) and ``ranks``; ``max_penetration`` (length)
        if the input measures it (lammps_inputs/penetration*.lmp), ``max_step_safety``
        (-) if fix nve/subcycle integrates (lammps_inputs/integrate_subcycle.lmp).
    """
    os.chdir(folder)
    # what render derived (workflow.render.run_plan); the input's last command is its run
    plan = json.loads(Path("plan.json").read_text())
    setup, steps = split_final_run(Path("in.lammps").read_text())
    if steps != plan["steps"]:
        raise ValueError(f"in.lammps ends with run {steps}, plan.json says {plan['steps']}")
    lmp = make_lammps(["-log", "log.lammps"])
    try:
        rank = lmp.extract_setting("world_rank")
        ranks = lmp.extract_setting("world_size")
        lmp.commands_string(setup)
        adaptive = plan["adaptive"]
        start = time.perf_counter()
        if adaptive is None:
            ends = piece_ends(steps)
        else:
            # pieces of the fewest steps the run can take (duration / dt_max), until
            # fix end_of_run stops it; ``steps`` is only an upper bound
            size = piece_ends(max(1, round(adaptive["duration"] / adaptive["dt_max"])))[0]
            ends = (min(k * size, steps) for k in itertools.count(1))
        for n, end in enumerate(ends):
            pre = "" if n == 0 else " pre no"
            post = "" if end == steps else " post no"
            lmp.command(f"run {end} upto{pre}{post}")
            step = lmp.extract_global("ntimestep")
            if rank == 0:
                write_json_atomic(Path("progress.json"), {
                    "step": step, "steps": steps, "time": lmp.get_thermo("time"),
                    "wall": time.perf_counter() - start})
            if end == steps or (adaptive is not None and _halted(lmp, adaptive, step, end)):
                break
        wall = time.perf_counter() - start
        steps = lmp.extract_global("ntimestep")
        # end-of-run values the input defines (lammps_inputs/penetration*.lmp,
        # integrate_subcycle.lmp)
        measured = {name: lmp.extract_variable(name) for name in plan["end_variables"]}
    finally:
        lmp.close()
    result = {"steps": steps, "wall_seconds": wall,
              "steps_per_second": steps / wall if wall > 0 else None, "ranks": ranks}
    result.update({k: v for k, v in measured.items() if v is not None})
    if rank == 0:
        write_json_atomic(Path("run.json"), result)
    return result


def _halted(lmp, adaptive: dict, step: int, end: int) -> bool:
    """Did ``fix end_of_run`` stop the adaptive run? It ends a piece early, or on its last step."""
    row_every = adaptive["row_every"]
    return step < end or (step % row_every == 0 and lmp.extract_variable("time_left") <= 0)


def run_folder(folder: str) -> int:
    """Run one case folder; its error, if any, on stderr in one line. Returns the exit status."""
    try:
        run_case(Path(folder).resolve())
    except Exception as err:  # noqa: BLE001 (LAMMPS raises plain Exception)
        message = str(err).strip()
        print(message if message.startswith("ERROR") else f"error: {message}", file=sys.stderr,
              flush=True)
        return 1
    return 0


def serve(commands, replies) -> int:
    """Run the case folders named by ``commands`` (stdin), one a line, each answered on
    ``replies`` (a pipe of the sweep's) by its exit status, until ``commands`` ends; stop
    after the first case that fails.

    Each case writes its stderr to ``runner.err`` in its folder, as a process of its own
    would. One process runs many cases: the LAMMPS library and MPI are loaded once, and each
    case gets a new LAMMPS instance, so its files are those of a process of its own (a test
    checks this). After a failure the process ends, so that what a failed LAMMPS instance
    leaves behind never meets another case.
    """
    stderr_fd = os.dup(2)
    cwd = os.getcwd()
    for line in commands:
        folder = line.rstrip("\n")
        if not folder:
            continue
        err = os.open(os.path.join(folder, "runner.err"), os.O_WRONLY | os.O_CREAT | os.O_TRUNC,
                      0o644)
        sys.stderr.flush()
        os.dup2(err, 2)
        os.close(err)
        try:
            status = run_folder(folder)
        finally:
            sys.stderr.flush()
            os.dup2(stderr_fd, 2)
            os.chdir(cwd)
        replies.write(f"{status}\n")
        replies.flush()
        if status != 0:
            return status
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) == 3 and argv[0] == "--serve" and argv[1].isdigit():
        watch_sweep(os.environ.get(SWEEP_ENV))
        os.chdir(argv[2])
        with os.fdopen(int(argv[1]), "w") as replies:
            return serve(sys.stdin, replies)
    if len(argv) != 1 or argv[0].startswith("-"):
        print("usage: python -m workflow.runner CASE_DIR | --serve FD OUT", file=sys.stderr)
        return 2
    watch_sweep(os.environ.get(SWEEP_ENV))
    return run_folder(argv[0])


if __name__ == "__main__":
    sys.exit(main())
