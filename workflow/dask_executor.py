"""The Dask backend of the sweep: each case a dask.distributed task, on a cluster or a LocalCluster.

``python -m workflow run SCENE --executor dask [--scheduler ADDRESS]`` runs the
sweep driver (:func:`workflow.execute.run_sweep`: OUT checked and locked, the
cache, the progress bars, the line per case, the interrupt, ``summary.csv``)
on :class:`DaskBackend`, which hands each case that is not cached to a Dask
worker as one task. The task does on the worker what the local backend does
in the sweep's own process: it renders the case into ``OUT/.tmp-<case_id>/``,
runs the same child process (``python -m workflow.runner``, under the worker's
``mpiexec -n K`` with ``--ranks K``, so a task can itself use MPI ranks), then
writes ``summary.json`` (completed, or failed with the log tail) and renames
the folder to ``OUT/<case_id>/`` (:func:`workflow.execute.conclude_case`).

Requirements of a cluster (doc/scaling.md): the workers run this project's
venv (``.venv/bin/dask worker`` or dask-jobqueue's ``python=``), and OUT is on
a file system that the client and every worker see at the same path (an HPC
cluster's shared home or scratch). The task checks both: a worker that does
not see the client's OUT, or whose code renders another ``cache_key``,
runs nothing and the case is failed with that message. A worker should have
one thread per case it may run at once (``--nthreads 1`` per K cores with
``--ranks K``): a task's cost is its child processes, not its thread.

Without ``--scheduler`` a :class:`distributed.LocalCluster` of ``--jobs``
worker processes (one thread each) runs the cases. Its scheduler, nannies and
workers listen on 127.0.0.1 only and speak TLS with temporary credentials of
this sweep (:meth:`distributed.security.Security.temporary`, in memory): a
client without them cannot connect, even from this machine. With
``--scheduler`` the connection uses dask's own security configuration
(``distributed.comm.tls.*``, doc/scaling.md); a plain ``tcp://`` address of
another host than this one's loopback is warned about in one line.
"""

from __future__ import annotations

import ipaddress
import json
import os
import shutil
import socket
import sys
import time
import uuid
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from . import execute
from .execute import Backend, Outcome
from .render import Rendered, prepare
from .runner import SWEEP_ENV
from .schema import Case, SceneError

#: how often the worker looks at its child (s)
POLL_SECONDS = 0.2
#: how often a task asks the scheduler whether the sweep was interrupted (s)
STOP_POLL_SECONDS = 0.5
#: how long an interrupted sweep waits for its tasks to stop their children (s)
STOP_WAIT_SECONDS = execute.STOP_GRACE_SECONDS + 2 * STOP_POLL_SECONDS + 2.0


