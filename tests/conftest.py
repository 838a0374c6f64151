"""Fixtures shared by several test files."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from process_support import run_sweep

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def reported_smoke_run(tmp_path_factory):
    """A real smoke run, reported as ``make run`` does: two seeds of (C_E, C_I) = (0.05, 0.5).

    ``python -m workflow run scenes/paper.toml --preset smoke`` with videos asked for
    (``outputs.video = true``), then ``python -m report``.

    Returns
    -------
    (Path, str)
        OUT and the report's standard output.
    """
    out = run_sweep(tmp_path_factory.mktemp("smoke") / "OUT", "--preset", "smoke",
                    "--set", "C_E=0.05", "--set", "C_I=0.5", "--set", "seed=1,2",
                    "--set", "outputs.video=true", timeout=300)
    report = subprocess.run([sys.executable, "-m", "report", str(out), "--quiet",
                             "--null-draws", "50"], cwd=REPO, capture_output=True, text=True,
                            timeout=300)
    assert report.returncode == 0, report.stderr
    return out, report.stdout
