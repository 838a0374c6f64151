"""python -m studies r2-sensitivity on a small real run (exact preset, real LAMMPS and plugin).

Two seeds at C_I = 0.3 and 0.7 (C_E = 0), 40 time units, snapshots every
1.0 over 20-40: the CSV and the section, the base reading equal to the R^2
the analysis gives each case, and the one-line errors of the command.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from process_support import run_sweep

from analysis.case import analyse_case
from analysis.io import case_folders

REPO = Path(__file__).resolve().parent.parent


def studies_cli(*args):
    return subprocess.run([sys.executable, "-m", "studies", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return run_sweep(tmp_path_factory.mktemp("r2") / "OUT", "--preset", "exact",
                     "--set", "C_E=0", "--set", "C_I=0.3,0.7", "--set", "seed=1,2",
                     "--set", "duration=40")


@pytest.mark.lammps
def test_r2_sensitivity_command_on_real_run(out):
    res = studies_cli("r2-sensitivity", str(out), "--quiet")
    assert res.returncode == 0, res.stderr
    rows = list(csv.DictReader((out / "r2_sensitivity.csv").open()))
    base = {float(r["C_I"]): r for r in rows if r["aspect"] == "base"}
    assert sorted(base) == [0.3, 0.7]
    for ci, row in base.items():
        cases = [analyse_case(f, n_null=0, write=False) for f in case_folders(out)
                 if f"_CI{ci:g}_" in f.name]
        assert len(cases) == 2 and all(c.velocity.n_frames == 21 for c in cases)
        # the base reading is the analysis's own R^2 of each case
        assert float(row["r2"]) == pytest.approx(np.mean([c.value("mb.r2") for c in cases]),
                                                 abs=1e-12)
        assert int(row["cases"]) == 2 and float(row["r2_lo"]) < float(row["r2_hi"])
        assert 0.9 < float(row["r2_perfect_mb"]) <= 1.0
    # one snapshot is noisier than all 21 pooled; the dumps do not cover 0-40
    single = [r for r in rows if r["reading"].startswith("1 (each alone")]
    assert all(float(s["r2"]) < float(base[float(s["C_I"])]["r2"]) for s in single)
    assert all(r["r2"] == "" for r in rows if r["aspect"] == "window")
    md = (out / "r2_sensitivity.md").read_text()
    assert md.startswith("## R^2 at C_I = 0.3") and "Readings giving about 0.98" in md


@pytest.mark.lammps
def test_r2_sensitivity_bad_input(out, tmp_path):
    missing = studies_cli("r2-sensitivity", str(tmp_path / "nope"))
    assert missing.returncode == 2 and "does not exist" in missing.stderr
    assert len(missing.stderr.strip().splitlines()) == 1
    empty = tmp_path / "empty"
    (empty / "x").mkdir(parents=True)
    res = studies_cli("r2-sensitivity", str(empty))
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "C_I = 0.3, 0.5 or 0.7" in res.stderr
