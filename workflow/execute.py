"""The sweep: the cases of a scene run cached and resumable, by one driver and a backend.

:func:`run_sweep` is the one driver of every sweep: it checks and locks OUT,
tells the cached cases from those to run, starts each case on a backend,
shows the progress bars, says a line per finished case (``done ...`` or
``FAILED ...`` with the log tail), stops the running cases on an interrupt,
and rebuilds ``OUT/summary.csv`` from the case folders. A backend only starts
a case and reports its outcome: :class:`LocalBackend` (here: child processes
of this one, :func:`run_cases`) or :class:`workflow.dask_executor.DaskBackend`
(dask.distributed tasks, :func:`workflow.dask_executor.run_cases_dask`).

Each case runs in ``OUT/.tmp-<case_id>/`` as ``python -m workflow.runner``
(under ``mpiexec -n K`` with ``--ranks K``). When the child ends,
:func:`conclude_case` derives ``walls.csv`` and writes ``summary.json``
(completed, or failed with the log tail) there, then renames the folder to
``OUT/<case_id>/``: a case folder exists only once it is complete, so an
interrupted case is rerun and never mistaken for finished. A case whose
``summary.json`` is completed with the same ``cache_key`` is skipped.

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
import re
import select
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

#: how often the driver looks at its running cases (s); a local case that ends is seen at
#: once (LocalBackend.wait)
POLL_SECONDS = 0.2
#: how long a stopped child has to end before it is killed (s)
STOP_GRACE_SECONDS = 5.0


class OutError(SceneError):
    """OUT cannot take the sweep: not writable, in use by another sweep, or too small."""


def _or_nan(x):
    return math.nan if x is None else x


@dataclass
class Report:
    """What a sweep did: case ids by outcome."""

    total: int = 0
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

    def print_summary(self, out: Path) -> None:
        """The sweep's last lines: counts and where the results are (stdout), what failed
        (stderr)."""
        done = len(self.completed) + len(self.cached)
        print(f"{done} of {self.total} cases completed ({len(self.cached)} cached, "
              f"{len(self.completed)} run), {len(self.failed)} failed"
              + (", interrupted" if self.interrupted else ""))
        print(f"results: {out}/<case_id>/ and {out / 'summary.csv'}")
        if self.failed:
            print("failed: " + ", ".join(self.failed), file=sys.stderr)
        if self.summary_error:
            print(f"error: {self.summary_error}", file=sys.stderr)


@dataclass
class Outcome:
    """How a case a backend started ended.

    ``status``: ``"completed"`` or ``"failed"`` (its folder is in place, ``message``
    is its line), ``"interrupted"`` (stopped, nothing kept), or ``"not run"``
    (``error`` says why; the driver writes its failed summary).
    """

    status: str
    message: str = ""
    error: str = ""


# ---------------------------------------------------------------------------
# OUT and the case folders


def tmp_folder(out: Path, case_id: str) -> Path:
    """Where a case runs until it is complete."""
    return out / f".tmp-{case_id}"


def cached(out: Path, rendered: Rendered) -> bool:
    """True if ``out/<case_id>/summary.json`` is completed with the same cache key (the same
    code version, rendered input and data file)."""
    path = out / rendered.case.case_id / "summary.json"
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return False
    return data.get("status") == "completed" and data.get("cache_key") == rendered.cache_key


def _mark_protocol(out: Path, case) -> None:
    """A cached case now belongs to this sweep's protocol too: its summary.json says so
    (the numbers are the same, the protocol is not part of the cache key)."""
    path = out / case.case_id / "summary.json"
    data = json.loads(path.read_text())
    if data.get("protocol") != case.protocol:
        data["protocol"] = case.protocol
        files.write_json_atomic(path, data)


#: the settings a case's folder records (summary.json, :func:`workflow.results.parameters`)
#: that one OUT holds one value of: another value is another scene, never mixed into it
SCENE_SETTINGS = ("scene", "preset", "dimension", "L", "N", "grid", "r", "m", "v0", "dt",
                  "duration", "K", "delta_max", "vicinity", "walls", "wall_interval", "dumps",
                  "integrator", "substeps", "adaptive", "start", "jitter", "seeding")
#: what tells the cases of one scene apart (with any other swept key)
CASE_SETTINGS = ("C_E", "C_I", "seed")
#: where a completed case replaced by a rerun of other code is kept: replaced/<code_version>/
REPLACED = "replaced"


def _shown(key: str, value) -> str:
    text = json.dumps(value, sort_keys=True) if not isinstance(value, str) else value
    return f"{key} = {text}"


def completed_records(out: Path) -> dict[str, dict]:
    """The ``summary.json`` of every completed case folder of ``out``, by case id."""
    return {name: data for name, data in results.case_records(out).items()
            if data.get("status") == "completed"}


def check_out_holds(out: Path, rendered_cases: list[Rendered]) -> list[tuple[Rendered, str]]:
    """Refuse a sweep that would mix another scene into ``out``, or replace a completed case
    of other settings; the cases that replace a completed case of the same settings, each
    with the ``code_version`` of the case it replaces.

    An OUT holds one scene: every key of :data:`SCENE_SETTINGS` that has a single value
    over the completed cases of ``out`` and a single value over this sweep must have the
    same one (scene name and preset: this sweep's must be among the folder's), and a
    completed case folder of the same id must have the same settings and
    :data:`CASE_SETTINGS`. Only the code (``code_version``) or the rendered outputs may
    differ; such a case is computed again and the folder it replaces is kept in
    ``out/replaced/<its code_version>/`` (:func:`_finalize`).

    Raises
    ------
    OutError
        One line naming what ``out`` holds, what this sweep has and what to do.
    """
    records = completed_records(out)
    if not records:
        return []
    new = {r.case.case_id: results.parameters(r.case, r) for r in rendered_cases}
    held = next(iter(records.values()))
    what = (f"--out {out} holds the scene {held.get('scene')!r} (preset {held.get('preset')}, "
            f"{len(records)} completed case{'s' if len(records) != 1 else ''})")
    todo = "allowed one scene and its settings per OUT: give another --out, or move " \
           f"{out} away first"
    for key in SCENE_SETTINGS:
        theirs = {json.dumps(r.get(key), sort_keys=True) for r in records.values()}
        ours = {json.dumps(p.get(key), sort_keys=True) for p in new.values()}
        if key in ("scene", "preset"):
            if ours <= theirs:
                continue
        elif len(theirs) != 1 or len(ours) != 1 or ours == theirs:
            continue
        mine = next(p[key] for p in new.values()
                    if json.dumps(p.get(key), sort_keys=True) not in theirs)
        other = next(iter(records.values())).get(key)
        held_by = "" if key in ("scene", "preset") else f" with {_shown(key, other)}"
        raise OutError(f"{what}{held_by}; this sweep has {_shown(key, mine)}: {todo}")
    replacing = []
    for rendered in rendered_cases:
        case_id = rendered.case.case_id
        old = records.get(case_id)
        if old is None or old.get("cache_key") == rendered.cache_key:
            continue
        mine = new[case_id]
        for key in SCENE_SETTINGS + CASE_SETTINGS:
            if json.dumps(old.get(key), sort_keys=True) != json.dumps(mine.get(key),
                                                                        sort_keys=True):
                raise OutError(f"{what}: its case {case_id} has {_shown(key, old.get(key))}, "
                               f"this sweep's has {_shown(key, mine.get(key))}: {todo}")
        replacing.append((rendered, str(old.get("code_version"))))
    return replacing


def _say_replacing(out: Path, replacing: list[tuple[Rendered, str]], say) -> None:
    """The line of a sweep that computes completed cases again (other code or outputs);
    ``replacing`` as :func:`check_out_holds` gives it."""
    if not replacing:
        return
    versions = sorted({version for _, version in replacing})
    ours = replacing[0][0].code_version
    why = ("made by other code (code_version " + ", ".join(versions) + f"; this one is {ours})"
           if ours not in versions else "rendered with other outputs")
    say(f"{len(replacing)} completed case{'s' if len(replacing) != 1 else ''} {why}: computed "
        f"again; the folders they replace are kept in {out / REPLACED}/<code_version>/")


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
    if d.video_frames is not None:
        total += d.video_frames * d.N * 2 * 5  # video.lammpstrj: id type x y contacts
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


def _keep_aside(out: Path, final: Path, cache_key: str | None = None) -> Path | None:
    """Where a completed case folder that a rerun replaces is kept
    (``out/replaced/<code_version>/<case_id>``), or None if ``final`` is no completed case,
    or one of the same ``cache_key`` (the same case by the same code, computed twice: a
    Dask task run again after its worker left, while the first run finished)."""
    try:
        data = json.loads((final / "summary.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if not isinstance(data, dict) or data.get("status") != "completed":
        return None
    if cache_key is not None and data.get("cache_key") == cache_key:
        return None
    version = str(data.get("code_version") or "unknown")
    if not _FOLDER_PART.fullmatch(version):
        version = "unknown"
    place = out / REPLACED / version
    place.mkdir(parents=True, exist_ok=True)
    target, n = place / final.name, 1
    while target.exists():
        n += 1
        target = place / f"{final.name}-{n}"
    return target


_FOLDER_PART = re.compile(r"[A-Za-z0-9_+-][A-Za-z0-9._+-]{0,99}")


def _finalize(out: Path, folder: Path, case_id: str, completed_key: str | None = None) -> None:
    """Move a finished ``.tmp-<id>`` folder to ``<id>``; a completed case it replaces is kept
    in ``replaced/<code_version>/``, a failed one removed, and so is a completed one of the
    same cache key when ``folder`` is completed too (``completed_key``: its cache key)."""
    final = out / case_id
    trash = None
    if final.exists():
        kept = _keep_aside(out, final, completed_key)
        if kept is not None:
            os.replace(final, kept)
        else:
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


def unwritable(out: Path, exc: OSError) -> str:
    """The error of a case whose files could not be written (a full disk)."""
    return f"cannot write the case's files in {out}: {exc.strerror or exc}"


def conclude_case(out: Path, rendered: Rendered, folder: Path, returncode: int,
                  stderr_path: Path) -> tuple[dict, str]:
    """Write a finished case's summary.json (completed or failed) and move it into place.

    Called where the case's child ran: by :class:`LocalBackend` here, by the Dask
    task on its worker (:mod:`workflow.dask_executor`), so that both leave the
    same case folder and say the same line about it.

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
        _finalize(out, folder, case_id, summary.get("cache_key")
                  if summary["status"] == "completed" else None)
    except OSError as exc:  # a full disk: no half-written folder may stand as a result
        shutil.rmtree(folder, ignore_errors=True)
        error = (f"cannot write its results in {out} ({exc.strerror or exc}); nothing of it "
                 "was kept")
        summary = results.failed_summary(rendered.case, rendered, error, "")
        message = f"FAILED {case_id}: {error}"
    return summary, message


