"""``--executor slurm`` on a real one-node Slurm cluster: the local executor's results.

The session fixture starts Slurm on this machine with the project's own script
(tests/slurm/start.sh: munged, slurmctld and slurmd with 2 CPUs, run directly,
state in /tmp/rarefied-slurm; the Debian packages come from system-packages.txt
through ``make setup``) and stops it at the end if it started it. If Slurm
cannot start, the tests fail with the script's reason and its daemon's log.

Every sweep is ``python -m workflow run ... --executor slurm``: the client
starts a dask scheduler and submits worker jobs with sbatch (dask-jobqueue's
SLURMCluster); the cases are dask tasks on those workers, each running the
real LAMMPS and plugin. The tests check that a 4-case smoke sweep gives the
local executor's numbers and files and ran inside its Slurm job, that a second
run submits no job, that ``scancel`` of the worker job in mid-case leaves only
complete case folders and that the same command then completes the sweep with
the local numbers, that with two jobs the case of a cancelled job goes to the
other one, that Ctrl-C stops the case and cancels the job, that a client killed outright (kill -9) takes its case and
its job with it, that a case with ``--ranks 2`` runs on 2 MPI ranks inside its
job with the 1-rank case's counts, and that bad options are one line.

Who may connect: while a sweep's case is held (SIGSTOP of its process group), the
scheduler (in the sweep's process) and the job's dask workers listen on 127.0.0.1
only (this host's name resolves to it here; read from /proc/net/tcp and tcp6), the
sweep's credentials are files of mode 0600 in a folder of mode 0700, and clients
without them are refused; then the sweep ends with the local executor's numbers
and its credentials are gone.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from process_support import default_sigint, processes_mentioning, wait_for_progress, wait_until
from process_support import descendants, listening_sockets
from test_dask_executor import (TIMING, StderrReader, assert_turned_away, finished_one_case,
                                hold_case, strangers_refused, summary,
                                summary_rows, workflow)

pytestmark = [pytest.mark.lammps, pytest.mark.slurm]

REPO = Path(__file__).resolve().parent.parent
START, STOP = REPO / "tests" / "slurm" / "start.sh", REPO / "tests" / "slurm" / "stop.sh"
PAPER = REPO / "scenes" / "paper.toml"
TWO = REPO / "tests" / "golden" / "two_cases.toml"
SMOKE4 = ["--set", "C_E=0,0.05", "--set", "C_I=0,0.5"]
CASES4 = ["CE0_CI0_seed1", "CE0_CI0.5_seed1", "CE0.05_CI0_seed1", "CE0.05_CI0.5_seed1"]
SLURM = ["--executor", "slurm", "--cores", "2"]
#: a "done" line of a case run on a Slurm worker
DONE = re.compile(r"^done (\S+): .* \[worker ([^:\]]+):(\d+), slurm job (\d+)\]$")
#: job states after which a job holds no CPU
ENDED = {"CANCELLED", "COMPLETED", "FAILED", "TIMEOUT", "ENDED"}


@pytest.fixture(scope="session")
def slurm():
    """A running one-node Slurm (tests/slurm/start.sh), its SLURM_CONF in os.environ.

    Yields
    ------
    str
        The output of start.sh ("started ..." or "already up ...").
    """
    started = subprocess.run(["sh", str(START)], capture_output=True, text=True, timeout=180)
    if started.returncode != 0:
        pytest.fail(f"Slurm did not start: {started.stderr.strip()}", pytrace=False)
    conf = started.stdout.strip().splitlines()[-1]
    assert conf.startswith("SLURM_CONF="), started.stdout
    before = os.environ.get("SLURM_CONF")
    os.environ["SLURM_CONF"] = conf.removeprefix("SLURM_CONF=")
    nodes = subprocess.run(["sinfo", "-h", "-N", "-o", "%N %t %c"], capture_output=True,
                           text=True, timeout=30)
    assert nodes.returncode == 0 and nodes.stdout.split()[1:] == ["idle", "2"], nodes
    yield started.stdout
    if started.stdout.startswith("started"):  # stop only what this session started
        subprocess.run(["sh", str(STOP)], capture_output=True, text=True, timeout=120)
    if before is None:
        os.environ.pop("SLURM_CONF", None)
    else:
        os.environ["SLURM_CONF"] = before


def run(scene: Path, out: Path, *extra, timeout=240):
    return workflow("run", scene, "--preset", "smoke", "--out", out, "--no-bars", *extra,
                    timeout=timeout)


def done_lines(stderr: str) -> dict[str, tuple[str, int, str]]:
    """case id -> (host, worker pid, Slurm job id) of each "done" line."""
    found = {}
    for line in stderr.splitlines():
        m = DONE.match(line)
        if m:
            found[m[1]] = (m[2], int(m[3]), m[4])
    return found


def submitted(stderr: str) -> list[str]:
    """The worker jobs a sweep says it submitted."""
    m = re.search(r"^slurm: submitted worker jobs? ([\d, ]+);", stderr, re.M)
    return m[1].replace(" ", "").split(",") if m else []


def job_state(job: str) -> str:
    from workflow.slurm_executor import job_states

    states = job_states([job])
    assert states is not None, "squeue did not answer"
    return states[job]


def same_case(a: Path, b: Path, case_id: str) -> None:
    """The case's summary (but its cost) and its output files are equal in a and b."""
    sa, sb = summary(a, case_id), summary(b, case_id)
    assert sa["status"] == sb["status"] == "completed"
    assert {k: v for k, v in sa.items() if k not in TIMING} == \
        {k: v for k, v in sb.items() if k not in TIMING}
    for name in ("in.lammps", "data.lammps", "walls.csv", "walls_raw.csv"):
        assert (a / case_id / name).read_bytes() == (b / case_id / name).read_bytes(), name


