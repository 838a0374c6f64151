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

If every worker job has ended (``scancel``, its time limit, a node failure)
while cases are still running or waiting, those cases are failed with that
reason (``FAILED <case>: the Slurm job ... ended ...``) and the sweep ends with
exit status 1; nothing half-written stays, and the same command computes
only the missing cases.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from . import execute
from .dask_executor import DaskBackend, ExecutorError
from .execute import Outcome
from .plugin import REPO_ROOT
from .schema import Case

#: the folder of OUT where the worker jobs write their standard output and error
LOG_FOLDER = ".slurm-logs"
#: the Slurm client commands the executor calls
COMMANDS = ("sbatch", "squeue", "scancel", "sinfo")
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


def make_cluster(options: SlurmOptions, ranks: int, out: Path):
    """The :class:`dask_jobqueue.SLURMCluster` of the sweep (a scheduler here, no job yet).

    Parameters
    ----------
    options : SlurmOptions
        Checked options (``cores`` resolved).
    ranks : int
        MPI ranks per case.
    out : Path
        The sweep's OUT (absolute): the jobs write their logs into ``OUT/.slurm-logs/``.
    """
    import logging  # noqa: PLC0415

    import dask  # noqa: PLC0415
    from dask_jobqueue import SLURMCluster  # noqa: PLC0415

    _keep_ctrl_c()

    per_job = options.cores // ranks
    logs = out / LOG_FOLDER

    def configured(key: str) -> list[str]:  # the user's lines of dask's configuration first
        return list(dask.config.get(f"jobqueue.slurm.{key}", None) or [])

    logging.getLogger("distributed.deploy.spec").setLevel(logging.CRITICAL)
    return SLURMCluster(
        cores=per_job, processes=per_job, job_cpu=options.cores, memory=options.memory,
        walltime=options.time, queue=options.partition, job_name="rarefied",
        python=sys.executable,
        job_script_prologue=configured("job-script-prologue") + [
            f"cd {REPO_ROOT}", "export HYDRA_LAUNCHER=fork", "export OMP_NUM_THREADS=1"],
        job_extra_directives=configured("job-extra-directives") + [
            f"-o {logs}/%x-%j.out", f"-e {logs}/%x-%j.err"],
        scheduler_options={"dashboard_address": None, **(
            dask.config.get("jobqueue.slurm.scheduler-options", None) or {})},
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
        if work:
            check_slurm(self.options)
            self.cluster = self._cluster_or_error(lambda: make_cluster(self.options, self.ranks,
                                                                     self.out_path))
            try:
                test = _slurm("sbatch", "--test-only", check=False,
                              stdin=self.cluster.job_script())
                if test.returncode != 0:
                    raise ExecutorError(f"--executor slurm: Slurm refuses the worker job "
                                        f"({_last_line(test.stderr)}): allowed --cores, "
                                        "--memory and --time that the partition grants")
            except BaseException:
                self.cluster.close()
                raise
        try:
            yield
        finally:
            if self.cluster is not None:
                self.cluster.close()  # scancels the worker jobs still queued or running

    @staticmethod
    def _cluster_or_error(make):
        try:
            return make()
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