def _fail_unrun(out: Path, rendered: Rendered, error: str, keep: bool) -> str:
    """A case that never ran: failed, with a summary if one fits. ``keep``: what of its
    folder was written stays (a full disk: the files cut short), else the folder starts
    empty. Returns its ``FAILED`` line."""
    case_id = rendered.case.case_id
    folder = tmp_folder(out, case_id)
    try:
        if not keep:
            shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True, exist_ok=True)
        files.write_json_atomic(folder / "summary.json",
                                results.failed_summary(rendered.case, rendered, error, ""))
        _finalize(out, folder, case_id)
    except OSError:  # a full disk: no summary, the case is still reported failed
        shutil.rmtree(folder, ignore_errors=True)
    return f"FAILED {case_id}: {error}"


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


# ---------------------------------------------------------------------------
# the driver


class Backend:
    """What runs the cases of a sweep: it starts a case and reports how it ended.

    Subclasses define :meth:`start`, :meth:`outcome` and :meth:`describe`; the
    others do nothing by default.
    """

    #: cases at a time; None: all are handed over at once and the backend queues them
    slots: int | None = None

    @contextlib.contextmanager
    def connect(self, work: bool):
        """Around the whole sweep, before OUT is touched; ``work``: some case is not cached."""
        yield

    def describe(self) -> str | None:
        """What runs the cases, for the sweep's first line (None: nothing can run them)."""
        raise NotImplementedError

    @contextlib.contextmanager
    def session(self, out: Path):
        """Around the runs of the cases to run, with OUT locked."""
        yield

    def start(self, out: Path, rendered: Rendered):
        """Start one case in :func:`tmp_folder` (empty); returns a handle.

        Raises OSError if the case's files cannot be written (it is then failed).
        """
        raise NotImplementedError

    def outcome(self, handle) -> Outcome | None:
        """How the case ended, or None while it runs."""
        raise NotImplementedError

    def wait(self, handles: list, timeout: float) -> None:
        """Return once a case of ``handles`` may have ended, or after ``timeout`` s."""
        time.sleep(timeout)

    def ended(self, handle) -> bool:
        """Whether the case has ended, cheaply (:meth:`outcome` then says how). A backend
        with ``slots`` defines it: the driver starts the next case when it says so."""
        return True

    def stop(self, handles: list) -> dict:
        """Stop the cases of ``handles`` (an interrupt); returns the outcomes of those that
        ended completed or failed meanwhile, by handle."""
        return {}


