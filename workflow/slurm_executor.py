"""The Slurm backend of the sweep: the Dask executor on workers that are Slurm batch jobs.

``python -m workflow run SCENE --executor slurm [--partition P] [--time T] [--cores C]
[--memory M] [--jobs N]`` starts a dask scheduler in this process and submits
``N`` batch jobs through dask-jobqueue's :class:`~dask_jobqueue.SLURMCluster`;
each job asks Slurm for ``C`` CPUs on one node and runs ``C // ranks`` dask
worker processes of one thread each, so a job runs ``C // ranks`` cases at a
time, each on ``--ranks`` MPI ranks. The cases are the tasks of
:class:`workflow.dask_executor.DaskBackend`: the same task (render, run the
child, conclude), the same outputs, cache, resume, failure lines and
``summary.csv`` as ``--executor dask`` and the local executor.

The worker's environment (the job script): this process's Python (the
project's ``.venv/bin/python``, so the venv, its LAMMPS wheel, mpich and the
plugin's ``lammps.plugins`` entry point), the working directory the
checkout, ``HYDRA_LAUNCHER=fork`` (a case's ranks are processes of its job
on the job's node, started by the venv's ``mpiexec``), ``OMP_NUM_THREADS=1``.
The jobs' standard output and error go to ``OUT/.slurm-logs/``.

What is not an option here comes from dask's configuration of
dask-jobqueue (``jobqueue.slurm.*``: ``account``, ``interface``,
``job-extra-directives``, ...; doc/scaling.md).

Who may connect: the scheduler, its client and the workers speak TLS with
temporary credentials of this sweep (:func:`temporary_credentials`: one
self-signed certificate and its key, made for the sweep, in files of mode 0600
in a folder of mode 0700 that the jobs read, removed at the end), so a client
without them cannot connect. The scheduler listens on one address only: the
one of dask's ``jobqueue.slurm.interface`` or ``jobqueue.slurm.scheduler-options``
(``interface`` or ``host``) if set, else the address this host's name resolves
to (:func:`scheduler_listen`); never on every interface unless
``scheduler-options: {host: 0.0.0.0}`` asks for it.

If every worker job has ended (``scancel``, its time limit, a node failure)
while cases are still running or waiting, those cases are failed with that
reason (``FAILED <case>: the Slurm job ... ended ...``) and the sweep ends with
exit status 1; nothing half-written stays, and the same command computes
only the missing cases.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path

from . import execute
from .dask_executor import NO_HTTP_ROUTES, DaskBackend, ExecutorError, is_loopback
from .execute import Outcome
from .plugin import REPO_ROOT
from .schema import Case

#: the folder of OUT where the worker jobs write their standard output and error
LOG_FOLDER = ".slurm-logs"
#: the Slurm client commands the executor calls
COMMANDS = ("sbatch", "squeue", "scancel", "sinfo")
#: where the sweep's temporary TLS credentials go (one private folder per sweep inside) unless
#: dask's jobqueue.slurm.shared-temp-directory names another folder: the checkout, which the
#: worker jobs must see anyway (they run its .venv)
CREDENTIALS_FOLDER = REPO_ROOT / ".dask-tls"
#: how often the client asks Slurm whether its worker jobs still live (s)
JOB_POLL_SECONDS = 2.0
#: how long a Slurm command may take (s)
COMMAND_TIMEOUT = 60
#: job states in which a worker job may still run cases
LIVE_STATES = {"PENDING", "CONFIGURING", "RUNNING", "COMPLETING", "SUSPENDED", "REQUEUED",
               "REQUEUE_HOLD", "REQUEUE_FED", "RESIZING", "SIGNALING", "STAGE_OUT"}
# Slurm's --time formats: minutes, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS
_TIME = re.compile(r"^(\d+|\d+:\d{1,2}|\d+:\d{1,2}:\d{1,2}|\d+-\d+(:\d{1,2}){0,2})$")


@dataclass(frozen=True)
class SlurmOptions:
    """What each worker job asks Slurm for.

    Attributes
    ----------
    partition : str or None
        ``sbatch -p``; None: the cluster's default partition.
    time : str
        ``sbatch -t``: the job's time limit, in a Slurm format (``HH:MM:SS``, ``D-HH:MM``, ...).
    cores : int or None
        CPUs per job (``--cpus-per-task``); None: ``ranks`` (one case per job).
    memory : str
        Memory per job (``--mem``), e.g. ``2GB``.
    jobs : int
        Worker jobs submitted.
    """

    partition: str | None = None
    time: str = "01:00:00"
    cores: int | None = None
    memory: str = "2GB"
    jobs: int = 1

    def checked(self, ranks: int) -> SlurmOptions:
        """The options with ``cores`` resolved, each value checked (no Slurm asked).

        Raises
        ------
        ExecutorError
            A value Slurm or the sweep cannot take (one line).
        """
        from dask.utils import parse_bytes  # noqa: PLC0415

        if not _TIME.match(self.time):
            raise ExecutorError(f"--time {self.time}: not a Slurm time limit: allowed minutes, "
                                "MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS")
        try:
            if parse_bytes(self.memory) <= 0:
                raise ValueError
        except ValueError:
            raise ExecutorError(f"--memory {self.memory}: not an amount of memory: allowed "
                                "e.g. 2GB, 500MB, 16GiB") from None
        cores = self.cores if self.cores is not None else ranks
        if cores < ranks or cores % ranks:
            raise ExecutorError(f"--cores {cores} with --ranks {ranks}: a job runs cores / "
                                f"ranks cases of {ranks} rank{'s' if ranks > 1 else ''} each: "
                                f"allowed a multiple of {ranks}")
        if self.partition is not None and not re.fullmatch(r"[\w.+-]+", self.partition):
            raise ExecutorError(f"--partition {self.partition}: not a partition name: allowed "
                                "letters, digits and ._+-")
        return SlurmOptions(self.partition, self.time, cores, self.memory, self.jobs)

    def describe(self, ranks: int) -> str:
        """One line for the sweep's log."""
        per_job = self.cores // ranks
        return (f"on Slurm: {self.jobs} worker job{'s' if self.jobs > 1 else ''} of "
                f"{self.cores} CPUs ({per_job} case{'s' if per_job > 1 else ''} at a time "
                f"each), partition {self.partition or '(default)'}, time {self.time}, "
                f"{ranks} rank{'s' if ranks > 1 else ''} each")


