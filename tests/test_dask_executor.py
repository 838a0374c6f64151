"""The Dask executor on a real dask.distributed LocalCluster: the local executor's results.

A ``LocalCluster(n_workers=2, threads_per_worker=1, processes=True)`` on
127.0.0.1 is started in this process; ``python -m workflow run ... --executor
dask --scheduler ADDRESS`` runs the two smoke cases of tests/golden/two_cases.toml
(5000 steps each, the real LAMMPS and plugin) as tasks on its workers. The
tests check that the case folders, walls.csv and summary.csv are those of the
local executor, that the tasks ran on the cluster's workers (one of them on 2
MPI ranks), that a second run
is cached (no task submitted), that a lost case is rerun alone, that a failed
case is reported as the local executor reports it, that an interrupted sweep
leaves no case behind and resumes, that a client killed outright (kill -9)
takes its running case with it, and that bad executor options are one line
with exit status 2.

Who may connect: the LocalCluster that ``--executor dask`` starts without
``--scheduler`` is watched while its case is held (SIGSTOP of the case's
process group): every socket its processes listen on is on 127.0.0.1 (read
from /proc/net/tcp and tcp6), its HTTP servers serve nothing, and clients
without the sweep's credentials (plain tcp://, tls:// without certificates,
tls:// with a certificate of their own), each a process of its own, are
refused; then the sweep ends with the local executor's numbers. A user's own
TLS scheduler is reached with the user's dask configuration.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from process_support import (default_sigint, descendants, listening_sockets,
                             processes_mentioning, wait_for_progress, wait_until)

pytestmark = pytest.mark.lammps

REPO = Path(__file__).resolve().parent.parent
SCENE = REPO / "tests" / "golden" / "two_cases.toml"
CASES = ["CE0.05_CI0.5_seed1", "CE0.05_CI0_seed1"]
# what differs from run to run: the cost of the run
TIMING = {"wall_seconds", "steps_per_second"}


def workflow(*args, timeout=240, env=None):
    return subprocess.run([sys.executable, "-m", "workflow", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout, env=env)


def smoke(out: Path, *extra, **kw):
    return workflow("run", SCENE, "--preset", "smoke", "--out", out, "--no-bars", *extra, **kw)


def summary(out: Path, case_id: str) -> dict:
    return json.loads((out / case_id / "summary.json").read_text())


def summary_rows(out: Path) -> list[dict]:
    with (out / "summary.csv").open(newline="") as fh:
        return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(fh)]


#: a client of someone without the sweep's credentials, in a process of its own: argv
#: ADDRESS and "none" (dask's default configuration: no certificates) or "own" (a self-signed
#: certificate of its own); exit status 0 and "refused: ..." if it can neither connect nor
#: run a task, 1 if a task ran
STRANGER = """
import sys
from distributed import Client
from distributed.security import Security
address, credentials = sys.argv[1:]
try:
    client = Client(address, timeout="10s",
                    security=Security.temporary() if credentials == "own" else None)
    print("connected; a task gave", client.submit(sum, [1, 2]).result(timeout=20))
except Exception as err:
    print("refused:", type(err).__name__, " ".join(str(err).split()))
    sys.exit(0)