class _Bars:
    """The sweep's progress bar and one per running case (from its ``progress.json``)."""

    def __init__(self, on: bool, total: int, done: int):
        self.on = on
        self.sweep = tqdm(total=total, initial=done, desc="cases", unit="case", position=0,
                          disable=not on, file=sys.stderr, dynamic_ncols=True)
        self.cases: dict[str, tqdm] = {}
        self.lines: dict[str, int] = {}  # case id -> line of its bar

    def update(self, out: Path, rendered: Rendered) -> None:
        if not self.on:
            return
        case_id = rendered.case.case_id
        try:
            progress = json.loads((tmp_folder(out, case_id) / "progress.json").read_text())
        except (OSError, json.JSONDecodeError):
            return
        bar = self.cases.get(case_id)
        if bar is None:
            taken = set(self.lines.values())
            slot = self.lines[case_id] = next(p for p in range(1, len(taken) + 2)
                                              if p not in taken)
            bar = self.cases[case_id] = tqdm(
                total=rendered.derived.steps, desc=case_id, unit="step", unit_scale=True,
                position=slot, leave=False, file=sys.stderr, dynamic_ncols=True)
        step = int(progress["step"])
        if step > bar.n:
            duration = rendered.case.scene.run.duration
            bar.set_postfix_str(f"t={progress['time']:.4g}/{duration:g}", refresh=False)
            bar.update(step - bar.n)

    def finished(self, rendered: Rendered | None = None) -> None:
        if rendered is not None:
            bar = self.cases.pop(rendered.case.case_id, None)
            self.lines.pop(rendered.case.case_id, None)
            if bar is not None:
                bar.close()
        self.sweep.update(1)

    def close(self) -> None:
        for bar in self.cases.values():
            bar.close()
        self.cases.clear()
        self.lines.clear()
        self.sweep.close()