def _slurm(*args: str, check: bool = True, stdin: str | None = None) -> subprocess.CompletedProcess:
    """Run a Slurm client command; a failure to run it is one line."""
    try:
        proc = subprocess.run(list(args), input=stdin, capture_output=True, text=True,
                              timeout=COMMAND_TIMEOUT)
    except (OSError, subprocess.TimeoutExpired) as err:
        raise ExecutorError(f"--executor slurm: {args[0]} could not run ({err}): allowed on a "
                            "machine whose Slurm controller answers") from None
    if check and proc.returncode != 0:
        raise ExecutorError(f"--executor slurm: {' '.join(args[:2])} failed: "
                            f"{_last_line(proc.stderr or proc.stdout)}")
    return proc


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1] if lines else "(no message)"


def check_slurm(options: SlurmOptions) -> None:
    """That this machine has Slurm's commands, the controller answers and the partition exists.

    Raises
    ------
    ExecutorError
        One line naming what is missing and what is allowed.
    """
    for command in COMMANDS:
        if shutil.which(command) is None:
            raise ExecutorError(f"--executor slurm: {command} not found: allowed on a machine "
                                "with Slurm's client commands (sbatch, squeue, scancel, sinfo)")
    names = _slurm("sinfo", "-h", "-o", "%R").stdout.split()
    if options.partition is not None and options.partition not in names:
        raise ExecutorError(f"--partition {options.partition}: no such Slurm partition: "
                            f"allowed {', '.join(sorted(set(names))) or '(none)'}")


