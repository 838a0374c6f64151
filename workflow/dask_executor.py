"""Run the cases of a scene as Dask tasks (dask.distributed): on a cluster, or a LocalCluster.

``python -m workflow run SCENE --executor dask [--scheduler ADDRESS]`` hands
each case that is not cached to a Dask worker as one task. The task does on
the worker what the local executor (:mod:`workflow.execute`) does in its own
process: it renders the case into ``OUT/.tmp-<case_id>/``, runs the same
child process (``python -m workflow.runner``, under the worker's ``mpiexec
-n K`` with ``--ranks K``, so a task can itself use MPI ranks), then writes
``summary.json`` (completed, or failed with the log tail) and renames the
folder to ``OUT/<case_id>/``. The client decides what is cached (the same
code-version test), prints the same line per case and rebuilds
``OUT/summary.csv`` from the case folders; a second run recomputes nothing
and an interrupted one computes only the missing cases, as locally.

Requirements of a cluster (doc/scaling.md): the workers run this project's
venv (``.venv/bin/dask worker`` or dask-jobqueue's ``python=``), and OUT is on
a file system that the client and every worker see at the same path (an HPC
cluster's shared home or scratch). The task checks both: a worker that does
not see the client's OUT, or whose code renders another ``cache_key``,
runs nothing and the case is failed with that message. A worker should have
one thread per case it may run at once (``--nthreads 1`` per K cores with
``--ranks K``): a task's cost is its child processes, not its thread.

Without ``--scheduler`` a :class:`distributed.LocalCluster` of ``--jobs``
worker processes (one thread each) on 127.0.0.1 runs the cases.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import uuid
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from . import execute, files, results
from .render import Rendered, prepare
from .runner import SWEEP_ENV
from .schema import Case, SceneError

#: how often the client looks at its tasks and the worker at its child (s)
POLL_SECONDS = 0.2
#: how often a task asks the scheduler whether the sweep was interrupted (s)
STOP_POLL_SECONDS = 0.5
#: how long an interrupted sweep waits for its tasks to stop their children (s)
STOP_WAIT_SECONDS = execute.STOP_GRACE_SECONDS + 2 * STOP_POLL_SECONDS + 2.0


class ExecutorError(SceneError):
    """The Dask cluster cannot be reached or started (one-line message, exit status 2)."""


# ---------------------------------------------------------------------------
# on the worker


def _session_marker(out: Path, token: str) -> Path:
    return out / f".dask-{token}"


def run_case_task(case: Case, cache_key: str, out: str, ranks: int, token: str) -> dict:
    """One case on a Dask worker: render, run the child, conclude (workflow.execute).

    Parameters
    ----------
    case : Case
        The case, as the client validated it.
    cache_key : str
        The client's cache key of the case (render.cache_key); the worker's must be the same.
    out : str
        The client's OUT, an absolute path the worker must see.
    ranks : int
        MPI ranks of the child (``mpiexec -n ranks`` of the worker's venv).
    token : str
        The sweep's token: its marker file in OUT and its stop event.

    Returns
    -------
    dict
        ``outcome`` (``"completed"``, ``"failed"``, ``"interrupted"`` or
        ``"not run"``), ``message`` (the line the client prints), ``error``
        (for ``"not run"``), ``worker`` (host and pid of the worker).
    """
    where = f"{socket.gethostname()}:{os.getpid()}"
    out_path = Path(out)
    if not _session_marker(out_path, token).is_file():
        return {"outcome": "not run", "worker": where,
                "error": f"worker {where} does not see the client's OUT {out}: --out must be "
                         "on a file system shared by the client and the workers"}
    rendered = prepare(case)
    if rendered.cache_key != cache_key:
        return {"outcome": "not run", "worker": where,
                "error": f"worker {where} renders the case as {rendered.cache_key} (code_version "
                         f"{rendered.code_version}), the client as {cache_key}: the workers "
                         "must run the client's checkout and venv"}
    folder = out_path / f".tmp-{case.case_id}"
    shutil.rmtree(folder, ignore_errors=True)
    stderr_path = folder / "runner.err"
    # the child ends itself if this worker process ends (workflow.runner)
    env = dict(os.environ, OMP_NUM_THREADS="1", **{SWEEP_ENV: where})
    try:
        rendered.write(folder)
        with stderr_path.open("w") as err:
            proc = subprocess.Popen(execute.child_command(folder, ranks), cwd=folder,
                                    stdout=subprocess.DEVNULL, stderr=err, env=env,
                                    start_new_session=True)
    except OSError as exc:  # a full disk: this case fails, the others go on
        shutil.rmtree(folder, ignore_errors=True)
        return {"outcome": "not run", "worker": where,
                "error": f"cannot write the case's files in {out}: {exc.strerror or exc}"}
    stop = _stop_event(token)
    asked = time.monotonic()
    try:
        while proc.poll() is None:
            time.sleep(POLL_SECONDS)
            if stop is not None and time.monotonic() - asked >= STOP_POLL_SECONDS:
                asked = time.monotonic()
                # interrupted (Ctrl-C), or the client is gone (kill -9): the scheduler
                # has cancelled this task, and a later sweep will compute the case
                if _abandoned() or stop.is_set():
                    execute._stop(proc)
                    shutil.rmtree(folder, ignore_errors=True)
                    return {"outcome": "interrupted", "worker": where}
    except BaseException:
        execute._stop(proc)
        shutil.rmtree(folder, ignore_errors=True)
        raise
    summary, message = execute.conclude_case(out_path, rendered, folder, proc.returncode,
                                             stderr_path)
    return {"outcome": summary["status"], "message": message, "worker": where}


def _abandoned() -> bool:
    """True if the scheduler no longer wants this task (its client left or cancelled it)."""
    try:
        from distributed import get_worker  # noqa: PLC0415

        worker = get_worker()
        ts = worker.state.tasks.get(worker.get_current_task())
    except (ImportError, ValueError, AttributeError, KeyError):
        return False
    return ts is None or ts.state == "cancelled"


def _stop_event(token: str):
    """The sweep's stop event, or None outside a Dask worker (the task called directly)."""
    try:
        from distributed import Event, get_client  # noqa: PLC0415

        return Event(f"rarefied-stop-{token}", client=get_client())
    except (ImportError, ValueError):
        return None


# ---------------------------------------------------------------------------
# on the client


@contextmanager
def connect(scheduler: str | None, workers: int):
    """A :class:`distributed.Client` of the scheduler, or of a new LocalCluster.

    Parameters
    ----------
    scheduler : str or None
        ``tcp://host:port`` (or ``host:port``) of a running scheduler, or the
        JSON file of ``dask scheduler --scheduler-file``; None: start a
        LocalCluster of ``workers`` processes with one thread each on
        127.0.0.1, closed again at the end.

    Yields
    ------
    (distributed.Client, str)
        The client and a description of the cluster for the log.

    Raises
    ------
    ExecutorError
        The scheduler cannot be reached (within dask's
        ``distributed.comm.timeouts.connect``) or the cluster not started.
    """
    import logging  # noqa: PLC0415

    import dask  # noqa: PLC0415
    from distributed import Client, LocalCluster  # noqa: PLC0415

    cluster = None
    try:
        if scheduler is None:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None,
                                   silence_logs=logging.WARNING)
            client = Client(cluster)
        else:
            timeout = dask.config.get("distributed.comm.timeouts.connect")
            path = Path(scheduler)
            if path.suffix == ".json":
                if not path.is_file():
                    raise ExecutorError(f"--scheduler {scheduler}: no such scheduler file "
                                        "(dask scheduler --scheduler-file writes it)")
                client = Client(scheduler_file=str(path), timeout=timeout)
            else:
                client = Client(scheduler, timeout=timeout)
    except ExecutorError:
        raise
    except Exception as err:  # noqa: BLE001 (dask raises many kinds for a bad address)
        if cluster is not None:
            cluster.close()
        what = "a local dask cluster" if scheduler is None else f"--scheduler {scheduler}"
        raise ExecutorError(f"{what}: cannot connect ({' '.join(str(err).split())}): allowed "
                            "tcp://host:port of a running dask scheduler, or its "
                            "scheduler file (.json)") from None
    try:
        n = len(client.scheduler_info(n_workers=-1)["workers"])
        where = (f"a local dask cluster of {n} workers" if cluster is not None else
                 f"the dask scheduler {client.scheduler.address} ({n} workers now)")
        yield client, where
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _fail_on_client(out: Path, rendered: Rendered, error: str) -> str:
    """A case whose task never ran its child: failed summary written by the client."""
    case_id = rendered.case.case_id
    folder = out / f".tmp-{case_id}"
    try:
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
        files.write_json_atomic(folder / "summary.json",
                           results.failed_summary(rendered.case, rendered, error, ""))
        execute._finalize(out, folder, case_id)
    except OSError:  # a full disk: no summary, the case is still reported failed
        shutil.rmtree(folder, ignore_errors=True)
    return f"FAILED {case_id}: {error}"


