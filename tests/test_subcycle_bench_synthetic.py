"""``bench --presets``'s processor-time columns (studies/bench.py), on synthetic runs.

The ratios in processor time are those of the medians times the extrapolation
factor, as the wall-time ratios are; a run without processor time gives none.
``processor_share`` is measured on a real child process that spins for a while.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from studies.bench import PresetRun, preset_cpu_ratios, processor_share


def _run(preset, dt, duration, measured, walls, cpus):
    return PresetRun(preset, "verlet", dt, 1e6, duration, measured, round(measured / dt), walls,
                     0.0, 0.0, measured_cpu_seconds=cpus)


def test_cpu_ratios_are_the_extrapolated_medians_ratios_synthetic():
    runs = [_run("exact", 0.01, 500, 500, [4.0, 6.0, 5.0], [2.0, 3.0, 2.5]),
            _run("fast", 2e-4, 500, 500, [90.0], [50.0]),
            _run("paper", 1e-5, 500, 5, [8.0, 10.0], [4.0, 6.0])]
    assert runs[0].cpu_seconds == pytest.approx(2.5)
    assert runs[2].cpu_seconds == pytest.approx(500.0)  # median 5.0 x 100
    ratios = preset_cpu_ratios(runs, runs[0])
    assert ratios == pytest.approx({"fast_cpu_over_cpu": 20.0, "paper_cpu_over_cpu": 200.0})
    # against fast: paper / fast only
    assert preset_cpu_ratios(runs, runs[1]) == pytest.approx(
        {"fast_cpu_over_cpu": 1.0, "paper_cpu_over_cpu": 10.0})


def test_cpu_ratios_need_processor_times_synthetic():
    runs = [_run("exact", 0.01, 500, 500, [4.0], []), _run("fast", 2e-4, 500, 500, [90.0], [50.0])]
    assert runs[0].cpu_seconds is None and preset_cpu_ratios(runs, runs[0]) == {}
    # fast against itself has processor time; exact, without it, is left out
    assert preset_cpu_ratios(runs, runs[1]) == {"fast_cpu_over_cpu": 1.0}


def test_processor_share_of_a_spinning_child():
    def spin(seconds):
        code = f"import time\nt = time.process_time()\nwhile time.process_time() - t < {seconds}: pass"
        return subprocess.run([sys.executable, "-c", code], check=True).returncode

    result, share = processor_share(spin, 0.3)
    assert result == 0
    # the child spun 0.3 s of processor time (plus its start-up) within the elapsed time: on
    # a core most of it, even on a shared machine
    assert 0.3 < share <= 1.0, share

    def sleep(seconds):
        code = f"import time\ntime.sleep({seconds})"
        return subprocess.run([sys.executable, "-c", code], check=True).returncode

    # a child that sleeps spends almost none of its elapsed time on a core
    result, share = processor_share(sleep, 0.5)
    assert result == 0 and 0.0 <= share < 0.2, share