@contextmanager
def temporary_credentials():
    """TLS credentials of one sweep, as files the worker jobs read.

    One self-signed certificate and its key (:meth:`distributed.security.Security.temporary`,
    the certificate its own authority), written to ``cert.pem`` and ``key.pem`` (mode 0600)
    in a new folder (mode 0700) inside dask's ``jobqueue.slurm.shared-temp-directory`` if set,
    else inside :data:`CREDENTIALS_FOLDER` of the checkout, and removed at the end.

    Yields
    ------
    distributed.security.Security
        The scheduler's, the client's and the workers' credentials (the same files),
        encryption required.

    Raises
    ------
    ExecutorError
        The folder cannot be written.
    """
    import dask  # noqa: PLC0415
    from distributed.security import Security  # noqa: PLC0415

    shared = dask.config.get("jobqueue.slurm.shared-temp-directory", None)
    parent = Path(os.path.expandvars(os.path.expanduser(shared))) if shared else \
        CREDENTIALS_FOLDER
    made = Security.temporary()
    try:
        parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        folder = Path(tempfile.mkdtemp(prefix="sweep-", dir=parent))  # mode 0700
    except OSError as err:
        raise ExecutorError(f"--executor slurm: cannot write the sweep's TLS credentials into "
                            f"{parent} ({err.strerror}): allowed a folder the worker jobs see, "
                            "dask's jobqueue.slurm.shared-temp-directory") from None
    try:
        cert, key = folder / "cert.pem", folder / "key.pem"
        for path, text in ((cert, made.tls_scheduler_cert), (key, made.tls_scheduler_key)):
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "w") as fh:
                fh.write(text)
        yield Security(require_encryption=True, tls_ca_file=str(cert),
                       tls_scheduler_cert=str(cert), tls_scheduler_key=str(key),
                       tls_worker_cert=str(cert), tls_worker_key=str(key),
                       tls_client_cert=str(cert), tls_client_key=str(key))
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def scheduler_listen() -> tuple[dict, str | None]:
    """Where the scheduler listens: dask's ``jobqueue.slurm.scheduler-options`` and, unless
    they or ``jobqueue.slurm.interface`` say where, the address of this host's name.

    Returns
    -------
    (dict, str or None)
        The scheduler's options (without the dashboard) and the host chosen here
        (None: the user's configuration chose).

    Raises
    ------
    ExecutorError
        Nothing is configured and this host's name resolves to no IPv4 address.
    """
    import dask  # noqa: PLC0415

    options = {"dashboard_address": None,
               **(dask.config.get("jobqueue.slurm.scheduler-options", None) or {})}
    if (dask.config.get("jobqueue.slurm.interface", None) or "host" in options
            or "interface" in options):
        return options, None
    name = socket.gethostname()
    try:
        host = socket.gethostbyname(name)
    except OSError:
        raise ExecutorError(f"--executor slurm: this host's name {name} has no address for the "
                            "scheduler: allowed dask's jobqueue.slurm.interface (e.g. ib0) or "
                            "jobqueue.slurm.scheduler-options {host: ADDRESS} "
                            "(doc/scaling.md)") from None
    return {**options, "host": host}, host


def make_cluster(options: SlurmOptions, ranks: int, out: Path, security):
    """The :class:`dask_jobqueue.SLURMCluster` of the sweep (a scheduler here, no job yet).

    Parameters
    ----------
    options : SlurmOptions
        Checked options (``cores`` resolved).
    ranks : int
        MPI ranks per case.
    out : Path
        The sweep's OUT (absolute): the jobs write their logs into ``OUT/.slurm-logs/``.
    security : distributed.security.Security
        The TLS credentials of the scheduler, the client and the workers
        (:func:`temporary_credentials`), as files the jobs read.
    """
    import logging  # noqa: PLC0415

    import dask  # noqa: PLC0415
    from dask_jobqueue import SLURMCluster  # noqa: PLC0415

    _keep_ctrl_c()

    per_job = options.cores // ranks
    logs = out / LOG_FOLDER
    scheduler_options, host = scheduler_listen()

    def configured(key: str) -> list[str]:  # the user's lines of dask's configuration first
        return list(dask.config.get(f"jobqueue.slurm.{key}", None) or [])

    # a scheduler on the loopback has its workers on this node: they listen there too, and
    # their HTTP servers (on every interface otherwise, serving nothing)
    worker_host = (["--host", host, "--dashboard-address", f"{host}:0"]
                   if host is not None and is_loopback(host) else [])
    logging.getLogger("distributed.deploy.spec").setLevel(logging.CRITICAL)
    with dask.config.set(NO_HTTP_ROUTES):  # the scheduler's HTTP server serves nothing
        return SLURMCluster(
            cores=per_job, processes=per_job, job_cpu=options.cores, memory=options.memory,
            walltime=options.time, queue=options.partition, job_name="rarefied",
            python=sys.executable,
            job_script_prologue=configured("job-script-prologue") + [
                f"cd {REPO_ROOT}", "export HYDRA_LAUNCHER=fork", "export OMP_NUM_THREADS=1",
                # nor do the workers' HTTP servers
                "export DASK_DISTRIBUTED__WORKER__HTTP__ROUTES='[]'"],
            job_extra_directives=configured("job-extra-directives") + [
                f"-o {logs}/%x-%j.out", f"-e {logs}/%x-%j.err"],
            worker_extra_args=configured("worker-extra-args") + worker_host,
            scheduler_options=scheduler_options, security=security, protocol="tls://",
        )


