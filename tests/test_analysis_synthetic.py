"""Pure unit tests of the analysis's Python logic on synthetic data (no LAMMPS).

Every random input is seeded; statistical assertions state their confidence.
"""

from __future__ import annotations

import json
import math

import physics
import numpy as np
import pytest

from analysis.io import OutputFormatError, flatten, read_walls, write_analysis_csv
from analysis.maxwell import fit_maxwell_boltzmann, null_r2_band
from analysis.pressure import WallPressure
from analysis.stats import integrated_autocorrelation_time, slope_interval, t_interval, \
    wilson_interval

WALLS = ("A", "B", "C", "D")


# --------------------------------------------------------------------------
# Maxwell-Boltzmann fits


def test_mb_fit_synthetic_maxwellian_component():
    """v_x drawn from a Maxwellian with kT = 1.7, m = 2: kT within 2%, R^2 >= 0.995."""
    rng = np.random.default_rng(11)
    kT, m = 1.7, 2.0
    v = rng.normal(0.0, math.sqrt(kT / m), size=100_000)
    fit = fit_maxwell_boltzmann(v, m=m, kind="component")
    assert abs(fit.kT / kT - 1.0) < 0.02
    assert fit.r2 >= 0.995
    assert fit.n_samples == v.size
    # the moment estimate m <v^2> agrees with the fit within their noise
    assert abs(fit.kT_moment / kT - 1.0) < 0.02
    # the fit's formal error is a few per mille for 1e5 samples, not zero
    assert 0.0 < fit.kT_err < 0.02 * kT


def test_mb_fit_synthetic_maxwellian_speed_2d():
    """2D speeds of a Maxwellian gas (kT = 0.6): the speed fit finds kT within 2%, R^2 >= 0.995."""
    rng = np.random.default_rng(12)
    kT, m = 0.6, 1.0
    v = rng.normal(0.0, math.sqrt(kT / m), size=(100_000, 2))
    fit = fit_maxwell_boltzmann(np.hypot(v[:, 0], v[:, 1]), m=m, kind="speed", dimension=2)
    assert abs(fit.kT / kT - 1.0) < 0.02
    assert fit.r2 >= 0.995


def test_mb_fit_synthetic_bimodal():
    """v_x = +-1 with random signs (the paper's C_I = 0 gas): R^2 below 0.5."""
    rng = np.random.default_rng(13)
    v = rng.choice([-1.0, 1.0], size=100_000)
    fit = fit_maxwell_boltzmann(v, m=1.0, kind="component")
    assert fit.r2 < 0.5
    # all samples sit in the two bins holding +-1
    assert np.count_nonzero(fit.pdf) == 2


def test_null_r2_band_synthetic_depends_on_data():
    """A perfect Maxwellian reaches R^2 >= 0.99 with 1e5 samples, not with 400 (seeded)."""
    rng = np.random.default_rng(14)
    fit = fit_maxwell_boltzmann(rng.normal(size=100_000))
    many = null_r2_band(fit, 100_000, n_draws=100, seed=1)
    few = null_r2_band(fit, 400, n_draws=100, seed=1)
    assert many[0] > 0.99
    assert few[0] < 0.99
    assert few[0] <= few[1] <= few[2]


# --------------------------------------------------------------------------
# confidence intervals


def test_t_interval_synthetic_coverage():
    """95% Student-t intervals from 5 normal values cover the known mean 95% of the time.

    3000 seeded trials: the coverage's standard error is 0.004, so the
    bounds below are about 3.5 standard errors wide.
    """
    rng = np.random.default_rng(21)
    mu = 3.0
    hits = 0
    trials = 3000
    for _ in range(trials):
        ci = t_interval(rng.normal(mu, 2.0, size=5), level=0.95)
        hits += ci.contains(mu)
    coverage = hits / trials
    assert 0.935 <= coverage <= 0.965


def test_t_interval_synthetic_values():
    """Mean and half-width of a small sample by hand: t_{0.975, 2} = 4.3027."""
    ci = t_interval([1.0, 2.0, 3.0])
    assert ci.value == pytest.approx(2.0)
    assert ci.half_width == pytest.approx(4.302652729911275 * 1.0 / math.sqrt(3), rel=1e-9)
    single = t_interval([5.0])
    assert single.value == 5.0 and not single.defined


