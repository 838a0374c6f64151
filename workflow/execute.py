"""Run the cases of a scene in parallel, one LAMMPS per child process, cached and resumable.

Each case runs in ``OUT/.tmp-<case_id>/`` as ``python -m workflow.runner``
(under ``mpiexec -n K`` with ``--ranks K``). When the child ends, the parent
derives ``walls.csv`` and writes ``summary.json`` (completed, or failed with
the log tail) there, then renames the folder to ``OUT/<case_id>/``: a case
folder exists only once it is complete, so an interrupted case is rerun and
never mistaken for finished. A case whose ``summary.json`` is completed with
the same ``code_version`` is skipped. ``OUT/summary.csv`` is rebuilt from the
case folders at the end.

What goes wrong is kept out of the results (doc/guarantees.md): OUT that
cannot be written, is in use by another sweep, or has too little space for
even the smallest output of the cases to run is an :class:`OutError` before
any case starts; a case whose files cannot be written is failed, never half
written; a sweep killed outright (kill -9) takes its cases with it
(``workflow.runner`` watches the sweep's process), so the next run of the same
command computes exactly the cases that have no folder yet.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import socket
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from . import files, results
from .render import Rendered, prepare
from .runner import SWEEP_ENV
from .schema import Case, SceneError

POLL_SECONDS = 0.2
STOP_GRACE_SECONDS = 5.0


class OutError(SceneError):
    """OUT cannot take the sweep: not writable, in use by another sweep, or too small."""


def _or_nan(x):
    return math.nan if x is None else x


def mpiexec() -> Path:
    """The venv's ``mpiexec`` (the mpich wheel's, matching the LAMMPS wheel)."""
    return Path(sys.prefix) / "bin" / "mpiexec"


def child_command(folder: Path, ranks: int) -> list[str]:
    """The command that runs one case folder."""
    cmd = [sys.executable, "-m", "workflow.runner", str(folder.resolve())]
    if ranks > 1:
        cmd = [str(mpiexec()), "-n", str(ranks)] + cmd
    return cmd


def cached(out: Path, rendered: Rendered) -> bool:
    """True if ``out/<case_id>/summary.json`` is completed with the same cache key (the same
    code version, rendered input and data file)."""
    path = out / rendered.case.case_id / "summary.json"
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return False
    return data.get("status") == "completed" and data.get("cache_key") == rendered.cache_key


@dataclass
class _Running:
    rendered: Rendered
    folder: Path
    proc: subprocess.Popen
    stderr_path: Path
    started: float
    bar: tqdm | None = None
    shown: int = 0
    slot: int = 0


@dataclass
class Report:
    """What a sweep did: case ids by outcome."""

    cached: list[str] = field(default_factory=list)
    completed: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    interrupted: bool = False
    summary_error: str | None = None  # summary.csv could not be written

    @property
    def exit_status(self) -> int:
        if self.interrupted:
            return 130
        return 1 if self.failed or self.summary_error else 0


def open_out(out: Path) -> int:
    """Create ``out`` if needed, check that it takes files, and lock it for this sweep.

    Returns
    -------
    int
        A descriptor of ``out`` holding an exclusive ``flock``; it ends with
        the process (also on kill -9), so a killed sweep never blocks the next.

    Raises
    ------
    OutError
        If ``out`` is not a writable folder, or another sweep holds its lock
        (two sweeps would delete each other's running cases).
    """
    probe = out / f".probe-{os.getpid()}"
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe.write_text("can OUT take files?\n")
        probe.unlink()
    except OSError as err:
        with contextlib.suppress(OSError):
            probe.unlink()
        reason = err.strerror or str(err)
        raise OutError(f"--out {out}: cannot write there ({reason}): allowed a folder this "
                       "user can write, with free space") from None
    fd = os.open(out, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise OutError(f"--out {out}: another sweep is writing there: allowed one sweep per "
                       "OUT at a time (wait for it, or give another --out)") from None
    except OSError:
        pass  # a file system without flock (some NFS): no lock, as before
    return fd


def min_bytes(rendered: Rendered) -> int:
    """A lower bound on the bytes a case writes: its inputs, walls data and dumps.

    Every value in walls_raw.csv, walls.csv and the dump takes at least one
    character and a separator; the real files are about ten times larger.
    """
    d = rendered.derived
    rows = d.steps // d.wall_every + 1
    columns = 2 + 3 * len(d.walls) + rendered.case.scene.box.dimension + 5
    total = len(rendered.input_text) + len(rendered.data_text) + 2 * 2 * rows * columns
    if d.dump_every is not None:
        frames = (d.dump_last - d.dump_first) // d.dump_every + 1
        total += frames * d.N * 2 * 9  # id type x y z vx vy vz contacts
    return total


def _check_space(out: Path, pending: list[Rendered]) -> None:
    need = sum(min_bytes(r) for r in pending)
    free = shutil.disk_usage(out).free
    if need > free:
        raise OutError(f"--out {out}: the {len(pending)} cases to run write at least "
                       f"{need / 1e6:.3g} MB, the file system has {free / 1e6:.3g} MB free: "
                       "allowed a folder with the space (or fewer, shorter cases)")


def _recover(out: Path) -> None:
    """Tidy what a sweep killed between the two renames of :func:`_finalize` left.

    A ``.tmp-<id>`` with a ``summary.json`` is complete (it is written last):
    it is moved into place, not computed again; ``.old-<id>`` folders were
    already replaced.
    """
    for tmp in out.glob(".tmp-*"):
        final = out / tmp.name.removeprefix(".tmp-")
        if (tmp / "summary.json").is_file() and not final.exists():
            os.replace(tmp, final)
    for old in out.glob(".old-*"):
        shutil.rmtree(old, ignore_errors=True)


def _finalize(out: Path, folder: Path, case_id: str) -> None:
    """Move a finished ``.tmp-<id>`` folder to ``<id>``, replacing an old one."""
    final = out / case_id
    trash = None
    if final.exists():
        trash = out / f".old-{case_id}-{os.getpid()}"
        os.replace(final, trash)
    os.replace(folder, final)
    if trash is not None:
        shutil.rmtree(trash, ignore_errors=True)


def _error_line(stderr_path: Path, returncode: int) -> str:
    text = stderr_path.read_text(errors="replace") if stderr_path.exists() else ""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    errors = [ln for ln in lines if "ERROR" in ln or ln.startswith("error:")]
    if errors:
        return errors[-1]
    if lines:
        return lines[-1]
    # on a full disk runner.err may stay empty while LAMMPS's log took its ERROR line
    logged = [ln.strip() for ln in results.log_tail(stderr_path.parent).splitlines()
              if ln.lstrip().startswith("ERROR")]
    if logged:
        return logged[-1]
    return f"the case's process ended with status {returncode}"


def _stop(proc: subprocess.Popen) -> None:
    """Stop a child and what it started (its own process group), by its id."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        proc.wait(timeout=STOP_GRACE_SECONDS)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


def run_cases(cases: list[Case], out: Path, jobs: int, ranks: int = 1,
              bars: bool | None = None, log=None) -> Report:
    """Run ``cases`` into ``out``, at most ``jobs`` at a time, each on ``ranks`` MPI ranks.

    Parameters
    ----------
    bars
        Progress bars (default: if stderr is a terminal); otherwise one line
        per finished case.
    log
        Where lines go (default: ``tqdm.write`` to stderr).

    Raises
    ------
    OutError
        Before any case starts, if ``out`` cannot take the sweep (:func:`open_out`,
        :func:`min_bytes`).
    """
    lock = open_out(out)
    try:
        return _run_cases(cases, out, jobs, ranks, bars, log)
    finally:
        os.close(lock)


def _run_cases(cases: list[Case], out: Path, jobs: int, ranks: int, bars: bool | None,
               log) -> Report:
    _recover(out)
    if bars is None:
        bars = sys.stderr.isatty()
    say = log or (lambda text: tqdm.write(text, file=sys.stderr))
    report = Report()
    pending: list[Rendered] = []
    for case in cases:
        rendered = prepare(case)
        if cached(out, rendered):
            report.cached.append(case.case_id)
        else:
            pending.append(rendered)
    _check_space(out, pending)
    say(f"{len(cases)} cases: {len(report.cached)} cached, {len(pending)} to run "
        f"({jobs} at a time, {ranks} rank{'s' if ranks > 1 else ''} each) -> {out}")

    sweep_bar = tqdm(total=len(cases), initial=len(report.cached), desc="cases", unit="case",
                     position=0, disable=not bars, file=sys.stderr, dynamic_ncols=True)
    running: list[_Running] = []
    free_slots = list(range(1, jobs + 1))
    # the cases watch this process: if it is killed outright, they stop too
    env = dict(os.environ, OMP_NUM_THREADS="1",
               **{SWEEP_ENV: f"{socket.gethostname()}:{os.getpid()}"})
    try:
        while pending or running:
            while pending and len(running) < jobs:
                rendered = pending.pop(0)
                folder = out / f".tmp-{rendered.case.case_id}"
                shutil.rmtree(folder, ignore_errors=True)
                stderr_path = folder / "runner.err"
                try:
                    rendered.write(folder)
                    with stderr_path.open("w") as err:
                        proc = subprocess.Popen(child_command(folder, ranks),
                                                cwd=folder.resolve(), stdout=subprocess.DEVNULL,
                                                stderr=err, env=env, start_new_session=True)
                except OSError as exc:  # a full disk: this case fails, the others go on
                    _unstarted(out, rendered, folder, exc, report, say)
                    sweep_bar.update(1)
                    continue
                slot = free_slots.pop(0)
                bar = None
                if bars:
                    bar = tqdm(total=rendered.derived.steps, desc=rendered.case.case_id,
                               unit="step", unit_scale=True, position=slot, leave=False,
                               file=sys.stderr, dynamic_ncols=True)
                running.append(_Running(rendered, folder, proc, stderr_path, time.time(),
                                        bar=bar, slot=slot))
            time.sleep(POLL_SECONDS)
            for job in list(running):
                _update_bar(job)
                if job.proc.poll() is None:
                    continue
                running.remove(job)
                free_slots.append(job.slot)
                free_slots.sort()
                if job.bar is not None:
                    job.bar.close()
                _conclude(out, job, report, say)
                sweep_bar.update(1)
    except KeyboardInterrupt:
        report.interrupted = True
        for job in running:
            _stop(job.proc)
        for job in running:
            if job.bar is not None:
                job.bar.close()
            shutil.rmtree(job.folder, ignore_errors=True)
        say(f"interrupted: {len(running)} running and {len(pending)} waiting cases not run; "
            "run the same command again to compute only the missing cases")
    finally:
        sweep_bar.close()
        write_summary(out, report, say)
    return report


def write_summary(out: Path, report: Report, say) -> None:
    """Rebuild ``out/summary.csv``; if it cannot be written, none stays and the report says so."""
    try:
        results.write_summary_csv(out)
    except OSError as exc:
        # a stale table would disagree with the case folders: none is better
        for name in ("summary.csv.tmp", "summary.csv"):
            with contextlib.suppress(OSError):
                (out / name).unlink()
        report.summary_error = (f"cannot write {out / 'summary.csv'} "
                                f"({exc.strerror or exc}); the case folders hold the "
                                "results: run the same command again to rebuild it")
        say(f"ERROR: {report.summary_error}")


def _update_bar(job: _Running) -> None:
    if job.bar is None:
        return
    try:
        progress = json.loads((job.folder / "progress.json").read_text())
    except (OSError, json.JSONDecodeError):
        return
    step = int(progress["step"])
    if step > job.shown:
        duration = job.rendered.case.scene.run.duration
        job.bar.set_postfix_str(f"t={progress['time']:.4g}/{duration:g}", refresh=False)
        job.bar.update(step - job.shown)
        job.shown = step


def _conclude(out: Path, job: _Running, report: Report, say) -> None:
    """Conclude a finished child of the local executor and report it."""
    summary, message = conclude_case(out, job.rendered, job.folder, job.proc.returncode,
                                     job.stderr_path)
    outcome = report.failed if summary["status"] == "failed" else report.completed
    outcome.append(job.rendered.case.case_id)
    say(message)


def conclude_case(out: Path, rendered: Rendered, folder: Path, returncode: int,
                  stderr_path: Path) -> tuple[dict, str]:
    """Write a finished case's summary.json (completed or failed) and move it into place.

    Shared by the local and the Dask executor (:mod:`workflow.dask_executor`),
    so that both leave the same case folder and say the same line about it.

    Returns
    -------
    (dict, str)
        The summary written, and the line(s) to report (``done ...`` or
        ``FAILED ...`` with the log tail).
    """
    case_id = rendered.case.case_id
    summary = None
    error = None
    if returncode == 0:
        try:
            run_info = json.loads((folder / "run.json").read_text())
            summary = results.summarize(folder, rendered, run_info)
        except (OSError, ValueError, KeyError) as err:
            error = f"post-processing failed: {err}"
    else:
        error = _error_line(stderr_path, returncode)
    if summary is None:
        tail = results.log_tail(folder)
        summary = results.failed_summary(rendered.case, rendered, error, tail)
        message = (f"FAILED {case_id}: {error}\n  last lines of {out / case_id / 'log.lammps'}:\n"
                   + "\n".join("    " + ln for ln in tail.splitlines()[-10:]))
    else:
        message = (f"done {case_id}: {rendered.derived.steps} steps in "
                   f"{summary['wall_seconds']:.1f} s ({summary['steps_per_second']:.3g} steps/s), "
                   f"momentum residual {_or_nan(summary['momentum_residual']):.1e}")
    try:
        for name in ("progress.json", "run.json", "runner.err"):
            path = folder / name
            if name == "runner.err" and summary["status"] == "failed":
                continue
            path.unlink(missing_ok=True)
        files.write_json_atomic(folder / "summary.json", summary)
        _finalize(out, folder, case_id)
    except OSError as exc:  # a full disk: no half-written folder may stand as a result
        shutil.rmtree(folder, ignore_errors=True)
        error = (f"cannot write its results in {out} ({exc.strerror or exc}); nothing of it "
                 "was kept")
        summary = results.failed_summary(rendered.case, rendered, error, "")
        message = f"FAILED {case_id}: {error}"
    return summary, message


def _unstarted(out: Path, rendered: Rendered, folder: Path, exc: OSError, report: Report,
               say) -> None:
    """A case whose folder could not be written: failed, with a summary if one fits."""
    case_id = rendered.case.case_id
    error = f"cannot write the case's files in {out}: {exc.strerror or exc}"
    report.failed.append(case_id)
    say(f"FAILED {case_id}: {error}")
    try:
        files.write_json_atomic(folder / "summary.json",
                           results.failed_summary(rendered.case, rendered, error, ""))
        _finalize(out, folder, case_id)
    except OSError:
        shutil.rmtree(folder, ignore_errors=True)
