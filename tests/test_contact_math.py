"""The contact mathematics of fix nve/subcycle (src_fix/contact_math.cpp) on its own.

contact_math.h holds pure functions of numbers (no LAMMPS): the wall crossing
and the contact entry (roots of quadratics), the exact binary contact as an
orbit (its depth, its time and angle by Gauss-Legendre quadrature, a state at
any time of it) and the real roots of polynomials. tests/cpp/contact_math_test.cpp
checks them against closed forms: known roots, the head-on time integral
(2 / omega) asin(s / sqrt 2) and the harmonic half period pi / omega, the
quadrature of an oblique orbit against Simpson's rule on 20000 intervals, and
the energy, angular momentum and exit distance of an oblique contact, the least
value of a Hermite cubic. The test
compiles it with the compiler that built the plugin (the same -O3 as the
plugin's Release build) and runs it.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def compiler() -> str:
    """The C++ compiler CMake chose for the plugin, else c++ on the PATH."""
    cache = REPO / "build" / "CMakeCache.txt"
    if cache.exists():
        m = re.search(r"^CMAKE_CXX_COMPILER:FILEPATH=(.+)$", cache.read_text(), re.M)
        if m and Path(m.group(1)).exists():
            return m.group(1)
    found = shutil.which("c++")
    assert found, "no C++ compiler: the build of the plugin (make setup) needs one too"
    return found


def test_contact_math_against_closed_forms(tmp_path):
    exe = tmp_path / "contact_math_test"
    build = subprocess.run(
        [compiler(), "-std=c++17", "-O3", "-Wall", "-Wextra", "-I", str(REPO / "src_fix"),
         str(REPO / "tests" / "cpp" / "contact_math_test.cpp"),
         str(REPO / "src_fix" / "contact_math.cpp"), "-o", str(exe)],
        capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr
    assert "warning" not in build.stderr, build.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    lines = run.stdout.splitlines()
    failed = [line for line in lines if line.startswith("FAIL")]
    assert run.returncode == 0 and not failed, "\n".join(failed) or run.stderr
    # every check ran and passed: one "ok" line each, as many as the summary counts
    passed = [line for line in lines if line.startswith("ok")]
    m = re.fullmatch(r"passed (\d+) of (\d+)", lines[-1])
    assert m and int(m.group(1)) == int(m.group(2)) == len(passed), lines[-1]
    assert len(passed) >= 30
    for name in ("first_descent", "contact_entry", "orbit_integrals", "orbit_depth",
                 "exact_contact", "orbit_from_state", "orbit_state", "poly_roots", "hermite_min"):
        assert any(name + ":" in line for line in passed), name