sys.exit(1)
"""


def strangers_refused(address: str) -> list[str]:
    """What three strangers' clients of the scheduler ``address`` (``tls://host:port``) say:
    plain tcp:// to its port, tls:// without certificates, tls:// with their own; each must
    be refused (this asserts it)."""
    hostport = address.split("://", 1)[1]
    env = {k: v for k, v in os.environ.items() if not k.startswith("DASK_")}
    tries = [(f"tcp://{hostport}", "none"), (address, "none"), (address, "own")]
    procs = [subprocess.Popen([sys.executable, "-c", STRANGER, a, c], stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True, env=env) for a, c in tries]
    said = []
    for (a, c), proc in zip(tries, procs):
        out, _ = proc.communicate(timeout=60)
        assert proc.returncode == 0 and "refused:" in out, (a, c, out)
        said.append(out.strip().splitlines()[-1])
    return said


def finished_one_case(sweep: subprocess.Popen, err: "StderrReader") -> tuple[str, str]:
    """The stdout and stderr of a one-case sweep let go after :func:`hold_case`, which must
    end completed (this asserts it)."""
    stdout = sweep.stdout.read()
    sweep.wait(timeout=120)
    stderr = err.text()
    assert sweep.returncode == 0, stdout + stderr
    assert "1 of 1 cases completed (0 cached, 1 run), 0 failed" in stdout
    return stdout, stderr


def assert_turned_away(said: list[str]) -> None:
    """Each stranger of :func:`strangers_refused` reached the scheduler and was turned away:
    its plain connection reset, its client without certificates unable to start, its own
    certificate refused in the TLS handshake."""
    assert "ConnectionResetError" in said[0] and "TLS expects a `ssl_context`" in said[1]
    assert "TLS certificate does not match" in said[2], said


def hold_case(parent: subprocess.Popen, case_tmp: Path) -> int:
    """Wait until the case of ``case_tmp`` runs, then stop its process group (SIGSTOP), so the
    sweep cannot end while it is looked at; the group's id (SIGCONT it)."""
    wait_until(parent, lambda: any(b"workflow.runner" in Path(f"/proc/{p}/cmdline").read_bytes()
                                   for p in processes_mentioning(str(case_tmp))),
               f"no child runs in {case_tmp}")
    (group,) = {os.getpgid(p) for p in processes_mentioning(str(case_tmp))}
    os.killpg(group, signal.SIGSTOP)
    return group


def http_answer(port: int) -> str:
    """What a plain HTTP GET of dask's identity page on 127.0.0.1:port gives."""
    import urllib.error
    import urllib.request

    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/identity.json",
                                    timeout=10) as r:
            return f"HTTP {r.status}"
    except urllib.error.HTTPError as err:
        return f"HTTP {err.code}"
    except (OSError, ValueError) as err:  # a TLS listener: no HTTP answer
        return f"no HTTP ({type(err).__name__})"


class StderrReader:
    """The lines a process writes to its stderr, as they come (a thread)."""

    def __init__(self, proc: subprocess.Popen):
        import threading

        self.lines: list[str] = []
        self.thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self.thread.start()

    def _read(self, proc):
        for line in iter(proc.stderr.readline, ""):
            self.lines.append(line)

    def find(self, pattern: str):
        import re

        for line in list(self.lines):
            m = re.search(pattern, line)
            if m:
                return m
        return None

    def text(self) -> str:
        self.thread.join(timeout=30)
        return "".join(self.lines)


def case_tasks(cluster) -> int:
    """Case tasks the scheduler has seen go to memory (finished) so far."""
    return sum(tp.state_counts.get("memory", 0)
               for name, tp in cluster.scheduler.task_prefixes.items()
               if name.startswith("rarefied-case"))


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as c:
        yield c


@pytest.fixture(scope="module")
def both(cluster, tmp_path_factory):
    where = tmp_path_factory.mktemp("executors")
    local = smoke(where / "local", "--jobs", "2")
    assert local.returncode == 0, local.stdout + local.stderr
    before = case_tasks(cluster)
    dask = smoke(where / "dask", "--executor", "dask", "--scheduler", cluster.scheduler_address)
    assert dask.returncode == 0, dask.stdout + dask.stderr
    assert case_tasks(cluster) - before == 2
    return where / "local", where / "dask", dask