def test_wilson_interval_synthetic_coverage():
    """Wilson 95% intervals of p = 0.49 (C_I = 0.7) from 200 trials cover p at 95% +- 1.5%."""
    rng = np.random.default_rng(22)
    p = 0.49
    trials = 2000
    hits = sum(wilson_interval(int(rng.binomial(200, p)), 200).contains(p) for _ in range(trials))
    assert 0.93 <= hits / trials <= 0.97


def test_slope_interval_synthetic():
    """Slope of y = 2x + noise: the 95% interval holds 2 and excludes 0."""
    rng = np.random.default_rng(23)
    x = np.repeat([0.0, 0.01, 0.03, 0.05], 5)
    y = 2.0 * x + rng.normal(0, 0.005, size=x.size)
    ci = slope_interval(x, y)
    assert ci.contains(2.0)
    assert ci.lo > 0


def test_integrated_autocorrelation_synthetic_ar1():
    """AR(1) series with phi = 0.8: tau = (1 + phi) / (1 - phi) = 9 within 15%."""
    rng = np.random.default_rng(24)
    n, cols, phi = 2000, 50, 0.8
    x = np.zeros((n, cols))
    for i in range(1, n):
        x[i] = phi * x[i - 1] + rng.normal(size=cols)
    tau = integrated_autocorrelation_time(x)
    assert tau == pytest.approx(9.0, rel=0.15)
    assert integrated_autocorrelation_time(rng.normal(size=(500, 10))) < 1.2


# --------------------------------------------------------------------------
# wall pressure on a synthetic walls.csv


