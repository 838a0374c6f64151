"""``python -m studies bench --presets``, the presets side by side.

A short bench (exact and fast over 1 time unit, paper over 0.1 extrapolated
to 1) through the real LAMMPS and plugin. No timing is asserted: the rows
exist, the step counts are the presets', and the ratio columns are the
measured wall times' ratios.
"""

from __future__ import annotations

import csv
import statistics
import subprocess
import sys
from pathlib import Path

import pytest

from studies.bench import PresetRun, preset_ratios

REPO = Path(__file__).resolve().parent.parent


def bench(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "studies", "bench", *map(str, args)],
                          cwd=REPO, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def short_bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "OUT"
    out.mkdir()
    # a row of another bench run, which the presets' rows must leave in place
    (out / "bench.csv").write_text("variant,N,ranks,steps,speedup\nours,102400,2,1000,1.9\n")
    result = bench("--presets", "--duration", 1, "--paper-duration", 0.1, "--repeats", 2,
                   "--out", out)
    assert result.returncode == 0, result.stdout + result.stderr
    with (out / "bench.csv").open(newline="") as fh:
        rows = {r["variant"]: r for r in csv.DictReader(fh)}
    return rows, result.stdout


@pytest.mark.lammps
def test_presets_rows_with_their_step_counts(short_bench):
    rows, stdout = short_bench
    assert rows["ours"]["speedup"] == "1.9"  # merged, not overwritten
    exact, fast, paper = (rows[f"preset-{p}"] for p in ("exact", "fast", "paper"))
    # exact: dt 0.05 with fix nve/subcycle; fast: dt 2e-4; paper: dt 1e-5, measured over
    # 0.1 time units (1e4 steps) and extrapolated x10 to the 1e5 steps of one time unit
    assert (exact["integrator"], exact["dt"], exact["K"]) == ("subcycle", "0.05", "1e+06")
    assert (fast["integrator"], fast["dt"], fast["K"]) == ("verlet", "0.0002", "10000")
    assert (paper["integrator"], paper["dt"], paper["K"]) == ("verlet", "1e-05", "1e+06")
    assert [int(r["steps"]) for r in (exact, fast, paper)] == [20, 5000, 100000]
    assert [float(r["duration"]) for r in (exact, fast, paper)] == [1.0, 1.0, 1.0]
    assert [float(r["measured_duration"]) for r in (exact, fast, paper)] == [1.0, 1.0, 0.1]
    assert [float(r["extrapolation_factor"]) for r in (exact, fast, paper)] == [1.0, 1.0, 10.0]
    # contacts resolved inside the step, most solved exactly, the others in RK4 sub-steps:
    # fix nve/subcycle's own counts
    assert int(exact["contacts_resolved"]) >= 50 and fast["contacts_resolved"] == ""
    assert 0.5 * int(exact["contacts_resolved"]) <= int(exact["exact_contacts"]) \
        <= int(exact["contacts_resolved"])
    assert int(exact["rk4_substeps"]) >= 0 and fast["rk4_substeps"] == ""
    for r in (exact, fast, paper):
        assert float(r["momentum_residual"]) <= 1e-9
        assert 0 <= float(r["energy_rel_error"]) < 1e-3
        assert len(r["measured_wall_seconds"].split()) == 2  # one per repeat
        assert r["load_average"].count("cores") == 2  # before / after
    assert float(exact["energy_rel_error"]) < 1e-8
    assert "extrapolated x10 from 0.1 time units (10,000 steps in" in stdout
    assert "steps of dt = 1e-5 / steps of exact = 5000 (target >= 100: met)" in stdout
    assert "wall time fast / exact = " in stdout and "wall time paper / exact = " in stdout


@pytest.mark.lammps
def test_presets_ratio_columns_are_the_measured_wall_times_ratios(short_bench):
    rows, stdout = short_bench
    wall = {p: statistics.median(float(w) for w in rows[f"preset-{p}"]
                                 ["measured_wall_seconds"].split())
            * float(rows[f"preset-{p}"]["extrapolation_factor"]) for p in ("exact", "fast", "paper")}
    for p in ("exact", "fast", "paper"):
        assert float(rows[f"preset-{p}"]["wall_seconds"]) == pytest.approx(wall[p], rel=1e-3)
    exact = rows["preset-exact"]
    assert float(exact["paper_steps_over_steps"]) == 5000
    assert float(exact["fast_wall_over_wall"]) == pytest.approx(wall["fast"] / wall["exact"],
                                                                rel=2e-3)
    assert float(exact["paper_wall_over_wall"]) == pytest.approx(wall["paper"] / wall["exact"],
                                                                 rel=2e-3)
    # the fast row's ratios are against fast: paper / fast, as in the README's 15x
    fast = rows["preset-fast"]
    assert float(fast["paper_steps_over_steps"]) == 20 and float(fast["fast_wall_over_wall"]) == 1
    assert float(fast["paper_wall_over_wall"]) == pytest.approx(wall["paper"] / wall["fast"],
                                                                rel=2e-3)
    printed = float(stdout.split("wall time fast / exact = ")[1].split()[0])
    assert printed == pytest.approx(float(exact["fast_wall_over_wall"]), rel=1e-3)


def test_preset_ratios_on_synthetic_runs():
    def run(preset, dt, duration, measured, walls):
        return PresetRun(preset, "verlet", dt, 1e6, duration, measured,
                         round(measured / dt), walls, 0.0, 0.0)

    runs = [run("exact", 0.01, 500, 500, [2.0, 4.0, 3.0]), run("fast", 2e-4, 500, 500, [90.0]),
            run("paper", 1e-5, 500, 5, [4.0, 5.0])]
    assert runs[2].steps == 50_000_000 and runs[2].wall_seconds == pytest.approx(450.0)
    ratios = preset_ratios(runs, runs[0])
    assert list(ratios) == ["paper_steps_over_steps", "fast_wall_over_wall",
                            "paper_wall_over_wall"]
    assert ratios == pytest.approx({"paper_steps_over_steps": 1000, "fast_wall_over_wall": 30,
                                    "paper_wall_over_wall": 150})


def test_presets_bad_durations_are_one_line_errors(tmp_path):
    for args, text in ((["--duration", "0.55", "--paper-duration", "0.05"],
                        "run.duration = 0.55 must be a whole number of outputs.wall_interval"),
                       (["--duration", "1", "--paper-duration", "2"],
                        "--paper-duration must be at most --duration"),
                       (["--duration", "0"], "must be > 0")):
        result = bench("--presets", *args, "--out", tmp_path)
        assert result.returncode == 2 and result.stdout == ""
        assert result.stderr.count("\n") == 1 and text in result.stderr, result.stderr
    assert not (tmp_path / "bench.csv").exists()
