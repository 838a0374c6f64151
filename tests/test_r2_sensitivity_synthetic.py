"""analysis/r2_sensitivity.py on synthetic velocity snapshots (no LAMMPS).

Snapshots of independent Maxwellian v_x (a perfect gas) and of the C_I = 0
bimodal +-v0: R^2 under each reading, against what analysis/maxwell.py gives
and against its null band.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from analysis import r2_sensitivity as rs
from analysis.maxwell import fit_maxwell_boltzmann, null_r2_band

ATOMS = 400


def maxwell_frames(n_frames: int, kT: float = 1.0, seed: int = 1):
    """Times 250..500 (every 1.0 for 251 frames) and independent Maxwellian v_x per frame."""
    rng = np.random.default_rng(seed)
    times = np.linspace(250.0, 500.0, n_frames)
    return times, rng.normal(0.0, math.sqrt(kT), (n_frames, ATOMS))


def by_label(label: str) -> rs.Variant:
    return next(v for v in rs.variants() if v.label == label)


def test_base_is_the_projects_fit_synthetic():
    times, vx = maxwell_frames(251)
    r2 = rs.variant_r2(times, vx, rs.BASE)
    assert r2 == fit_maxwell_boltzmann(vx.ravel()).r2
    # many samples of a perfect Maxwellian: R^2 -> 1
    assert r2 > 0.999


def test_identities_of_readings_synthetic():
    times, vx = maxwell_frames(251, seed=2)
    base = rs.variant_r2(times, vx, rs.BASE)
    # a common scale of histogram and model leaves R^2 unchanged
    assert rs.variant_r2(times, vx, by_label("counts")) == pytest.approx(base, abs=1e-12)
    # equal atoms and bins in every snapshot: the time mean of the histograms is the pooled one
    assert rs.variant_r2(times, vx, by_label("time mean of the snapshots' histograms")) == \
        pytest.approx(base, abs=1e-12)
    # the CDF smooths the noise away
    assert rs.variant_r2(times, vx, by_label("CDF fitted")) > base


def test_fewer_snapshots_lower_r2_matching_null_band_synthetic():
    times, vx = maxwell_frames(251, seed=3)
    single = by_label("1 (each alone, R^2 averaged)")
    ten = by_label("10 evenly spaced")
    r_single = rs.variant_r2(times, vx, single)
    r_ten = rs.variant_r2(times, vx, ten)
    r_all = rs.variant_r2(times, vx, rs.BASE)
    assert r_single < r_ten < r_all
    # one snapshot of 400 independent samples: inside the band analysis/maxwell.py gives
    lo, mid, hi = null_r2_band(fit_maxwell_boltzmann(vx[0]), ATOMS, n_draws=200)
    assert lo < r_single < hi and mid > 0.9
    # and what null_r2 predicts for each reading: the means of 251 snapshots and of
    # 251 draws, whose single values spread by about 0.03, agree within 3 standard errors
    spread = np.std([rs.histogram_r2(f, rs.edges_for(f, single), single) for f in vx])
    assert 0.01 < spread < 0.05
    tol = 3 * math.sqrt(2) * spread / math.sqrt(251)
    assert r_single == pytest.approx(rs.null_r2(single, ATOMS * 251, ATOMS, 1.0, draws=251),
                                     abs=tol)
    assert r_ten == pytest.approx(rs.null_r2(ten, ATOMS * 10, ATOMS, 1.0, draws=100), abs=0.005)


def test_bimodal_gas_has_low_r2_under_every_histogram_reading_synthetic():
    rng = np.random.default_rng(4)
    times = np.linspace(250.0, 500.0, 251)
    vx = rng.choice([-1.0, 1.0], size=(251, ATOMS))
    for v in rs.variants():
        if v.fit == "cdf" or v.window != rs.BASE.window or v.span == "minmax":
            continue  # a CDF of two steps, two bins at the extremes, a window not in the data
        assert rs.variant_r2(times, vx, v) < 0.6, v.label


def test_windows_and_snapshots_selected_synthetic():
    times = np.arange(250.0, 501.0)
    assert rs.select_frames(times, (0.0, 500.0), None) is None  # the dump starts at 250
    idx = rs.select_frames(times, (250.0, 500.0), 10)
    assert idx.size == 10 and idx[0] == 0 and idx[-1] == 250
    assert rs.select_frames(np.arange(1.0, 501.0), (0.0, 500.0), None).size == 500
    times2, vx = maxwell_frames(251)
    assert math.isnan(rs.variant_r2(times2, vx, by_label("0-500 (of 500)")))


def test_edges_of_each_range_synthetic():
    x = np.array([-2.0, 0.5, 3.0])
    v = replace(rs.BASE, bins=4)
    assert rs.edges_for(x, replace(v, span="v0_3"))[[0, -1]].tolist() == [-3.0, 3.0]
    assert rs.edges_for(x, replace(v, span="v0_4"), v0=2.0)[[0, -1]].tolist() == [-8.0, 8.0]
    assert rs.edges_for(x, replace(v, span="minmax"))[[0, -1]].tolist() == [-2.0, 3.0]
    rms = math.sqrt(np.mean(x * x))
    assert rs.edges_for(x, v)[-1] == pytest.approx(4 * rms)


def synthetic_row(label: str, at03: list, at05: list) -> rs.Row:
    v = replace(rs.BASE, label=label)
    vals = {0.3: np.array(at03), 0.5: np.array(at05)}
    return rs.Row(v, vals, {k: np.full(len(a), 0.99) for k, a in vals.items()})


def test_which_reading_gives_098_synthetic():
    rows = [synthetic_row("high", [0.996, 0.997, 0.995], [0.998, 0.999, 0.998]),
            synthetic_row("paper-like", [0.979, 0.981, 0.980], [0.995, 0.994, 0.996]),
            synthetic_row("noisy", [0.980, 0.981, 0.979], [0.970, 0.971, 0.972])]
    assert [rs.reading_matches(r) for r in rows] == [("no", "yes"), ("yes", "yes"),
                                                     ("yes", "no")]
    text = rs.verdict_text(rows)
    assert "0.5 and 0.7: paper-like." in text and "too: noisy." in text
    header, body = rs.table(rows)
    assert header[2:6] == ["R^2 at C_I = 0.3", "perfect MB at C_I = 0.3", "R^2 at C_I = 0.5",
                           "perfect MB at C_I = 0.5"]
    assert body[1][2].startswith("0.9800 [") and body[1][3] == "0.9900"
    assert rs.verdict_text(rows[:1]).endswith("0.5 and 0.7: none.")
    csv = rs.csv_rows(rows)
    assert len(csv) == 6 and csv[0]["C_I"] == 0.3 and csv[0]["cases"] == 3


def test_section_without_c_i_03_says_so_synthetic():
    blocks = rs.r2_section([])
    assert blocks[0][0] == "h" and blocks[1] == ("p", "No case at C_I = 0.3 with a dump: "
                                                      "nothing to recompute.")