def synthetic_walls(seed, N=400, m=1.0, g=0.00125, L=20.0, duration=100.0, row=0.2,
                    tau_p=1.0, sigma_p=20.0, rate=8.0, periodic=False):
    """A walls table that obeys the momentum identity of doc/model.md 2 exactly.

    Px is an Ornstein-Uhlenbeck process (correlation time ``tau_p``, standard
    deviation ``sigma_p``); wall A gets random impulses (``rate`` hits per unit
    time, or a periodic comb when ``periodic``), and
    I_B = I_A + N m g t - (Px - Px0), I_D = I_C - (Py - Py0).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration + 1e-9, row)
    n = t.size

    def ou():
        x = np.empty(n)
        x[0] = rng.normal(0, sigma_p)
        a = math.exp(-row / tau_p)
        for i in range(1, n):
            x[i] = a * x[i - 1] + math.sqrt(1 - a * a) * sigma_p * rng.normal()
        return x

    px, py = ou(), ou()
    if periodic:
        # 40 blocks of width T/20 each: one round trip of free flight carries
        # the same impulse pattern as the next (C_I = 0)
        period = physics.round_trip_time(L, 0.2, 1.0)
        d_imp = 2.0 * rate * row * (1.0 + np.cos(2 * math.pi * t / period))
    else:
        d_imp = 2.0 * rng.poisson(rate * row, size=n).astype(float)
    d_imp[0] = 0.0
    hits_a = np.cumsum(d_imp / 2.0)
    i_a = np.cumsum(d_imp)
    i_c = np.cumsum(np.r_[0.0, 2.0 * rng.poisson(rate * row, size=n - 1)])
    i_b = i_a + N * m * g * t - (px - px[0])
    i_d = i_c - (py - py[0])
    # (I_B is not monotonic here as a real wall's impulse is: the analysis
    # does not rely on it, only on the identity)
    table = {"step": t / 1e-4, "time": t, "px": px, "py": py}
    for w, imp in zip(WALLS, (i_a, i_b, i_c, i_d)):
        table[f"I_{w}"] = imp
        table[f"hits_{w}"] = np.round(hits_a) if w == "A" else np.round(imp / 2.0)
    ke = np.full(n, N * 1.0)
    table.update({"ke": ke, "pe": np.zeros(n), "etotal": ke})
    return table


def test_pressure_synthetic_identity_and_delta_p():
    """delta_p = N m g / L - [Px(t1) - Px(t0)] / (L T) exactly, and the residual is round-off."""
    w = synthetic_walls(31)
    N, m, g, L = 400, 1.0, 0.00125, 20.0
    res = WallPressure(w, N, m, g, L, (50.0, 100.0), r=0.2).run().results
    t = w["time"]
    i0, i1 = np.searchsorted(t, 50.0 - 1e-9), len(t) - 1
    expected = N * m * g / L - (w["px"][i1] - w["px"][i0]) / (L * (t[i1] - t[i0]))
    assert res.delta_p == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert res.delta_p_theory == pytest.approx(0.025)
    assert res.momentum_residual < 1e-12
    # the running pressure is the paper's I / (L t)
    assert res.running["A"][-1] == pytest.approx(w["I_A"][-1] / (L * t[-1]))
    assert res.hits["A"] > 0
    # sqrt(2) sigma_Px / (L T) with sigma_Px = 20, T = 50
    assert res.delta_p_err == pytest.approx(math.sqrt(2) * 20.0 / (20.0 * 50.0), rel=0.25)


def test_pressure_synthetic_ci_coverage():
    """The single-run 95% interval of P_B - P_A holds N m g / L in 95% of runs (300 seeded runs).

    The coverage's standard error is 0.0126; bounds are about 3 of them.
    """
    covered = 0
    runs = 300
    for seed in range(runs):
        w = synthetic_walls(1000 + seed, duration=60.0, row=0.25)
        res = WallPressure(w, 400, 1.0, 0.00125, 20.0, (30.0, 60.0), r=0.2).run().results
        covered += res.delta_p_ci.contains(res.delta_p_theory)
    assert 0.91 <= covered / runs <= 0.99


def test_pressure_synthetic_periodic_memory():
    """A pressure that repeats every free-flight round trip has memory ~1; Poisson hits ~0."""
    # small momentum noise, so that wall B (= A + gravity - dPx) repeats as well
    periodic = WallPressure(synthetic_walls(41, periodic=True, duration=300.0, row=0.05,
                                            sigma_p=0.5),
                            400, 1.0, 0.0, 20.0, (100.0, 300.0), r=0.2).run().results
    random = WallPressure(synthetic_walls(42, duration=300.0, row=0.05),
                          400, 1.0, 0.0, 20.0, (100.0, 300.0), r=0.2).run().results
    assert periodic.periodic_memory > 0.9
    assert abs(random.periodic_memory) < 4 * random.periodic_memory_noise
    assert random.block["A"].size == int(200.0 / (physics.round_trip_time(20.0, 0.2, 1.0) / 20))


def test_pressure_synthetic_too_short_window():
    """A window shorter than three round trips leaves the periodic memory undefined (nan)."""
    res = WallPressure(synthetic_walls(43, duration=50.0, row=0.05), 400, 1.0, 0.0, 20.0,
                       (25.0, 50.0), r=0.2).run().results
    assert math.isnan(res.periodic_memory)
    assert np.isfinite(res.delta_p)


# --------------------------------------------------------------------------
# files


def write_csv(path, table):
    cols = list(table)
    lines = [",".join(cols)]
    for i in range(len(table["time"])):
        lines.append(",".join(repr(float(table[c][i])) for c in cols))
    path.write_text("\n".join(lines) + "\n")


def test_read_walls_synthetic_roundtrip_and_errors(tmp_path):
    table = synthetic_walls(51, duration=5.0)
    write_csv(tmp_path / "walls.csv", table)
    back = read_walls(tmp_path / "walls.csv")
    assert np.array_equal(back["I_B"], table["I_B"])
    del table["px"]
    write_csv(tmp_path / "bad.csv", table)
    with pytest.raises(OutputFormatError, match="missing column.*px"):
        read_walls(tmp_path / "bad.csv")


def test_analysis_csv_synthetic(tmp_path):
    """analysis.csv: one row per analysed case, sorted by case_id, nested keys flattened."""
    rows = [{"case_id": cid, "pressure": {"A": 1.0, "B": 1.1}, "mb": {"r2": r2},
             "delta_p_ci": [0.01, 0.04]}
            for cid, r2 in (("CE0.05_CI0.5_seed2", 0.99), ("CE0.05_CI0.5_seed1", 0.98))]
    path = write_analysis_csv(tmp_path, rows)
    assert path == tmp_path / "analysis.csv"
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == ["case_id", "pressure_A", "pressure_B", "mb_r2",
                                   "delta_p_ci_0", "delta_p_ci_1"]
    assert [ln.split(",")[0] for ln in lines[1:]] == ["CE0.05_CI0.5_seed1", "CE0.05_CI0.5_seed2"]
    assert lines[1].split(",")[3] == "0.98"
    assert flatten({"a": {"b": {"c": 1}}}) == {"a_b_c": 1}


def test_theory_synthetic_paper_values():
    """The paper's numbers: l = L / (16 sqrt 2) = 0.884, g = C_E / 40, N m g / L = 0.025 at C_E = 0.05."""
    assert physics.mean_free_path(400, 0.2, 20.0) == pytest.approx(20.0 / (16 * math.sqrt(2)))
    assert physics.knudsen_number(400, 0.2, 20.0, 0.5) == pytest.approx(
        1 / (16 * math.sqrt(2)) / 0.25)
    assert math.isinf(physics.knudsen_number(400, 0.2, 20.0, 0.0))
    assert physics.delta_p_theory(400, 1.0, 0.05 / 40, 20.0) == pytest.approx(0.025)
    assert physics.modified_eos_pressure_b(400, 1.0, 1.0, 0.05 / 40, 20.0) == pytest.approx(
        (400 + 400 * 0.05 / 40 * 20) / 400)


