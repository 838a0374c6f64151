"""The transients of the lattice start on a small real sweep (real LAMMPS, the plugin's
fix nve/subcycle and compute velocity/moments): the exact preset over 50 time units at
C_E = 0.05, C_I = 0.3 and 0.7, three seeds each, reported by python -m report.

The kurtosis's 1/e time is about 22 time units at C_I = 0.3 and 4.6 at 0.7 (make run's
cases), so both relax within the run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from process_support import run_sweep

from analysis.case import analyse_case
from analysis.ensemble import make_groups
from analysis.transients import collisions_before_window, group_transient

pytestmark = pytest.mark.lammps

REPO = Path(__file__).resolve().parent.parent

#: measured over theory's contact rate. Over 25-50 time units three seeds count about
#: 2000 contacts at C_I = 0.3 (a Poisson error of 2.3%) and 11000 at 0.7 (1%); theory
#: leaves out the walls' adsorption (-0.5% to -1% at these C_I) and terms of higher order
#: in C_I^2 and density (about 1%): 8% is three standard errors at 0.3 plus the theory's
RATE_MARGIN = 0.08


@pytest.fixture(scope="module")
def short_sweep(tmp_path_factory):
    out = run_sweep(tmp_path_factory.mktemp("trans") / "OUT", "--preset", "exact",
                    "--set", "duration=50", "--set", "C_E=0.05", "--set", "C_I=0.3,0.7",
                    "--set", "seed=1,2,3", timeout=300)
    report = subprocess.run([sys.executable, "-m", "report", str(out), "--quiet",
                             "--null-draws", "20", "--no-videos"], cwd=REPO,
                            capture_output=True, text=True, timeout=300)
    assert report.returncode == 0, report.stderr
    return out


def test_report_draws_the_transients_and_says_why(short_sweep):
    for name in ("fig6_momentum", "fig7_relaxation"):
        for ext in ("png", "svg"):
            path = short_sweep / f"{name}.{ext}"
            assert path.is_file() and path.stat().st_size > 10_000, path
    md = (short_sweep / "report.md").read_text()
    assert "## Transients of the lattice start" in md
    assert "fig7_relaxation.png" in md and "(0.05, 0.3)" in md


def test_decay_times_finite_ordered_and_contact_rate_as_kinetic_theory(short_sweep):
    cases = [analyse_case(f.parent, write=False, n_null=0)
             for f in sorted(short_sweep.glob("*/summary.json"))]
    groups = {g.C_I: g for g in make_groups(cases, n_null=0)}
    assert sorted(groups) == [0.3, 0.7]
    tr = {ci: group_transient(g) for ci, g in groups.items()}
    for ci, t in tr.items():
        # the start is the lattice's: every v_x is +-v0, a two-point distribution whose
        # excess kurtosis about its mean is 1 / (p (1 - p)) - 6, p the share of + signs
        # (-2 when the signs are balanced), per seed
        for c in groups[ci].cases:
            p = 0.5 * (1.0 + c.transient["px"][0] / (400 * 1.0))  # m = v0 = 1
            assert c.transient["kx"][0] == pytest.approx(1.0 / (p * (1.0 - p)) - 6.0,
                                                         abs=1e-9)
        assert t.kx[0] == pytest.approx(-2.0, abs=0.05)
        assert t.tau.defined and 0 < t.tau.lo < t.tau.value < t.tau.hi < 50, (ci, t.tau)
        assert t.rate.defined and t.rate.value > 0
        assert abs(t.rate_rel_diff) < RATE_MARGIN, (ci, t.rate, t.rate_theory)
        before, ci_before = collisions_before_window(groups[ci])
        # the window starts at 25: the measured count there, about rate x 25
        assert before == pytest.approx(t.rate_theory * 25.0, rel=0.15)
    # a larger C_I relaxes faster in time ...
    assert tr[0.7].tau.hi < tr[0.3].tau.lo
    # ... and both after about the same number of interacting collisions per particle
    n3, n7 = tr[0.3].tau_collisions.value, tr[0.7].tau_collisions.value
    assert 1.5 < n3 < 6 and 1.5 < n7 < 6 and abs(n3 / n7 - 1) < 0.35, (n3, n7)