@pytest.fixture(scope="module")
def four(slurm, tmp_path_factory):
    where = tmp_path_factory.mktemp("slurm4")
    local = run(PAPER, where / "local", *SMOKE4, "--jobs", "2")
    assert local.returncode == 0, local.stdout + local.stderr
    result = run(PAPER, where / "slurm", *SMOKE4, *SLURM)
    assert result.returncode == 0, result.stdout + result.stderr
    return where / "local", where / "slurm", result


def test_slurm_sweep_gives_the_local_executors_results(four):
    local, out, result = four
    assert "4 of 4 cases completed (0 cached, 4 run), 0 failed" in result.stdout
    assert "on Slurm: 1 worker job of 2 CPUs (2 cases at a time each)" in result.stderr
    jobs = submitted(result.stderr)
    assert len(jobs) == 1
    for case_id in CASES4:
        same_case(local, out, case_id)
        assert min(summary(out, case_id)["hits"].values()) > 0
    assert summary(out, "CE0.05_CI0.5_seed1")["encounters"] > 100
    assert summary_rows(local) == summary_rows(out) and len(summary_rows(out)) == 4
    # each case ran on a dask worker inside the submitted job, on this host
    done = done_lines(result.stderr)
    assert sorted(done) == sorted(CASES4)
    assert {job for _, _, job in done.values()} == set(jobs)
    assert {host for host, _, _ in done.values()} == {os.uname().nodename.split(".")[0]}
    # the job's own log: its dask workers started and registered with the client's scheduler
    log = (out / ".slurm-logs" / f"rarefied-{jobs[0]}.err").read_text()
    assert log.count("Registered to:      tls://127.0.0.1:") == 2
    # the sweep's end cancelled its job; no temporary folder or session marker left
    assert job_state(jobs[0]) in ENDED
    assert sorted(p.name for p in out.iterdir()) == sorted(CASES4 + [".slurm-logs",
                                                                     "summary.csv"])