def _dump_text(frames, with_time):
    """LAMMPS dump custom text, frames = [(step, time, rows)], rows = (id, x, y, vx, vy, contacts)."""
    out = []
    for step, time, rows in frames:
        if with_time:
            out += ["ITEM: TIME", repr(time)]
        out += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", str(len(rows)),
                "ITEM: BOX BOUNDS ff ff pp", "0 4", "0 4", "-0.5 0.5",
                "ITEM: ATOMS id type x y z vx vy vz v_contacts"]
        out += [f"{i} 1 {x!r} {y!r} 0 {vx!r} {vy!r} 0 {c}" for i, x, y, vx, vy, c in rows]
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("with_time", [True, False])
def test_case_dump_synthetic_times_and_order(tmp_path, with_time):
    """Frames carry their written time (dump_modify time yes) or step * dt; atoms come sorted by id.

    MDAnalysis 2.11 alone cannot parse ``ITEM: TIME``; CaseDump reads both forms.
    """
    from analysis.io import CaseDump

    rows0 = [(2, 1.0, 1.0, -0.5, 0.25, 0), (1, 3.0, 2.0, 0.75, -1.0, 1)]
    rows1 = [(1, 3.1, 1.9, 0.7, -1.1, 0), (2, 0.9, 1.0, -0.5, 0.25, 2)]
    path = tmp_path / "dump.lammpstrj"
    path.write_text(_dump_text([(0, 0.0, rows0), (500, 0.0625, rows1)], with_time))
    with CaseDump(path, dt=1e-4) as dump:
        assert dump.has_written_time is with_time
        expected = [0.0, 0.0625] if with_time else [0.0, 0.05]
        assert dump.times.tolist() == pytest.approx(expected, abs=1e-15)
        assert dump.frames_in_window(0.01, 1.0).tolist() == [1]
        u = dump.universe
        ts = u.trajectory[0]
        assert ts.velocities[:, 0].tolist() == [0.75, -0.5]  # id 1 first
        assert ts.data["v_contacts"].tolist() == [1.0, 0.0]
        ts = u.trajectory[1]
        assert ts.data["v_contacts"].tolist() == [0.0, 2.0]
        # read_dump gives the same frames, atoms sorted by id, as doubles
        assert dump.frames.column("id").tolist() == [[1, 2], [1, 2]]
        assert dump.frames.column("vx").tolist() == [[0.75, -0.5], [0.7, -0.5]]
        assert np.array_equal(dump.frames.velocities(3)[1], u.trajectory[1].velocities)


#: two frames of two atoms; values with many digits, ids of frame 1 out of order
SYNTHETIC_FRAMES = [(0, 0.0, [(2, 1.0, 1.0, -0.5, 0.25, 0), (1, 3.0, 2.0, 0.1 + 0.2, -1.0, 1)]),
                    (500, 0.0625, [(1, 3.1, 1.9, 1 / 3, -1.1, 0), (2, 0.9, 1.0, -0.5, 2 / 3, 2)])]