def run_sweep(cases: list[Case], out: Path, backend: Backend, bars: bool | None = None,
              log=None) -> Report:
    """Run ``cases`` into ``out`` on ``backend``: the one driver of every sweep.

    Parameters
    ----------
    bars
        Progress bars (default: if stderr is a terminal): the sweep, and each
        running case from its ``progress.json``; otherwise one line per case.
    log
        Where lines go (default: ``tqdm.write`` to stderr).

    Returns
    -------
    Report
        Exit status 0, 1 (a case failed, or summary.csv could not be written), 130
        (interrupted).

    Raises
    ------
    OutError
        Before any case starts, if ``out`` cannot take the sweep (:func:`open_out`,
        :func:`min_bytes`); what the backend raises when it cannot run (its
        :meth:`Backend.connect`), before OUT is touched.
    """
    if bars is None:
        bars = sys.stderr.isatty()
    say = log or (lambda text: tqdm.write(text, file=sys.stderr))
    rendered_cases = [prepare(case) for case in cases]
    # a first look, before anything is written: does OUT hold another scene? is there
    # work for the backend?
    check_out_holds(out, rendered_cases)
    work = any(not cached(out, r) for r in rendered_cases)
    with backend.connect(work):
        lock = open_out(out)
        try:
            return _sweep(rendered_cases, out, backend, bars, say)
        finally:
            os.close(lock)