def run_cases_dask(cases: list[Case], out: Path, ranks: int = 1, scheduler: str | None = None,
                   workers: int | None = None, bars: bool | None = None,
                   log=None) -> execute.Report:
    """Run ``cases`` into ``out`` as Dask tasks, each case on ``ranks`` MPI ranks.

    OUT is checked, locked and tidied as by the local executor
    (:func:`workflow.execute.open_out`); the cluster is reached first, so a
    scheduler that cannot be reached leaves nothing behind.

    Parameters
    ----------
    scheduler
        Address or scheduler file of a running Dask scheduler; None: a
        LocalCluster of ``workers`` processes (default: cores / ranks).
    bars
        Progress bars (default: if stderr is a terminal): the sweep, and each
        running case from its ``progress.json``; otherwise one line per case.
    log
        Where lines go (default: ``tqdm.write`` to stderr).

    Returns
    -------
    workflow.execute.Report
        As the local executor's: exit status 0, 1 (a case failed), 130.

    Raises
    ------
    ExecutorError
        The cluster cannot be reached or started.
    workflow.execute.OutError
        OUT cannot take the sweep.
    """
    out = Path(out).resolve()
    if bars is None:
        bars = sys.stderr.isatty()
    say = log or (lambda text: tqdm.write(text, file=sys.stderr))
    workers = workers or max(1, (os.cpu_count() or 1) // ranks)
    rendered_cases = [prepare(case) for case in cases]
    # a first look, before anything is written: is there work for a cluster?
    work = any(not execute.cached(out, r) for r in rendered_cases)
    with connect(scheduler, workers) if work else _no_cluster() as (client, where):
        lock = execute.open_out(out)
        try:
            return _sweep(client, where, rendered_cases, out, ranks, say, bars)
        finally:
            os.close(lock)


@contextmanager
def _no_cluster():
    yield None, "no cluster"


def _sweep(client, where, rendered_cases, out, ranks, say, bars) -> execute.Report:
    execute._recover(out)
    report = execute.Report()
    pending = []
    for rendered in rendered_cases:
        if execute.cached(out, rendered):
            report.cached.append(rendered.case.case_id)
        else:
            pending.append(rendered)
    execute._check_space(out, pending)
    total = len(rendered_cases)
    if not pending:
        say(f"{total} cases: {total} cached, 0 to run -> {out}")
        execute.write_summary(out, report, say)
        return report
    if client is None:  # cached at the first look, not since: another process changed OUT
        raise ExecutorError(f"--out {out}: its cases changed while the sweep started: allowed "
                            "one sweep per OUT at a time (run the same command again)")
    from distributed import Event  # noqa: PLC0415

    say(f"{total} cases: {len(report.cached)} cached, {len(pending)} to run "
        f"(on {where}, {ranks} rank{'s' if ranks > 1 else ''} each) -> {out}")
    token = uuid.uuid4().hex[:12]
    marker = _session_marker(out, token)
    try:
        marker.write_text(json.dumps({"client": f"{socket.gethostname()}:{os.getpid()}"}))
        _run(client, Event(f"rarefied-stop-{token}", client=client), pending, out, ranks,
             token, report, say, bars, total)
    finally:
        marker.unlink(missing_ok=True)
        execute.write_summary(out, report, say)
    return report


def _run(client, stop, pending, out, ranks, token, report, say, bars, total) -> None:
    futures = {}
    for rendered in pending:
        # slim: the worker renders the case itself and compares cache keys
        slim = replace(rendered, input_text="", data_text="")
        future = client.submit(run_case_task, slim.case, slim.cache_key, str(out), ranks,
                               token, key=f"rarefied-case-{rendered.case.case_id}-{token}",
                               pure=False)
        futures[future] = rendered
    sweep_bar = tqdm(total=total, initial=len(report.cached), desc="cases", unit="case",
                     position=0, disable=not bars, file=sys.stderr, dynamic_ncols=True)
    case_bars: dict[str, tqdm] = {}
    try:
        while futures:
            time.sleep(POLL_SECONDS)
            for future, rendered in list(futures.items()):
                if bars:
                    _update_bar(case_bars, out, rendered)
                if not future.done():
                    continue
                del futures[future]
                bar = case_bars.pop(rendered.case.case_id, None)
                if bar is not None:
                    bar.close()
                _collect(future, rendered, out, report, say)
                sweep_bar.update(1)
    except KeyboardInterrupt:
        report.interrupted = True
        stop.set()
        from distributed import wait  # noqa: PLC0415

        try:
            wait(list(futures), timeout=STOP_WAIT_SECONDS)
        except TimeoutError:
            pass
        stopped = 0
        for future, rendered in futures.items():
            finished = future.done() and future.status == "finished"
            if finished and future.result().get("outcome") in ("completed", "failed"):
                _collect(future, rendered, out, report, say)  # it ended meanwhile
                continue
            stopped += 1
            future.cancel()
            shutil.rmtree(out / f".tmp-{rendered.case.case_id}", ignore_errors=True)
        say(f"interrupted: {stopped} running or waiting cases not run; run the same command "
            "again to compute only the missing cases")
    finally:
        for bar in case_bars.values():
            bar.close()
        sweep_bar.close()


def _collect(future, rendered: Rendered, out: Path, report: execute.Report, say) -> None:
    case_id = rendered.case.case_id
    try:
        result = future.result()
    except Exception as err:  # noqa: BLE001 (a task can fail in any way: worker lost, ...)
        result = {"outcome": "not run",
                  "error": f"the dask task failed: {type(err).__name__}: {err}"}
    outcome = result.get("outcome")
    if outcome == "completed":
        report.completed.append(case_id)
        say(f"{result['message']} [worker {result['worker']}]")
    elif outcome == "failed":
        report.failed.append(case_id)
        say(result["message"])
    elif outcome == "interrupted":
        # stopped by a sweep that was interrupted: nothing written, rerun next time
        shutil.rmtree(out / f".tmp-{case_id}", ignore_errors=True)
        report.interrupted = True
    else:
        report.failed.append(case_id)
        say(_fail_on_client(out, rendered, result.get("error", f"task outcome {outcome!r}")))


def _update_bar(case_bars: dict, out: Path, rendered: Rendered) -> None:
    case_id = rendered.case.case_id
    try:
        progress = json.loads((out / f".tmp-{case_id}" / "progress.json").read_text())
    except (OSError, json.JSONDecodeError):
        return
    bar = case_bars.get(case_id)
    if bar is None:
        taken = {b.slot for b in case_bars.values()}
        slot = next(p for p in range(1, len(case_bars) + 2) if p not in taken)
        bar = case_bars[case_id] = tqdm(total=rendered.derived.steps, desc=case_id, unit="step",
                                        unit_scale=True, position=slot, leave=False,
                                        file=sys.stderr, dynamic_ncols=True)
        bar.slot = slot
    step = int(progress["step"])
    if step > bar.n:
        duration = rendered.case.scene.run.duration
        bar.set_postfix_str(f"t={progress['time']:.4g}/{duration:g}", refresh=False)
        bar.update(step - bar.n)