def test_read_dump_synthetic_values_exact(tmp_path):
    """Every value as Python's float reads the text; times, steps and box of every frame."""
    from analysis.io import read_dump

    path = tmp_path / "dump.lammpstrj"
    path.write_text(_dump_text(SYNTHETIC_FRAMES, True))
    frames = read_dump(path)
    assert frames.columns == ("id", "type", "x", "y", "z", "vx", "vy", "vz", "v_contacts")
    assert frames.values.shape == (2, 2, 9)
    assert frames.steps.tolist() == [0, 500]
    assert frames.times.tolist() == [0.0, 0.0625]
    assert frames.box[1].tolist() == [[0.0, 4.0], [0.0, 4.0], [-0.5, 0.5]]
    assert frames.column("vx").tolist() == [[0.1 + 0.2, -0.5], [1 / 3, -0.5]]  # sorted by id
    assert frames.column("vy")[1, 1] == 2 / 3
    v = frames.velocities(2)
    assert v.dtype == np.float32 and v.shape == (2, 2, 2)
    assert v[0, 0, 0] == np.float32(0.1 + 0.2)
    with pytest.raises(OutputFormatError, match="no column fx"):
        frames.column("fx")


def _broken(text: str, what: str) -> str:
    lines = text.splitlines(keepends=True)
    # frame 2 of SYNTHETIC_FRAMES with ITEM: TIME: lines 14-26, its atoms on 25 and 26
    if what == "cut in a line":
        return text[:-7]
    if what == "cut at a line":
        return "".join(lines[:-1])
    if what == "not a number":
        lines[24] = lines[24].replace("3.1", "3.1.2")
    elif what == "a value missing":
        lines[25] = lines[25].rsplit(" ", 2)[0] + " 2\n"
    elif what == "other columns":
        lines[23] = "ITEM: ATOMS id type x y z vy vx vz v_contacts\n"
    elif what == "a label moved":
        lines[15], lines[17] = lines[17], lines[15]
    elif what == "other ids":
        lines[25] = "3" + lines[25][1:]
    elif what == "an id twice":
        lines[25] = "1" + lines[25][1:]
    elif what == "empty":
        return ""
    elif what == "cut in the first header":
        return "".join(lines[:5])
    elif what == "not a dump":
        return "step,time\n0,0.0\n"
    elif what == "no atom count":
        lines[5] = "two\n"
    return "".join(lines)


@pytest.mark.parametrize("what, where, names", [
    ("cut in a line", None, ["cut short", "last line", "no end of line"]),
    ("cut at a line", None, ["cut short", "25 lines", "1 whole frame(s) of 13 lines",
                             "2 atoms", "then 12"]),
    ("not a number", (25, 2), ["'3.1.2'", "not a number"]),
    ("a value missing", (26, 2), ["8 values", "expected 9"]),
    ("other columns", (24, 2), ["other columns than in frame 1"]),
    ("a label moved", (16, 2), ["expected 'ITEM: TIMESTEP'", "found 'ITEM: NUMBER OF ATOMS'"]),
    ("other ids", (25, 2), ["other atom ids than in frame 1"]),
    ("an id twice", (25, 2), ["id written twice"]),
    ("empty", None, ["empty file"]),
    ("cut in the first header", None, ["cut short", "header of frame 1", "5 lines",
                                       "a header has 11"]),
    ("not a dump", None, ["'ITEM: TIME'", "'ITEM: TIMESTEP'", "not a LAMMPS dump"]),
    ("no atom count", (6, 1), ["number of atoms", "'two'", "not an integer"]),
])
def test_read_dump_synthetic_broken_frames(tmp_path, what, where, names):
    """A broken or cut dump is one OutputFormatError naming the file, the line and frame, and
    what is wrong."""
    from analysis.io import CaseDump, read_dump

    path = tmp_path / "dump.lammpstrj"
    whole = _dump_text(SYNTHETIC_FRAMES, True)
    path.write_text(whole)
    assert read_dump(path).values.shape == (2, 2, 9)  # the file unbroken
    path.write_text(_broken(whole, what))
    assert path.read_text() != whole
    for read in (read_dump, lambda p: CaseDump(p, dt=1e-4)):
        with pytest.raises(OutputFormatError) as err:
            read(path)
        message = str(err.value)
        assert message.startswith(f"{path}: ") and "\n" not in message
        if where is not None:
            assert f"line {where[0]} (frame {where[1]})" in message
        assert all(n in message for n in names), message