def _sweep(rendered_cases: list[Rendered], out: Path, backend: Backend, bars: bool,
           say) -> Report:
    _recover(out)
    # again under the lock: what OUT holds now
    _say_replacing(out, check_out_holds(out, rendered_cases), say)
    report = Report(total=len(rendered_cases))
    pending: list[Rendered] = []
    for rendered in rendered_cases:
        if cached(out, rendered):
            report.cached.append(rendered.case.case_id)
            _mark_protocol(out, rendered.case)
        else:
            pending.append(rendered)
    _check_space(out, pending)
    how = backend.describe()
    say(f"{report.total} cases: {len(report.cached)} cached, {len(pending)} to run"
        + (f" ({how})" if how else "") + f" -> {out}")
    try:
        if pending:
            with backend.session(out):
                _run(pending, out, backend, _Bars(bars, report.total, len(report.cached)),
                     report, say)
    finally:
        write_summary(out, report, say)
    return report


def _run(waiting: list[Rendered], out: Path, backend: Backend, bars: _Bars, report: Report,
         say) -> None:
    running: dict = {}  # handle -> Rendered
    ended: list = []  # (handle, Rendered) ended, not yet recorded

    def fill():
        while waiting and (backend.slots is None or len(running) < backend.slots):
            rendered = waiting.pop(0)
            shutil.rmtree(tmp_folder(out, rendered.case.case_id), ignore_errors=True)
            try:
                running[backend.start(out, rendered)] = rendered
            except OSError as exc:  # a full disk: this case fails, the others go on
                _record(out, rendered, Outcome("not run", error=unwritable(out, exc)),
                        report, say, keep=True)
                bars.finished()

    def record_ended():
        while ended:
            handle, rendered = ended[0]
            outcome = backend.outcome(handle)
            ended.pop(0)
            if outcome is None:  # not ended after all
                running[handle] = rendered
                continue
            bars.finished(rendered)
            _record(out, rendered, outcome, report, say)

    try:
        while waiting or running:
            fill()
            backend.wait(list(running), POLL_SECONDS)
            for handle, rendered in list(running.items()):
                bars.update(out, rendered)
                if backend.ended(handle):
                    ended.append((handle, running.pop(handle)))
            # the next cases start before the ended ones are concluded (a local case's
            # walls.csv and summary.json are written by this process meanwhile)
            fill()
            record_ended()
    except KeyboardInterrupt:
        report.interrupted = True
        stopped_handles = list(running)
        ended_now = backend.stop(stopped_handles)
        try:
            record_ended()  # those that had ended are complete: kept
        except KeyboardInterrupt:
            pass
        stopped = 0
        for handle, rendered in running.items():
            if handle in ended_now:  # it ended meanwhile
                _record(out, rendered, ended_now[handle], report, say)
                continue
            stopped += 1
            shutil.rmtree(tmp_folder(out, rendered.case.case_id), ignore_errors=True)
        what = (f"{stopped} running or waiting" if backend.slots is None else
                f"{stopped} running and {len(waiting)} waiting")
        say(f"interrupted: {what} cases not run; run the same command again to compute "
            "only the missing cases")
    finally:
        bars.close()