def test_dask_cases_give_the_local_executors_results(both, cluster):
    local, out, result = both
    assert "2 of 2 cases completed (0 cached, 2 run), 0 failed" in result.stdout
    assert "warning:" not in result.stderr  # plain tcp://, but to the loopback
    assert sorted(p.name for p in out.iterdir()) == sorted(CASES + ["summary.csv"])
    for case_id in CASES:
        a, b = summary(local, case_id), summary(out, case_id)
        assert a["status"] == b["status"] == "completed"
        assert b["steps"] == 5000 and min(b["hits"].values()) > 0
        assert {k: v for k, v in a.items() if k not in TIMING} == \
            {k: v for k, v in b.items() if k not in TIMING}
        for name in ("in.lammps", "data.lammps", "walls.csv", "walls_raw.csv",
                     "dump.lammpstrj"):
            assert (local / case_id / name).read_bytes() == (out / case_id / name).read_bytes()
    assert summary(out, "CE0.05_CI0.5_seed1")["encounters"] > 100
    assert summary_rows(local) == summary_rows(out) and len(summary_rows(out)) == 2
    # each case ran in a worker process of this cluster ("done ... [worker host:pid]")
    pids = {str(w.pid) for w in cluster.scheduler.workers.values()}
    for case_id in CASES:
        line = next(ln for ln in result.stderr.splitlines() if ln.startswith(f"done {case_id}:"))
        host, _, pid = line.rsplit("[worker ", 1)[1].rstrip("]").rpartition(":")
        assert host == socket.gethostname() and pid in pids
    assert not list(out.glob(".*"))  # no temporary folder, no session marker left


