"""python -m report (and python -m analysis) on bad input: one line on stderr, exit status 2,
nothing written (no LAMMPS)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def run_cli(*args, package="report"):
    return subprocess.run([sys.executable, "-m", package, *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=60)


def run_main(args, capsys):
    """main() of python -m report in this process (no interpreter start-up per test)."""
    from report.__main__ import main

    try:
        status = main([str(a) for a in args])
    except SystemExit as exc:  # argparse's own errors
        status = exc.code
    captured = capsys.readouterr()
    return subprocess.CompletedProcess(args, status, captured.out, captured.err)


def assert_one_line_error(proc, *words):
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0]
    assert "report:" not in proc.stdout


def test_cli_missing_out(tmp_path):
    """The real command line, as a user runs it."""
    assert_one_line_error(run_cli(tmp_path / "nowhere"), "OUT", "does not exist")


def test_cli_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert_one_line_error(run_main([f], capsys), "OUT", "not a folder")


def test_cli_out_without_cases(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert_one_line_error(run_main([tmp_path], capsys), "no case folder",
                          "summary.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]


def test_cli_only_failed_cases(tmp_path, capsys):
    (tmp_path / "c1").mkdir()
    (tmp_path / "c1" / "summary.json").write_text(json.dumps({"status": "failed"}))
    assert_one_line_error(run_main([tmp_path], capsys), "no completed case",
                          "1 failed")
    assert not (tmp_path / "report.md").exists()


def test_cli_case_with_bad_walls(tmp_path, capsys):
    """A completed case whose walls.csv lacks a column: the error names file and column."""
    c = tmp_path / "c1"
    c.mkdir()
    (c / "summary.json").write_text(json.dumps(
        {"status": "completed", "C_E": 0.0, "C_I": 0.5, "dt": 1e-4, "duration": 1.0, "N": 4,
         "L": 2.0, "r": 0.2, "m": 1.0, "g": 0.0}))
    (c / "walls.csv").write_text("step,time,I_A,hits_A,px,ke,pe,etotal\n0,0,0,0,0,1,0,1\n")
    good = tmp_path / "c0"
    good.mkdir()
    (good / "summary.json").write_text(json.dumps({"status": "failed"}))
    before = (c / "summary.json").read_text()
    assert_one_line_error(run_main([tmp_path], capsys), "walls.csv", "py")
    assert not (tmp_path / "report.md").exists()
    assert not (tmp_path / "summary.csv").exists()
    assert not (tmp_path / "analysis.csv").exists() and not (c / "analysis.json").exists()
    assert (c / "summary.json").read_text() == before


@pytest.mark.parametrize("args, words", [
    ((".", "--window", "5", "1"), ("--window", "T0 < T1")),
    ((".", "--bins", "2"), ("--bins", "at least 5")),
    ((".", "--window", "a", "1"), ("--window", "invalid float")),
    ((), ("required", "OUT")),
])
def test_cli_bad_arguments(args, words, capsys):
    assert_one_line_error(run_main(args, capsys), *words)


def test_analysis_cli_names_its_commands():
    """python -m analysis has only compare: an unknown command names it."""
    proc = run_cli("report", "OUT", package="analysis")
    assert_one_line_error(proc, "invalid choice", "'report'", "compare")