def _record(out: Path, rendered: Rendered, outcome: Outcome, report: Report, say,
            keep: bool = False) -> None:
    """Count a case's outcome in the report and say its line."""
    case_id = rendered.case.case_id
    if outcome.status == "completed":
        report.completed.append(case_id)
        say(outcome.message)
    elif outcome.status == "failed":
        report.failed.append(case_id)
        say(outcome.message)
    elif outcome.status == "interrupted":
        # stopped by a sweep that was interrupted: nothing written, rerun next time
        shutil.rmtree(tmp_folder(out, case_id), ignore_errors=True)
        report.interrupted = True
    elif cached(out, rendered):
        # the case finished and its folder is complete (its summary.json, written last,
        # says completed with this very cache key), but the backend lost track of it before
        # it heard so (a Slurm worker job cancelled just after): a result, not a failure
        report.completed.append(case_id)
        say(f"done {case_id}: its folder is complete, although the backend reported: "
            f"{outcome.error or outcome.status}")
    else:
        report.failed.append(case_id)
        say(_fail_unrun(out, rendered, outcome.error or f"outcome {outcome.status!r}", keep))


# ---------------------------------------------------------------------------
# the local backend: child processes of this one


def mpiexec() -> Path:
    """The venv's ``mpiexec`` (the mpich wheel's, matching the LAMMPS wheel)."""
    return Path(sys.prefix) / "bin" / "mpiexec"


def child_command(folder: Path, ranks: int) -> list[str]:
    """The command that runs one case folder."""
    cmd = [sys.executable, "-m", "workflow.runner", str(folder.resolve())]
    if ranks > 1:
        cmd = [str(mpiexec()), "-n", str(ranks)] + cmd
    return cmd


def start_child(folder: Path, ranks: int, env: dict) -> subprocess.Popen:
    """Run the case folder's child in a process group of its own, stderr to ``runner.err``."""
    with (folder / "runner.err").open("w") as err:
        return subprocess.Popen(child_command(folder, ranks), cwd=folder.resolve(),
                                stdout=subprocess.DEVNULL, stderr=err, env=env,
                                start_new_session=True)


def stop_child(proc: subprocess.Popen) -> None:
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


class _Server:
    """A ``python -m workflow.runner --serve FD OUT`` process: the single-rank cases of one slot,
    one after another, each in a new LAMMPS instance (its stderr to the case's
    ``runner.err``). It ends after a case that fails; the sweep then starts another."""

    def __init__(self, out: Path, env: dict):
        read, write = os.pipe()
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "workflow.runner", "--serve", str(write),
                 str(out.resolve())],
                cwd=out.resolve(), stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, env=env,
                pass_fds=(write,), text=True, start_new_session=True)
        except BaseException:
            os.close(read)
            raise
        finally:
            os.close(write)
        self.replies = os.fdopen(read, "r")

    def fileno(self) -> int:
        """Readable once the case ended: its exit status, or the end of the pipe."""
        return self.replies.fileno()

    def send(self, folder: Path) -> None:
        self.proc.stdin.write(f"{folder.resolve()}\n")
        self.proc.stdin.flush()

    def status(self) -> tuple[int, bool]:
        """The ended case's exit status, and whether this process runs another."""
        line = self.replies.readline()
        if line.strip().lstrip("-").isdigit():
            status = int(line)
            return status, status == 0 and self.proc.poll() is None
        self.close()
        return self.proc.returncode, False  # it died in the case (a signal: negative)

    def close(self) -> None:
        """End it: no more cases (an idle one ends by itself), stopped if it does not."""
        try:
            self.proc.stdin.close()
        except BrokenPipeError:
            pass
        try:
            self.proc.wait(timeout=STOP_GRACE_SECONDS)
        except subprocess.TimeoutExpired:
            stop_child(self.proc)
        self.replies.close()

    def stop(self) -> None:
        """Stop it in mid-case (an interrupt), and what it started."""
        stop_child(self.proc)
        self.close()