#: dask's configuration while the sweep starts a cluster of its own: the HTTP server that dask
#: starts beside its scheduler and each worker (plain HTTP, unauthenticated: the scheduler's
#: task and worker pages, metrics) serves nothing
NO_HTTP_ROUTES = {"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}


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
    folder = execute.tmp_folder(out_path, case.case_id)
    shutil.rmtree(folder, ignore_errors=True)  # a task run again after its worker was lost
    # the child ends itself if this worker process ends (workflow.runner)
    env = dict(os.environ, OMP_NUM_THREADS="1", **{SWEEP_ENV: where})
    try:
        rendered.write(folder)
        proc = execute.start_child(folder, ranks, env)
    except OSError as exc:  # a full disk: this case fails, the others go on
        shutil.rmtree(folder, ignore_errors=True)
        return {"outcome": "not run", "worker": where, "error": execute.unwritable(out, exc)}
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
                    execute.stop_child(proc)
                    shutil.rmtree(folder, ignore_errors=True)
                    return {"outcome": "interrupted", "worker": where}
    except BaseException:
        execute.stop_child(proc)
        shutil.rmtree(folder, ignore_errors=True)
        raise
    summary, message = execute.conclude_case(out_path, rendered, folder, proc.returncode,
                                             folder / "runner.err")
    # a worker that is a batch job (--executor slurm) says which
    return {"outcome": summary["status"], "message": message, "worker": where,
            "job": os.environ.get("SLURM_JOB_ID")}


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


def is_loopback(host: str) -> bool:
    """True if ``host`` (an address, or a name, which is resolved: no connection is made) is
    this machine's loopback only (127.0.0.0/8, ::1)."""
    host = host.strip("[]")
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        found = {info[4][0].split("%")[0] for info in socket.getaddrinfo(host, None)}
    except (OSError, UnicodeError):
        return False
    return bool(found) and all(ipaddress.ip_address(a).is_loopback for a in found)


def plain_tcp_warning(address: str, given: str) -> str | None:
    """The one-line warning for a scheduler reached by plain TCP on another host than this
    machine's loopback, or None (``tls://``, another protocol, the loopback, not an address).

    Parameters
    ----------
    address : str
        The scheduler's address (``tcp://host:port``, ``host:port``: dask's default
        protocol is tcp).
    given : str
        What the user gave (the address or the scheduler file), for the message.
    """
    from distributed.comm.addressing import parse_host_port  # noqa: PLC0415

    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme != "tcp":
        return None
    try:
        host, _ = parse_host_port(rest, default_port=8786)
    except (ValueError, TypeError):
        return None
    if is_loopback(host):
        return None
    return (f"warning: --scheduler {given}: plain tcp:// to {host}, unencrypted and without "
            "authentication: whoever reaches that port can run code as you on the cluster "
            "(use tls:// and certificates in dask's configuration, doc/scaling.md)")


def _file_address(path: Path) -> str:
    """The address a scheduler file names ("" if it names none)."""
    try:
        return str(json.loads(path.read_text()).get("address") or "")
    except (OSError, ValueError, AttributeError):
        return ""


@contextmanager
def connect(scheduler: str | None, workers: int):
    """A :class:`distributed.Client` of the scheduler, or of a new LocalCluster.

    Parameters
    ----------
    scheduler : str or None
        ``tcp://host:port``, ``tls://host:port`` (or ``host:port``) of a running
        scheduler, or the JSON file of ``dask scheduler --scheduler-file``, reached
        with dask's security configuration (a plain ``tcp://`` one of another host
        than the loopback warned about); None: start a LocalCluster of ``workers``
        processes with one thread each on 127.0.0.1, with TLS and temporary
        credentials of its own, closed again at the end.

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
    from distributed.security import Security  # noqa: PLC0415

    cluster = None
    try:
        if scheduler is None:
            # TLS, credentials that only this process holds, the loopback only
            with dask.config.set(NO_HTTP_ROUTES):
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", protocol="tls://",
                                       security=Security.temporary(), dashboard_address=None,
                                       silence_logs=logging.WARNING)
            client = Client(cluster)
        else:
            timeout = dask.config.get("distributed.comm.timeouts.connect")
            path = Path(scheduler)
            if path.suffix == ".json":
                if not path.is_file():
                    raise ExecutorError(f"--scheduler {scheduler}: no such scheduler file "
                                        "(dask scheduler --scheduler-file writes it)")
                warning = plain_tcp_warning(_file_address(path), scheduler)
            else:
                warning = plain_tcp_warning(scheduler, scheduler)
            # security=None: dask's configuration (distributed.comm.tls.*, require-encryption)
            if path.suffix == ".json":
                client = Client(scheduler_file=str(path), timeout=timeout)
            else:
                client = Client(scheduler, timeout=timeout)
            if warning:  # once connected: a scheduler that cannot be reached is the one error
                print(warning, file=sys.stderr, flush=True)
    except ExecutorError:
        raise
    except Exception as err:  # noqa: BLE001 (dask raises many kinds for a bad address)
        if cluster is not None:
            cluster.close()
        what = "a local dask cluster" if scheduler is None else f"--scheduler {scheduler}"
        raise ExecutorError(f"{what}: cannot connect ({' '.join(str(err).split())}): allowed "
                            "tcp://host:port or tls://host:port (with your "
                            "certificates in dask's distributed.comm.tls configuration) of a "
                            "running dask scheduler, or its scheduler file (.json)") from None
    try:
        n = len(client.scheduler_info(n_workers=-1)["workers"])
        where = (f"a local dask cluster of {n} workers at {cluster.scheduler_address}"
                 if cluster is not None else
                 f"the dask scheduler {client.scheduler.address} ({n} workers now)")
        yield client, where
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


class DaskBackend(Backend):
    """Each case one task on the cluster of ``scheduler`` (None: a LocalCluster of
    ``workers`` processes), on ``ranks`` MPI ranks; the cluster decides how many run at once."""

    slots = None

    def __init__(self, scheduler: str | None, workers: int, ranks: int = 1):
        self.scheduler, self.workers, self.ranks = scheduler, workers, ranks
        self.client = self.where = self.out = self.token = self.stop_event = None

    @contextmanager
    def connect(self, work: bool):
        if not work:  # every case cached at the first look: no cluster
            yield
            return
        with connect(self.scheduler, self.workers) as (self.client, self.where):
            yield

    def describe(self) -> str | None:
        if self.client is None:
            return None
        return f"on {self.where}, {self.ranks} rank{'s' if self.ranks > 1 else ''} each"

    @contextmanager
    def session(self, out: Path):
        """The sweep's token, its marker in OUT (the workers' proof that they see it) and
        its stop event."""
        if self.client is None:  # cached at the first look, not since: another process
            raise ExecutorError(f"--out {out}: its cases changed while the sweep started: "
                                "allowed one sweep per OUT at a time (run the same command "
                                "again)")
        from distributed import Event  # noqa: PLC0415

        self.out, self.token = out, uuid.uuid4().hex[:12]
        marker = _session_marker(out, self.token)
        try:
            marker.write_text(json.dumps({"client": f"{socket.gethostname()}:{os.getpid()}"}))
            self.stop_event = Event(f"rarefied-stop-{self.token}", client=self.client)
            yield
        finally:
            marker.unlink(missing_ok=True)

    def start(self, out: Path, rendered: Rendered):
        # slim: the worker renders the case itself and compares cache keys
        slim = replace(rendered, input_text="", data_text="")
        return self.client.submit(run_case_task, slim.case, slim.cache_key, str(out),
                                  self.ranks, self.token,
                                  key=f"rarefied-case-{rendered.case.case_id}-{self.token}",
                                  pure=False)

    def ended(self, future) -> bool:
        return future.done()

    def outcome(self, future) -> Outcome | None:
        if not future.done():
            return None
        try:
            result = future.result()
        except Exception as err:  # noqa: BLE001 (a task can fail in any way: worker lost, ...)
            return Outcome("not run", error=f"the dask task failed: {type(err).__name__}: {err}")
        status = result.get("outcome")
        message = result.get("message", "")
        if status == "completed":
            job = f", slurm job {result['job']}" if result.get("job") else ""
            message += f" [worker {result['worker']}{job}]"
        return Outcome(status, message, result.get("error", f"task outcome {status!r}"))

    def stop(self, futures: list) -> dict:
        self.stop_event.set()
        from distributed import wait  # noqa: PLC0415

        try:
            wait(futures, timeout=STOP_WAIT_SECONDS)
        except TimeoutError:
            pass
        ended = {}
        for future in futures:
            if future.done() and future.status == "finished":
                outcome = self.outcome(future)
                if outcome.status in ("completed", "failed"):
                    ended[future] = outcome
                    continue
            future.cancel()
        return ended


def run_cases_dask(cases: list[Case], out: Path, ranks: int = 1, scheduler: str | None = None,
                   workers: int | None = None, bars: bool | None = None,
                   log=None) -> execute.Report:
    """Run ``cases`` into ``out`` as Dask tasks, each case on ``ranks`` MPI ranks
    (:func:`workflow.execute.run_sweep` on a :class:`DaskBackend`).

    The cluster is reached before OUT is checked and locked, so a scheduler that
    cannot be reached leaves nothing behind; if every case is cached no cluster is
    reached at all.

    Parameters
    ----------
    scheduler
        Address or scheduler file of a running Dask scheduler; None: a
        LocalCluster of ``workers`` processes (default: cores / ranks).

    Raises
    ------
    ExecutorError
        The cluster cannot be reached or started.
    workflow.execute.OutError
        OUT cannot take the sweep.
    """
    workers = workers or max(1, (os.cpu_count() or 1) // ranks)
    return execute.run_sweep(cases, Path(out).resolve(), DaskBackend(scheduler, workers, ranks),
                             bars=bars, log=log)