def test_second_slurm_run_is_cached_and_submits_no_job(four, tmp_path):
    out = tmp_path / "OUT"
    shutil.copytree(four[1], out)
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/*")}
    again = run(PAPER, out, *SMOKE4, *SLURM)
    assert again.returncode == 0, again.stderr
    assert "4 of 4 cases completed (4 cached, 0 run)" in again.stdout
    assert submitted(again.stderr) == [] and "slurm:" not in again.stderr
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/*")} == stamps


def test_scancel_mid_case_leaves_complete_folders_and_the_rerun_completes(slurm, tmp_path):
    sets = ["--set", "C_I=0", "--set", "duration=0.5,30"]
    short, long = "CE0.05_CI0_seed1_T0.5", "CE0.05_CI0_seed1_T30"
    out = tmp_path / "OUT"
    args = [sys.executable, "-m", "workflow", "run", str(TWO), "--preset", "smoke", "--out",
            str(out), "--no-bars", *sets, *SLURM]
    sweep = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    # the sweep's stderr as it comes: the short case counts as done once the sweep says so
    # (its summary.json alone is written before the sweep hears of it)
    err_lines: list[str] = []

    def read_stderr():
        for line in iter(sweep.stderr.readline, ""):
            err_lines.append(line)

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    tmp = out / f".tmp-{long}"
    # the short case done, the long one running (300000 steps: seconds)
    wait_until(sweep, lambda: any(DONE.match(line.rstrip("\n")) and line.startswith(f"done {short}:")
                                  for line in list(err_lines)) and
               (tmp / "progress.json").exists(), "the cases did not start in their Slurm job")
    assert processes_mentioning(str(tmp))  # the case's child runs in the job
    jobs = [p.stem.removeprefix("rarefied-") for p in (out / ".slurm-logs").glob("*.err")]
    assert len(jobs) == 1 and job_state(jobs[0]) == "RUNNING"
    cancel = subprocess.run(["scancel", jobs[0]], capture_output=True, text=True, timeout=30)
    assert cancel.returncode == 0, cancel.stderr
    # stdout here, stderr by the reader (communicate would read stderr too)
    stdout = sweep.stdout.read()
    sweep.wait(timeout=120)
    reader.join(timeout=30)
    stderr = "".join(err_lines)
    assert sweep.returncode == 1, stdout + stderr
    assert "Traceback" not in stderr
    assert f"FAILED {long}: the Slurm worker jobs ended before the case did ({jobs[0]} " \
           "CANCELLED" in stderr
    assert "1 of 2 cases completed (0 cached, 1 run), 1 failed" in stdout
    assert job_state(jobs[0]) == "CANCELLED"
    # nothing half-written: every case folder is complete (its summary.json written last)
    # and nothing of the long case runs on
    assert processes_mentioning(str(tmp)) == [] and not tmp.exists()
    assert sorted(p.name for p in out.iterdir()) == sorted([short, long, ".slurm-logs",
                                                            "summary.csv"])
    assert summary(out, short)["status"] == "completed"
    lost = summary(out, long)
    assert lost["status"] == "failed" and "CANCELLED" in lost["error"]
    assert not (out / long / "walls.csv").exists()
    assert [r["status"] for r in summary_rows(out)] == ["completed", "failed"]
    stamp = (out / short / "summary.json").stat().st_mtime_ns

    rerun = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=240)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert "2 of 2 cases completed (1 cached, 1 run), 0 failed" in rerun.stdout
    assert list(done_lines(rerun.stderr)) == [long]
    assert (out / short / "summary.json").stat().st_mtime_ns == stamp
    local = run(TWO, tmp_path / "local", *sets)
    assert local.returncode == 0, local.stderr
    assert summary(out, long)["steps"] == 300_000
    same_case(tmp_path / "local", out, long)


def test_slurm_scheduler_takes_only_tls_clients_with_its_credentials_on_the_loopback(
        four, tmp_path):
    out = tmp_path / "OUT"
    case_id = "CE0.05_CI0_seed1"
    args = [sys.executable, "-m", "workflow", "run", str(PAPER), "--preset", "smoke", "--out",
            str(out), "--no-bars", "--set", "C_E=0.05", "--set", "C_I=0", *SLURM]
    sweep = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    err = StderrReader(sweep)
    group = hold_case(sweep, out / f".tmp-{case_id}")
    try:
        m = err.find(r"^slurm: scheduler (tls://127\.0\.0\.1:(\d+)) \(TLS, this sweep's "
                     r"temporary credentials\); on the loopback: worker jobs on other nodes")
        assert m, err.lines
        address, port = m[1], int(m[2])
        # the scheduler and its HTTP server, in the sweep's process
        scheduler = listening_sockets([sweep.pid])
        assert ("127.0.0.1", port) in scheduler and len(scheduler) == 2, scheduler
        assert {ip for ip, _ in scheduler} == {"127.0.0.1"}
        # the job's dask workers (2 nannies, 2 workers, 2 HTTP servers), not the case's process
        (job,) = submitted("".join(err.lines))
        workers = [p for p in processes_mentioning("distributed.cli.dask_worker")
                   if environ(p).get("SLURM_JOB_ID") == job]
        pids = {q for p in workers for q in descendants(p) if os.getpgid(q) != group}
        in_job = listening_sockets(sorted(pids))
        assert len(in_job) == 6 and {ip for ip, _ in in_job} == {"127.0.0.1"}, in_job
        # the credentials the job's workers read: the sweep's user's alone
        argv = Path(f"/proc/{workers[0]}/cmdline").read_bytes().decode().split("\0")
        files = {argv[argv.index(flag) + 1] for flag in ("--tls-ca-file", "--tls-cert",
                                                        "--tls-key")}
        folder = Path(next(iter(files))).parent
        assert len(files) == 2 and {Path(f).parent for f in files} == {folder}
        assert folder.parent == REPO / ".dask-tls" and folder.stat().st_mode & 0o777 == 0o700
        assert {Path(f).stat().st_mode & 0o777 for f in files} == {0o600}
        said = strangers_refused(address)
    finally:
        os.killpg(group, signal.SIGCONT)
    stdout, stderr = finished_one_case(sweep, err)
    assert_turned_away(said)
    assert not folder.exists()  # the credentials went with the sweep
    # the sweep itself: the local executor's numbers (all but the cost and "swept")
    local = four[0]
    a, b = summary(local, case_id), summary(out, case_id)
    assert b["status"] == "completed" and min(b["hits"].values()) > 0
    assert {k: v for k, v in a.items() if k not in TIMING | {"swept"}} == \
        {k: v for k, v in b.items() if k not in TIMING | {"swept"}}
    for name in ("in.lammps", "data.lammps", "walls.csv", "walls_raw.csv"):
        assert (local / case_id / name).read_bytes() == (out / case_id / name).read_bytes()


def environ(pid: int) -> dict[str, str]:
    """The environment of a process (Linux /proc)."""
    raw = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(item.decode().split("=", 1) for item in raw if b"=" in item)


def test_a_case_of_a_cancelled_job_goes_to_the_other_job(slurm, tmp_path):
    # two jobs of 1 CPU each; the long case's job is cancelled: its case runs again on the
    # other job, and the sweep completes in one command
    sets = ["--set", "C_I=0", "--set", "duration=0.5,30"]
    short, long = "CE0.05_CI0_seed1_T0.5", "CE0.05_CI0_seed1_T30"
    out = tmp_path / "OUT"
    args = [sys.executable, "-m", "workflow", "run", str(TWO), "--preset", "smoke", "--out",
            str(out), "--no-bars", *sets, "--executor", "slurm", "--cores", "1", "--jobs", "2"]
    sweep = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    tmp = out / f".tmp-{long}"
    wait_until(sweep, lambda: (out / short / "summary.json").exists() and
               (tmp / "progress.json").exists(), "the cases did not start in their Slurm jobs")
    # the child of the long case: its job is the one of its worker (SLURM_JOB_ID inherited)
    (child,) = [pid for pid in processes_mentioning(str(tmp))
                if "workflow.runner" in Path(f"/proc/{pid}/cmdline").read_text()]
    job = environ(child)["SLURM_JOB_ID"]
    assert job_state(job) == "RUNNING"
    cancel = subprocess.run(["scancel", job], capture_output=True, text=True, timeout=30)
    assert cancel.returncode == 0, cancel.stderr
    stdout, stderr = sweep.communicate(timeout=180)
    assert sweep.returncode == 0, stdout + stderr
    assert "2 of 2 cases completed (0 cached, 2 run), 0 failed" in stdout
    jobs = submitted(stderr)
    assert len(jobs) == 2 and job in jobs
    (other,) = set(jobs) - {job}
    assert done_lines(stderr)[long][2] == other
    assert job_state(job) == "CANCELLED"
    assert summary(out, long)["steps"] == 300_000
    assert sorted(p.name for p in out.iterdir()) == sorted([short, long, ".slurm-logs",
                                                            "summary.csv"])


def test_interrupted_slurm_sweep_stops_its_case_and_cancels_its_job(slurm, tmp_path):
    out = tmp_path / "OUT"
    args = [sys.executable, "-m", "workflow", "run", str(TWO), "--preset", "smoke", "--out",
            str(out), "--no-bars", "--set", "C_I=0", "--set", "duration=300", *SLURM]
    sweep = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, preexec_fn=default_sigint)
    tmp = out / ".tmp-CE0.05_CI0_seed1"
    wait_for_progress(sweep, tmp)
    (job,) = [p.stem.removeprefix("rarefied-") for p in (out / ".slurm-logs").glob("*.err")]
    assert processes_mentioning(str(tmp)) and job_state(job) == "RUNNING"
    sweep.send_signal(signal.SIGINT)  # what Ctrl-C sends
    stdout, stderr = sweep.communicate(timeout=60)
    assert sweep.returncode == 130, stdout + stderr
    assert "interrupted: 1 running or waiting cases not run" in stderr
    assert "Traceback" not in stderr
    assert processes_mentioning(str(tmp)) == [] and not tmp.exists()
    assert not (out / "CE0.05_CI0_seed1").exists()
    assert job_state(job) in ENDED


def test_client_killed_outright_ends_its_worker_job_and_case(slurm, tmp_path):
    out = tmp_path / "OUT"
    args = [sys.executable, "-m", "workflow", "run", str(TWO), "--preset", "smoke", "--out",
            str(out), "--no-bars", "--set", "C_I=0", "--set", "duration=300", *SLURM]
    credentials = REPO / ".dask-tls"
    before = set(credentials.iterdir()) if credentials.exists() else set()
    client = subprocess.Popen(args, cwd=REPO, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    tmp = out / ".tmp-CE0.05_CI0_seed1"
    wait_for_progress(client, tmp)
    (job,) = [p.stem.removeprefix("rarefied-") for p in (out / ".slurm-logs").glob("*.err")]
    assert processes_mentioning(str(tmp)) and job_state(job) == "RUNNING"
    client.kill()  # kill -9: it cannot cancel its job
    client.wait()
    # nor remove its credentials (doc/scaling.md: delete the folder); this test does
    (left,) = set(credentials.iterdir()) - before
    shutil.rmtree(left)
    # the workers lose their scheduler and stop the case; the job script then ends
    # (3000000 steps would take minutes more)
    deadline = time.monotonic() + 90
    while processes_mentioning(str(tmp)) or tmp.exists() or job_state(job) not in ENDED:
        assert time.monotonic() < deadline, "the case or its job ran on after the client died"
        time.sleep(0.5)
    assert not (out / "CE0.05_CI0_seed1").exists()


def rank_processes(folder: Path) -> list[int]:
    """The ranks of a case: its Python processes (``-m workflow.runner FOLDER``), not the
    ``mpiexec`` that started them."""
    pids = []
    for pid in processes_mentioning(str(folder)):
        try:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"workflow.runner" in argv and not argv[0].endswith(b"mpiexec"):
            pids.append(pid)
    return pids


@pytest.mark.mpi
def test_a_case_on_two_ranks_runs_in_its_slurm_job(slurm, tmp_path):
    sets = ["--set", "C_E=0.05", "--set", "C_I=0.5", "--set", "duration=2"]
    case_id = "CE0.05_CI0.5_seed1"
    local = run(PAPER, tmp_path / "local", *sets)
    assert local.returncode == 0, local.stderr
    out = tmp_path / "OUT"
    args = [sys.executable, "-m", "workflow", "run", str(PAPER), "--preset", "smoke", "--out",
            str(out), "--no-bars", *sets, "--ranks", "2", *SLURM]
    sweep = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    # while the case runs (20000 steps: a second or two), its 2 ranks are processes of the job
    tmp = out / f".tmp-{case_id}"
    seen: dict[int, dict[str, str]] = {}
    while sweep.poll() is None and len(seen) < 2:
        for pid in rank_processes(tmp):
            try:
                seen.setdefault(pid, environ(pid))
            except OSError:  # it ended meanwhile
                pass
        time.sleep(0.05)
    stdout, stderr = sweep.communicate(timeout=180)
    assert sweep.returncode == 0, stdout + stderr
    assert "1 case at a time each" in stderr and "2 ranks each" in stderr
    (job,) = submitted(stderr)
    assert done_lines(stderr)[case_id][2] == job
    assert len(seen) == 2, f"the case's ranks were not seen running: {seen}"
    assert sorted(env["PMI_RANK"] for env in seen.values()) == ["0", "1"]
    assert {env["PMI_SIZE"] for env in seen.values()} == {"2"}
    assert {env["SLURM_JOB_ID"] for env in seen.values()} == {job}
    assert "2 by 1 by 1 MPI processor grid" in (out / case_id / "log.lammps").read_text()
    two, one = summary(out, case_id), summary(tmp_path / "local", case_id)
    assert two["ranks"] == 2 and one["ranks"] == 1
    assert two["code_version"] == one["code_version"] and two["steps"] == 20_000
    assert two["momentum_residual"] <= 1e-9
    assert two["encounters"] == one["encounters"] > 1000
    assert two["interacting_encounters"] == one["interacting_encounters"]
    assert two["hits"] == one["hits"]


@pytest.mark.parametrize("extra, expected", [
    (["--time", "soon"], "--time soon: not a Slurm time limit: allowed minutes, MM:SS"),
    (["--memory", "lots"], "--memory lots: not an amount of memory: allowed e.g. 2GB"),
    (["--cores", "3", "--ranks", "2"], "--cores 3 with --ranks 2: a job runs cores / ranks "
     "cases of 2 ranks each: allowed a multiple of 2"),
    (["--partition", "nowhere"], "--partition nowhere: no such Slurm partition: allowed debug"),
    # the node has 2 CPUs and 8 GB for Slurm (tests/slurm/start.sh): sbatch --test-only refuses
    (["--cores", "4"], "--executor slurm: Slurm refuses the worker job (allocation failure: "
     "Requested node configuration is not available): allowed --cores, --memory and --time "
     "that the partition grants"),
    (["--memory", "1TB"], "--executor slurm: Slurm refuses the worker job (allocation "
     "failure: Requested node configuration is not available)"),
    (["--scheduler", "tcp://127.0.0.1:8786"], "--scheduler tcp://127.0.0.1:8786: needs "
     "--executor dask"),
])
def test_bad_slurm_options_are_one_line_exit_2(slurm, tmp_path, extra, expected):
    out = tmp_path / "OUT"
    result = run(TWO, out, "--executor", "slurm", *extra, timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("error: ")
    assert expected in result.stderr and "Traceback" not in result.stderr
    assert not out.exists()


def test_slurm_options_without_executor_slurm_are_refused(tmp_path):
    out = tmp_path / "OUT"
    result = run(TWO, out, "--partition", "debug", timeout=60)
    assert result.returncode == 2
    assert result.stderr == "error: --partition debug: needs --executor slurm\n"
    assert not out.exists()


def test_executor_slurm_without_sbatch_is_one_line(tmp_path):
    # a machine without Slurm's commands: only the venv's bin on PATH
    env = dict(os.environ, PATH=str(Path(sys.executable).parent))
    out = tmp_path / "OUT"
    result = workflow("run", TWO, "--preset", "smoke", "--out", out, "--no-bars",
                      "--executor", "slurm", env=env, timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr == ("error: --executor slurm: sbatch not found: allowed on a machine "
                             "with Slurm's client commands (sbatch, squeue, scancel, sinfo)\n")
    assert not out.exists()


def test_slurm_job_script_runs_the_venv_in_the_checkout(tmp_path):
    """The worker job's script (generated, not submitted): the venv's Python, the checkout,
    the sweep's TLS credentials."""
    import dask
    import dask_jobqueue  # noqa: F401 (its defaults in dask's configuration before the set)

    from workflow.dask_executor import is_loopback
    from workflow.slurm_executor import SlurmOptions, make_cluster, temporary_credentials

    # what a user's dask configuration adds (~/.config/dask/jobqueue.yaml or DASK_JOBQUEUE__...)
    user = {"jobqueue.slurm.account": "myproject",
            "jobqueue.slurm.job-script-prologue": ["module load gcc"],
            "jobqueue.slurm.job-extra-directives": ["--constraint=amd"]}
    with dask.config.set(user), temporary_credentials() as security:
        folder = Path(security.tls_ca_file).parent
        assert folder.parent == REPO / ".dask-tls" and folder.stat().st_mode & 0o777 == 0o700
        assert {p.name: p.stat().st_mode & 0o777 for p in folder.iterdir()} == \
            {"cert.pem": 0o600, "key.pem": 0o600}
        cluster = make_cluster(SlurmOptions(partition="compute", time="2-00:00", cores=8,
                                            memory="16GB", jobs=3).checked(2), 2, tmp_path,
                               security)
        try:
            script = cluster.job_script()
            address = cluster.scheduler_address
        finally:
            cluster.close()
    assert not folder.exists()
    lines = script.splitlines()
    for line in ("#SBATCH -p compute", "#SBATCH -t 2-00:00", "#SBATCH --cpus-per-task=8",
                 f"#SBATCH -o {tmp_path}/.slurm-logs/%x-%j.out", f"cd {REPO}",
                 "export HYDRA_LAUNCHER=fork", "#SBATCH -A myproject",
                 "#SBATCH --constraint=amd", "module load gcc",
                 "export DASK_DISTRIBUTED__WORKER__HTTP__ROUTES='[]'"):
        assert line in lines, (line, script)
    assert lines.index("module load gcc") < lines.index(f"cd {REPO}")
    assert f"{sys.executable} -m distributed.cli.dask_worker" in script
    worker = script.splitlines()[-1].split()
    # 8 CPUs / 2 ranks: 4 cases at a time, a worker process of one thread each
    assert worker[worker.index("--nworkers") + 1] == "4"
    assert worker[worker.index("--nthreads") + 1] == "1"
    # TLS to the scheduler at the address of this host's name, with the sweep's files
    host = socket.gethostbyname(socket.gethostname())
    assert address.startswith(f"tls://{host}:") and address in worker
    assert worker[worker.index("--protocol") + 1] == "tls://"
    for flag, name in (("--tls-ca-file", "cert.pem"), ("--tls-cert", "cert.pem"),
                       ("--tls-key", "key.pem")):
        assert worker[worker.index(flag) + 1] == str(folder / name)
    # a scheduler on the loopback: its workers (on this node) listen there too
    if is_loopback(host):
        assert worker[worker.index("--host") + 1] == host
        assert worker[worker.index("--dashboard-address") + 1] == f"{host}:0"
    else:
        assert "--host" not in worker


def test_slurm_scheduler_listens_on_the_interface_the_user_configures(tmp_path):
    import dask
    import dask_jobqueue  # noqa: F401

    from workflow.slurm_executor import SlurmOptions, make_cluster, temporary_credentials

    options = SlurmOptions().checked(1)
    for config, flags in (({"jobqueue.slurm.interface": "lo"}, ["--interface", "lo"]),
                          ({"jobqueue.slurm.scheduler-options": {"interface": "lo"}}, [])):
        with dask.config.set(config), temporary_credentials() as security:
            cluster = make_cluster(options, 1, tmp_path, security)
            try:
                address, script = cluster.scheduler_address, cluster.job_script()
                listening = listening_sockets([os.getpid()])
            finally:
                cluster.close()
        assert address.startswith("tls://127.0.0.1:"), (config, address)
        port = int(address.rsplit(":", 1)[1])
        assert ("127.0.0.1", port) in listening and ("0.0.0.0", port) not in listening
        worker = script.splitlines()[-1].split()
        assert "--host" not in worker  # the user's configuration decides
        assert all(f in worker for f in flags) and ("--interface" in worker) == bool(flags)


def test_a_host_name_without_address_is_one_line_synthetic(monkeypatch):
    """No interface configured and this host's name resolves to nothing (the resolver made
    to fail: no name is looked up): the one-line error, through the cluster's set-up."""
    import dask_jobqueue  # noqa: F401

    from workflow import slurm_executor

    def unresolved(name):
        raise socket.gaierror(socket.EAI_NONAME, "Name or service not known")

    monkeypatch.setattr(slurm_executor.socket, "gethostbyname", unresolved)
    with pytest.raises(slurm_executor.ExecutorError) as err:
        slurm_executor.SlurmBackend._cluster_or_error(slurm_executor.scheduler_listen)
    assert str(err.value) == (
        f"--executor slurm: this host's name {socket.gethostname()} has no address for the "
        "scheduler: allowed dask's jobqueue.slurm.interface (e.g. ib0) or "
        "jobqueue.slurm.scheduler-options {host: ADDRESS} (doc/scaling.md)")


def test_job_states_says_ended_for_a_forgotten_job_and_unknown_without_an_answer(
        slurm, monkeypatch):
    from workflow import slurm_executor

    assert slurm_executor.job_states(["999999999"]) == {"999999999": "ENDED"}
    # the controller cannot be asked (squeue looks for it until its time is up): unknown,
    # so no case is failed for it
    monkeypatch.setenv("SLURM_CONF", "/nonexistent/slurm.conf")
    monkeypatch.setattr(slurm_executor, "COMMAND_TIMEOUT", 2)
    assert slurm_executor.job_states(["999999999"]) is None