def _keep_ctrl_c() -> None:
    """Give Ctrl-C back to the sweep: importing dask_jobqueue makes SIGINT a silent
    ``sys.exit()`` (its module ``dask_jobqueue.runner``), which would end the sweep with exit
    status 0 and its running case left behind instead of the sweep's interrupt."""
    import signal  # noqa: PLC0415
    import threading  # noqa: PLC0415

    handler = signal.getsignal(signal.SIGINT)
    if (threading.current_thread() is threading.main_thread()
            and getattr(handler, "__module__", "").startswith("dask_jobqueue")):
        signal.signal(signal.SIGINT, signal.default_int_handler)


class SlurmBackend(DaskBackend):
    """Each case one task of :class:`DaskBackend`, on workers that are Slurm jobs."""

    def __init__(self, options: SlurmOptions, out: Path, ranks: int = 1):
        super().__init__(None, options.jobs, ranks)
        self.options, self.out_path = options, out
        self.cluster = None
        self.work = False
        self.job_ids: set[str] = set()
        self.looked = 0.0
        self.gone: str | None = None

    @contextmanager
    def connect(self, work: bool):
        """Check Slurm (commands, controller, partition) and the job script, submit nothing."""
        self.work = work
        with ExitStack() as stack:
            if work:
                check_slurm(self.options)
                security = stack.enter_context(temporary_credentials())
                self.cluster = self._cluster_or_error(
                    lambda: make_cluster(self.options, self.ranks, self.out_path, security))
                # scancels the worker jobs still queued or running, before the credentials go
                stack.callback(self.cluster.close)
                test = _slurm("sbatch", "--test-only", check=False,
                              stdin=self.cluster.job_script())
                if test.returncode != 0:
                    raise ExecutorError(f"--executor slurm: Slurm refuses the worker job "
                                        f"({_last_line(test.stderr)}): allowed --cores, "
                                        "--memory and --time that the partition grants")
                self._say_where()
            yield

    def _say_where(self) -> None:
        """One line: the scheduler's address, and that on the loopback only this node's jobs
        reach it."""
        address = self.cluster.scheduler_address
        line = f"slurm: scheduler {address} (TLS, this sweep's temporary credentials)"
        from distributed.comm import get_address_host  # noqa: PLC0415

        if is_loopback(get_address_host(address)):
            line += ("; on the loopback: worker jobs on other nodes cannot reach it (set "
                     "dask's jobqueue.slurm.interface, doc/scaling.md)")
        print(line, file=sys.stderr, flush=True)

    @staticmethod
    def _cluster_or_error(make):
        try:
            return make()
        except ExecutorError:
            raise
        except (ValueError, TypeError, OSError) as err:
            raise ExecutorError(f"--executor slurm: cannot set up the worker jobs "
                                f"({' '.join(str(err).split())})") from None

    def describe(self) -> str | None:
        return self.options.describe(self.ranks) if self.work else None

    @contextmanager
    def session(self, out: Path):
        """Submit the worker jobs, then the session of :class:`DaskBackend`."""
        if self.cluster is None:  # cached at the first look, not since: another process
            with super().session(out):  # raises: the cases changed since the first look
                yield
            return
        from distributed import Client  # noqa: PLC0415

        (out / LOG_FOLDER).mkdir(exist_ok=True)
        self.client = Client(self.cluster)
        try:
            self.cluster.scale(jobs=self.options.jobs)
            try:  # the submissions: an sbatch refused raises here, not in a log
                self.cluster.sync(self.cluster._correct_state)
            except Exception as err:  # noqa: BLE001 (jobqueue raises RuntimeError and others)
                raise ExecutorError(f"--executor slurm: sbatch failed: "
                                    f"{_last_line(str(err))}") from None
            self.job_ids = {job.job_id for job in self.cluster.workers.values()
                            if getattr(job, "job_id", None)}
            print(f"slurm: submitted worker job{'s' if len(self.job_ids) > 1 else ''} "
                  f"{', '.join(sorted(self.job_ids, key=int))}; their logs in {out / LOG_FOLDER}",
                  file=sys.stderr, flush=True)
            with super().session(out):
                yield
        finally:
            self.client.close()
            self.client = None

    def ended(self, future) -> bool:
        # a case whose worker jobs are all gone has ended too: outcome says "not run"
        return future.done() or self._jobs_gone()

    def outcome(self, future) -> Outcome | None:
        result = super().outcome(future)
        if result is None and self._jobs_gone():
            future.cancel()
            return Outcome("not run", error=self.gone)
        return result

    def _jobs_gone(self) -> bool:
        """True once no worker is connected and none of the worker jobs can run any more
        (asked of Slurm at most every JOB_POLL_SECONDS)."""
        if self.gone is not None:
            return True
        if time.monotonic() - self.looked < JOB_POLL_SECONDS or not self.job_ids:
            return False
        self.looked = time.monotonic()
        if self.client.scheduler_info(n_workers=-1)["workers"]:
            return False
        states = job_states(sorted(self.job_ids, key=int))
        if states is None or any(state in LIVE_STATES for state in states.values()):
            return False
        ended = ", ".join(f"{job} {states.get(job, 'ended')}" for job in sorted(states, key=int))
        self.gone = (f"the Slurm worker jobs ended before the case did ({ended}; see "
                     f"{self.out / LOG_FOLDER}): run the same command again to compute the "
                     "missing cases")
        return True


