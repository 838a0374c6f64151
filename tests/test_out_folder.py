"""An output folder belongs to its work: another scene, preset or setting is refused in one
line and the folder's completed cases stay as they are; the same scene after a code change is
computed again and what it replaces is kept (doc/guarantees.md, "Reruns").

Real sweeps (``python -m workflow run``, the real LAMMPS and plugin), one short case each.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
CASE = "CE0_CI0.5_seed1"
ONE_CASE = ["--set", "C_E=0", "--set", "C_I=0.5", "--set", "seed=1"]

pytestmark = pytest.mark.lammps


def sweep(out: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "workflow", "run", "scenes/paper.toml", *args,
                           "--out", str(out), "--no-bars"], cwd=REPO, capture_output=True,
                          text=True, timeout=300)


def record(out: Path) -> dict[str, bytes]:
    """Every file of every case folder of OUT, by path: the folder's record."""
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and p.parent != out}


@pytest.fixture
def smoke_out(tmp_path):
    """OUT with the paper scene's (C_E, C_I) = (0, 0.5) case of the smoke preset, N = 400."""
    out = tmp_path / "OUT"
    first = sweep(out, "--preset", "smoke", *ONE_CASE)
    assert first.returncode == 0, first.stderr
    summary = json.loads((out / CASE / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["N"] == 400
    return out


def refused(run: subprocess.CompletedProcess) -> str:
    assert run.returncode == 2, run.stdout + run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr
    assert "Traceback" not in run.stderr
    return lines[0]


def test_other_grid_in_the_same_out_is_refused_and_the_case_kept(smoke_out):
    before = record(smoke_out)
    # the same case id with N = 100, and a case of its own with N = 100
    for seed in ("1", "7"):
        line = refused(sweep(smoke_out, "--preset", "smoke", "--set", "C_E=0", "--set",
                             "C_I=0.5", "--set", f"seed={seed}", "--set",
                             "particles.grid=[10,10]"))
        assert "N = 400" in line and "N = 100" in line and "--out" in line, line
    assert record(smoke_out) == before
    assert not (smoke_out / "CE0_CI0.5_seed7").exists()


def test_other_preset_in_the_same_out_is_refused_and_the_case_kept(tmp_path):
    # a paper-preset case (dt = 1e-5, shortened to 0.1 time units), then make run's preset
    out = tmp_path / "OUT"
    first = sweep(out, "--preset", "paper", *ONE_CASE, "--set", "duration=0.1",
                  "--set", "outputs.dumps.interval=0.01")
    assert first.returncode == 0, first.stderr
    before = record(out)
    assert json.loads((out / CASE / "summary.json").read_text())["preset"] == "paper"
    line = refused(sweep(out, "--preset", "exact", "--protocol", "decisive", "--set",
                         "C_E=0", "--set", "C_I=0.5"))
    assert "preset paper" in line and "preset = exact" in line, line
    assert record(out) == before
    # another scene (its own name) is refused the same way
    scene = tmp_path / "mine.toml"
    scene.write_text((REPO / "scenes/paper.toml").read_text().replace('name = "paper"',
                                                                       'name = "mine"'))
    run = subprocess.run([sys.executable, "-m", "workflow", "run", str(scene), "--preset",
                          "paper", *ONE_CASE, "--set", "duration=0.1", "--set",
                          "outputs.dumps.interval=0.01", "--out", str(out), "--no-bars"],
                         cwd=REPO, capture_output=True, text=True, timeout=300)
    line = refused(run)
    assert "'paper'" in line and "scene = mine" in line, line
    assert record(out) == before


def test_same_scene_after_a_code_change_is_recomputed_and_the_old_case_kept(smoke_out):
    # the folder's record as other code would have written it: another code_version and
    # cache key (the test edits the record; the rerun is real)
    path = smoke_out / CASE / "summary.json"
    data = json.loads(path.read_text())
    ours = data["code_version"]
    data["code_version"], data["cache_key"] = "0123456789abcdef", "other-code"
    path.write_text(json.dumps(data))
    before = {p.name: p.read_bytes() for p in (smoke_out / CASE).iterdir()}
    again = sweep(smoke_out, "--preset", "smoke", *ONE_CASE)
    assert again.returncode == 0, again.stderr
    assert "1 completed case made by other code (code_version 0123456789abcdef; this one is " \
           f"{ours})" in again.stderr, again.stderr
    assert "1 of 1 cases completed (0 cached, 1 run)" in again.stdout
    kept = smoke_out / "replaced" / "0123456789abcdef" / CASE
    assert {p.name: p.read_bytes() for p in kept.iterdir()} == before
    new = json.loads(path.read_text())
    assert new["status"] == "completed" and new["code_version"] == ours
    # the kept folder is not a case of OUT: summary.csv has one row
    rows = (smoke_out / "summary.csv").read_text().strip().splitlines()
    assert len(rows) == 2, rows
    # and the rerun of the same command computes nothing
    third = sweep(smoke_out, "--preset", "smoke", *ONE_CASE)
    assert third.returncode == 0 and "(1 cached, 0 run)" in third.stdout, third.stdout