def test_second_dask_run_is_cached_and_a_lost_case_is_rerun_alone(both, cluster, tmp_path):
    out = tmp_path / "OUT"
    shutil.copytree(both[1], out)
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/*")}
    tasks = case_tasks(cluster)
    again = smoke(out, "--executor", "dask", "--scheduler", cluster.scheduler_address)
    assert again.returncode == 0, again.stderr
    assert "2 of 2 cases completed (2 cached, 0 run)" in again.stdout
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/*")} == stamps
    assert case_tasks(cluster) == tasks

    # a sweep killed during a case leaves only its temporary folder, never a result
    shutil.rmtree(out / "CE0.05_CI0.5_seed1")
    stale = out / ".tmp-CE0.05_CI0.5_seed1"
    stale.mkdir()
    (stale / "walls_raw.csv").write_text("step,time\n0,0\n")
    resumed = smoke(out, "--executor", "dask", "--scheduler", cluster.scheduler_address)
    assert resumed.returncode == 0, resumed.stderr
    assert "2 of 2 cases completed (1 cached, 1 run)" in resumed.stdout
    assert case_tasks(cluster) == tasks + 1
    assert not stale.exists()
    kept = [p for p in stamps if p.parent.name == "CE0.05_CI0_seed1"]
    assert all(p.stat().st_mtime_ns == stamps[p] for p in kept)
    assert summary(out, "CE0.05_CI0.5_seed1") == {**summary(both[0], "CE0.05_CI0.5_seed1"),
                                                 **{k: summary(out, "CE0.05_CI0.5_seed1")[k]
                                                    for k in TIMING}}


@pytest.mark.mpi
def test_a_task_runs_its_case_on_two_mpi_ranks(both, cluster, tmp_path):
    out = tmp_path / "OUT"
    result = smoke(out, "--set", "C_I=0.5", "--ranks", "2", "--executor", "dask",
                   "--scheduler", cluster.scheduler_address)
    assert result.returncode == 0, result.stdout + result.stderr
    case_id = "CE0.05_CI0.5_seed1"
    assert "2 by 1 by 1 MPI processor grid" in (out / case_id / "log.lammps").read_text()
    two, one = summary(out, case_id), summary(both[0], case_id)
    assert two["ranks"] == 2 and one["ranks"] == 1
    assert two["code_version"] == one["code_version"]
    assert two["momentum_residual"] <= 1e-9
    assert two["encounters"] == one["encounters"] > 100
    assert two["interacting_encounters"] == one["interacting_encounters"]
    assert two["hits"] == one["hits"]


def test_failed_case_is_reported_as_by_the_local_executor(cluster, tmp_path):
    # v0 = 1e6: atoms cross the box in one step and LAMMPS stops with "Lost atoms"
    sets = ["--set", "C_I=0", "--set", "particles.v0=1,1e6"]
    local = smoke(tmp_path / "local", *sets)
    dask = smoke(tmp_path / "dask", *sets, "--executor", "dask", "--scheduler",
                 cluster.scheduler_address)
    failed_id = "CE0.05_CI0_seed1_v01e+06"
    for result, out in ((local, tmp_path / "local"), (dask, tmp_path / "dask")):
        assert result.returncode == 1
        assert "1 of 2 cases completed (0 cached, 1 run), 1 failed" in result.stdout
        assert f"FAILED {failed_id}: ERROR: Lost atoms" in result.stderr
        assert f"failed: {failed_id}" in result.stderr
        assert [r["status"] for r in summary_rows(out)] == ["completed", "failed"]
    a, b = summary(tmp_path / "local", failed_id), summary(tmp_path / "dask", failed_id)
    assert b["status"] == "failed" and "Lost atoms" in b["error"]
    assert "ERROR: Lost atoms" in b["log_tail"]
    assert {k: v for k, v in a.items() if k != "log_tail"} == \
        {k: v for k, v in b.items() if k != "log_tail"}
    assert a["log_tail"].splitlines()[-1] == b["log_tail"].splitlines()[-1]
    assert summary(tmp_path / "dask", "CE0.05_CI0_seed1_v01")["status"] == "completed"




def test_interrupted_dask_sweep_stops_its_case_and_the_rerun_computes_only_it(cluster,
                                                                                 tmp_path):
    out = tmp_path / "OUT"
    args = [sys.executable, "-m", "workflow", "run", str(SCENE), "--preset", "smoke", "--out",
            str(out), "--no-bars", "--set", "C_I=0", "--set", "duration=0.5,20",
            "--executor", "dask", "--scheduler", cluster.scheduler_address]
    parent = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, preexec_fn=default_sigint)
    long_tmp = out / ".tmp-CE0.05_CI0_seed1_T20"
    wait_for_progress(parent, long_tmp)
    parent.send_signal(signal.SIGINT)  # what Ctrl-C sends
    stdout, stderr = parent.communicate(timeout=60)
    assert parent.returncode == 130, stdout + stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert not (out / "CE0.05_CI0_seed1_T20").exists() and not long_tmp.exists()
    # the worker stopped the case's child: no process runs in its folder
    assert processes_mentioning(str(long_tmp)) == []
    short = out / "CE0.05_CI0_seed1_T0.5" / "summary.json"
    stamp = short.stat().st_mtime_ns if short.exists() else None

    rerun = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=240)
    assert rerun.returncode == 0, rerun.stderr
    assert summary(out, "CE0.05_CI0_seed1_T20")["steps"] == 200_000
    if stamp is not None:  # the short case had finished before the interrupt: kept
        assert "2 of 2 cases completed (1 cached, 1 run)" in rerun.stdout
        assert short.stat().st_mtime_ns == stamp


def test_client_killed_outright_takes_its_running_case_with_it(cluster, tmp_path):
    out = tmp_path / "OUT"
    args = [sys.executable, "-m", "workflow", "run", str(SCENE), "--preset", "smoke", "--out",
            str(out), "--no-bars", "--set", "C_I=0", "--set", "duration=50",
            "--executor", "dask", "--scheduler", cluster.scheduler_address]
    client = subprocess.Popen(args, cwd=REPO, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    tmp = out / ".tmp-CE0.05_CI0_seed1"
    wait_for_progress(client, tmp)
    assert processes_mentioning(str(tmp))  # the case's child runs on the worker
    client.kill()  # kill -9: no chance to stop anything itself
    client.wait()
    # the scheduler cancels the lost client's task; the worker stops the child and
    # removes its folder (50 time units would take seconds more)
    deadline = time.monotonic() + 30
    while processes_mentioning(str(tmp)) or tmp.exists():
        assert time.monotonic() < deadline, "the case ran on after its client was killed"
        time.sleep(0.1)
    assert not (out / "CE0.05_CI0_seed1").exists()


def test_dask_without_scheduler_starts_a_tls_cluster_on_the_loopback_only(both, tmp_path):
    out = tmp_path / "OUT"
    args = [sys.executable, "-m", "workflow", "run", str(SCENE), "--preset", "smoke", "--out",
            str(out), "--no-bars", "--set", "C_I=0", "--executor", "dask", "--jobs", "1"]
    sweep = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    err = StderrReader(sweep)
    group = hold_case(sweep, out / ".tmp-CE0.05_CI0_seed1")
    try:
        m = err.find(r"on a local dask cluster of 1 workers at (tls://127\.0\.0\.1:(\d+)),")
        assert m, err.lines
        address, port = m[1], int(m[2])
        # the sweep's processes (the scheduler and a nanny in it, the worker below), not the
        # case's own
        pids = [p for p in descendants(sweep.pid) if os.getpgid(p) != group]
        listening = listening_sockets(pids)
        assert ("127.0.0.1", port) in listening
        # scheduler, nanny, worker, and the scheduler's and the worker's HTTP servers
        assert len(listening) == 5 and {ip for ip, _ in listening} == {"127.0.0.1"}, listening
        answers = {p: http_answer(p) for _, p in listening}
        assert sorted(a for a in answers.values() if a.startswith("HTTP")) == \
            ["HTTP 404", "HTTP 404"], answers
        assert answers[port].startswith("no HTTP")
        said = strangers_refused(address)
    finally:
        os.killpg(group, signal.SIGCONT)
    stdout, stderr = finished_one_case(sweep, err)
    assert_turned_away(said)
    assert stderr.count("TLS handshake failed with remote") >= 2, stderr
    # the sweep itself: the local executor's numbers (all but the cost and "swept", what the
    # sweep varied: C_I in the two-case sweep, nothing in this one of --set C_I=0)
    a, b = summary(both[0], "CE0.05_CI0_seed1"), summary(out, "CE0.05_CI0_seed1")
    assert b["status"] == "completed" and b["momentum_residual"] <= 1e-9
    assert (a["swept"], b["swept"]) == ({"C_I": 0.0}, {}) and min(b["hits"].values()) > 0
    assert {k: v for k, v in a.items() if k not in TIMING | {"swept"}} == \
        {k: v for k, v in b.items() if k not in TIMING | {"swept"}}
    assert (both[0] / "CE0.05_CI0_seed1" / "walls.csv").read_bytes() == \
        (out / "CE0.05_CI0_seed1" / "walls.csv").read_bytes()


# the HTTP server of this second scheduler takes another port than the module's cluster's
@pytest.mark.filterwarnings("ignore:Port 8787 is already in use")
def test_a_users_tls_scheduler_is_reached_with_the_users_dask_configuration(both, tmp_path):
    from distributed import LocalCluster
    from distributed.security import Security

    made = Security.temporary()
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    cert.write_text(made.tls_scheduler_cert)
    key.write_text(made.tls_scheduler_key)
    files = {f"tls_{role}_{part}": str(path) for role in ("scheduler", "worker", "client")
             for part, path in (("cert", cert), ("key", key))}
    security = Security(require_encryption=True, tls_ca_file=str(cert), **files)
    # what doc/scaling.md tells a user to set (here as variables, not ~/.config/dask)
    mine = dict(os.environ, DASK_DISTRIBUTED__COMM__REQUIRE_ENCRYPTION="True",
                DASK_DISTRIBUTED__COMM__TLS__CA_FILE=str(cert),
                DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT=str(cert),
                DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY=str(key),
                DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="5s")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      protocol="tls://", security=security, dashboard_address=None) as c:
        assert c.scheduler_address.startswith("tls://127.0.0.1:")
        ok = smoke(tmp_path / "OUT", "--set", "C_I=0", "--executor", "dask", "--scheduler",
                   c.scheduler_address, env=mine)
        without = {k: v for k, v in mine.items() if "__TLS__" not in k}
        refused = smoke(tmp_path / "other", "--set", "C_I=0", "--executor", "dask",
                        "--scheduler", c.scheduler_address, env=without, timeout=60)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert f"on the dask scheduler {c.scheduler_address} (1 workers now)" in ok.stderr
    assert "warning:" not in ok.stderr
    a, b = summary(both[0], "CE0.05_CI0_seed1"), summary(tmp_path / "OUT", "CE0.05_CI0_seed1")
    assert b["status"] == "completed" and min(b["hits"].values()) > 0
    assert {k: v for k, v in a.items() if k not in TIMING | {"swept"}} == \
        {k: v for k, v in b.items() if k not in TIMING | {"swept"}}
    # without the user's certificates: one line, nothing written
    assert refused.returncode == 2, refused.stdout + refused.stderr
    assert refused.stderr.startswith(f"error: --scheduler {c.scheduler_address}: cannot "
                                     "connect") and refused.stderr.count("\n") == 1
    assert not (tmp_path / "other").exists()


def test_plain_tcp_to_another_host_is_warned_about_synthetic():
    """The warning's rule on addresses alone (no scheduler: a test connects to the loopback
    only)."""
    from workflow.dask_executor import is_loopback, plain_tcp_warning

    for quiet in ("tcp://127.0.0.1:8786", "127.0.0.1:8786", "tcp://localhost:8786",
                  "tcp://[::1]:8786", "tcp://127.0.1.1:8786", "tls://192.0.2.7:8786",
                  "inproc://192.0.2.7/1/2", f"tcp://{socket.gethostname()}:8786"
                  if is_loopback(socket.gethostname()) else "tls://x:1"):
        assert plain_tcp_warning(quiet, quiet) is None, quiet
    for loud, host in (("tcp://192.0.2.7:8786", "192.0.2.7"), ("192.0.2.7:8786", "192.0.2.7"),
                       ("tcp://[2001:db8::1]:8786", "2001:db8::1"),
                       ("tcp://0.0.0.0:8786", "0.0.0.0")):
        line = plain_tcp_warning(loud, "sched.json")
        assert line.startswith(f"warning: --scheduler sched.json: plain tcp:// to {host}, "
                               "unencrypted and without authentication"), line
        assert "\n" not in line and "doc/scaling.md" in line


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("extra, expected", [
    (["--scheduler", "tcp://127.0.0.1:8786"], "--scheduler tcp://127.0.0.1:8786: needs "
     "--executor dask"),
    (["--executor", "dask", "--scheduler", "tcp://127.0.0.1:8786", "--jobs", "2"],
     "--jobs 2 with --scheduler: the cluster's workers decide"),
    (["--executor", "spark"], "argument --executor: invalid choice: 'spark'"),
    (["--executor", "dask", "--scheduler", "nowhere/scheduler.json"],
     "--scheduler nowhere/scheduler.json: no such scheduler file"),
    (["--executor", "dask", "--scheduler", "PORT"], "cannot connect"),
])
def test_bad_executor_options_are_one_line_exit_2(tmp_path, extra, expected):
    extra = [f"tcp://127.0.0.1:{_free_port()}" if e == "PORT" else e for e in extra]
    out = tmp_path / "OUT"
    env = dict(__import__("os").environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="1s")
    result = smoke(out, *extra, env=env, timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("error: ")
    assert expected in result.stderr and "Traceback" not in result.stderr
    assert not out.exists()