def job_states(job_ids: list[str]) -> dict[str, str] | None:
    """Slurm's state of each job (``squeue --states=all``); a job it forgot is ``ENDED``.

    Returns
    -------
    dict or None
        Job id -> state; None if Slurm did not answer (a busy controller): unknown.
    """
    try:
        proc = _slurm("squeue", "-h", "--states=all", "-j", ",".join(job_ids), "-o", "%i %T",
                      check=False)
    except ExecutorError:
        return None
    if proc.returncode != 0 and "Invalid job id" not in proc.stderr:
        return None
    states = {job: "ENDED" for job in job_ids}
    for line in proc.stdout.splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[0] in states:
            states[parts[0]] = parts[1]
    return states


def run_cases_slurm(cases: list[Case], out: Path, options: SlurmOptions, ranks: int = 1,
                    bars: bool | None = None, log=None) -> execute.Report:
    """Run ``cases`` into ``out`` as Dask tasks on Slurm worker jobs, each case on ``ranks``
    MPI ranks (:func:`workflow.execute.run_sweep` on a :class:`SlurmBackend`).

    Slurm is asked (its commands, the partition, ``sbatch --test-only`` of the job script)
    before OUT is checked and locked; jobs are submitted only if a case is to run.

    Raises
    ------
    ExecutorError
        A bad option, Slurm missing or refusing the worker job.
    workflow.execute.OutError
        OUT cannot take the sweep.
    """
    out = Path(out).resolve()
    backend = SlurmBackend(options.checked(ranks), out, ranks)
    return execute.run_sweep(cases, out, backend, bars=bars, log=log)