@dataclass(eq=False)
class _Child:
    out: Path
    rendered: Rendered
    folder: Path
    #: a case of its own process (``ranks`` > 1: under mpiexec) ...
    proc: subprocess.Popen | None = None
    #: ... or a case of a slot's :class:`_Server`
    server: _Server | None = None
    #: readable once the case has ended (None: no pidfd on this system)
    fd: int | None = None
    #: its exit status, once read
    status: int | None = None

    def __post_init__(self):
        if self.server is not None:
            self.fd = self.server.fileno()
            return
        try:
            self.fd = os.pidfd_open(self.proc.pid)
        except (AttributeError, OSError):  # Linux < 5.3, or it has ended and been reaped
            self.fd = None

    def ended(self) -> bool:
        if self.server is not None:
            return bool(select.select([self.fd], [], [], 0)[0])
        return self.proc.poll() is not None

    def close(self) -> None:
        if self.server is None and self.fd is not None:
            os.close(self.fd)
        self.fd = None


class LocalBackend(Backend):
    """Each case a child process of this one, at most ``jobs`` at a time, on ``ranks`` ranks.

    On one rank a slot's cases are run by one process in turn (:class:`_Server`); on more,
    each case is an ``mpiexec`` of its own.
    """

    def __init__(self, jobs: int, ranks: int = 1):
        self.slots, self.ranks = jobs, ranks
        # the cases watch this process: if it is killed outright, they stop too
        self.env = dict(os.environ, OMP_NUM_THREADS="1",
                        **{SWEEP_ENV: f"{socket.gethostname()}:{os.getpid()}"})
        self.idle: list[_Server] = []

    def describe(self) -> str:
        return f"{self.slots} at a time, {self.ranks} rank{'s' if self.ranks > 1 else ''} each"

    @contextlib.contextmanager
    def session(self, out: Path):
        try:
            yield
        finally:
            while self.idle:
                self.idle.pop().close()

    def start(self, out: Path, rendered: Rendered) -> _Child:
        folder = tmp_folder(out, rendered.case.case_id)
        rendered.write(folder)
        if self.ranks > 1:
            return _Child(out, rendered, folder, proc=start_child(folder, self.ranks, self.env))
        server = self.idle.pop() if self.idle else _Server(out, self.env)
        try:
            server.send(folder)
        except OSError:  # it had ended meanwhile: another
            server.close()
            server = _Server(out, self.env)
            server.send(folder)
        return _Child(out, rendered, folder, server=server)

    def wait(self, handles: list, timeout: float) -> None:
        # the next case starts as soon as one ends, not at the next poll
        fds = [c.fd for c in handles if c.fd is not None]
        if len(fds) < len(handles) or not fds:
            time.sleep(timeout)
        else:
            select.select(fds, [], [], timeout)

    def ended(self, child: _Child) -> bool:
        if child.status is None and child.ended():
            self._collect(child)
        return child.status is not None

    def _collect(self, child: _Child) -> None:
        """The ended case's exit status; its server goes back to the idle ones at once (the
        next case, started before this one is concluded, takes it)."""
        if child.server is not None:
            child.status, again = child.server.status()
            if again:
                self.idle.append(child.server)
            else:
                child.server.close()
        else:
            child.status = child.proc.returncode
        child.close()

    def outcome(self, child: _Child) -> Outcome | None:
        if not self.ended(child):
            return None
        summary, message = conclude_case(child.out, child.rendered, child.folder, child.status,
                                         child.folder / "runner.err")
        return Outcome(summary["status"], message)

    def stop(self, handles: list) -> dict:
        for child in handles:
            if child.server is None:
                stop_child(child.proc)
            else:
                child.server.stop()
            child.close()
        return {}


def run_cases(cases: list[Case], out: Path, jobs: int, ranks: int = 1,
              bars: bool | None = None, log=None) -> Report:
    """Run ``cases`` into ``out`` as child processes, at most ``jobs`` at a time, each on
    ``ranks`` MPI ranks (:func:`run_sweep` on a :class:`LocalBackend`)."""
    return run_sweep(cases, out, LocalBackend(jobs, ranks), bars=bars, log=log)
