"""Analysis on a tiny real run: the real LAMMPS with the project's plugin writes one OUT case.

The case folder is written here, from Python, exactly as doc/output_format.md
says (walls.csv, dump.lammpstrj with ``dump_modify time yes``, summary.json),
so that the analysis is tested against real LAMMPS output independently of
the workflow. The box is smaller and softer than the paper's so that it runs
in about a second: 64 particles in L = 8 (the paper's density, 1 per unit
area), r = 0.2, K = 1e4 (contact time 0.022, 220 steps at dt = 1e-4),
C_I = 0.7, C_E = 0.05.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from analysis.case import analyse_case, free_flight_half_width
from analysis.io import CaseDump, read_dump, read_summary, read_walls
from analysis.pressure import WallPressure
from analysis.velocity import VelocityDistribution
from workflow.lmp import make_lammps

REPO = Path(__file__).resolve().parent.parent

TINY = {
    "C_E": 0.05, "C_I": 0.7, "seed": 3, "dt": 1e-4, "duration": 10.0, "N": 64, "L": 8.0,
    "r": 0.2, "m": 1.0, "v0": 1.0, "K": 1.0e4, "dimension": 2,
}
ROW_STEPS = 500  # walls.csv every 0.05 time units
DUMP_STEPS = 5000  # a snapshot every 0.5 time units
WALLS = ("A", "B", "C", "D")


def _initial_state(p):
    n = int(round(math.sqrt(p["N"])))
    coords = (np.arange(n) + 0.5) * p["L"] / n
    gx, gy = np.meshgrid(coords, coords, indexing="ij")
    x = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(n * n)])
    rng = np.random.default_rng(p["seed"])
    v = np.zeros_like(x)
    v[:, :2] = rng.choice([-p["v0"], p["v0"]], size=(n * n, 2))
    return x.tolist(), v.tolist()


def _write_data(path: Path, p, x, v):
    lines = ["tiny analysis test box", "", f"{len(x)} atoms", "1 atom types", "",
             f"0.0 {p['L']!r} xlo xhi", f"0.0 {p['L']!r} ylo yhi", "-0.5 0.5 zlo zhi", "",
             "Atoms # sphere", ""]
    for i, xi in enumerate(x, start=1):
        lines.append(f"{i} 1 {2 * p['r']!r} 1.0 {xi[0]!r} {xi[1]!r} 0.0")
    lines += ["", "Velocities", ""]
    for i, vi in enumerate(v, start=1):
        lines.append(f"{i} {vi[0]!r} {vi[1]!r} 0.0 0.0 0.0 0.0")
    path.write_text("\n".join(lines) + "\n")


def run_tiny_case(case: Path, p=TINY, snapshot_hook=None):
    """Run the tiny box and write the case folder of the contract; return its parameters.

    ``snapshot_hook(lmp, step)`` is called at every dump step, after LAMMPS
    wrote the frame, with the live instance.
    """
    case.mkdir(parents=True, exist_ok=True)
    p = dict(p)
    p["g"] = p["C_E"] * p["v0"] ** 2 / (2 * p["L"])
    p["steps"] = int(round(p["duration"] / p["dt"]))
    x, v = _initial_state(p)
    _write_data(case / "data.lammps", p, x, v)
    thermo = ["step", "time", "ke", "pe", "etotal", "v_px", "v_py", "c_enc[1]", "c_enc[2]"]
    thermo += [f"f_walls[{k}]" for k in range(1, 13)]
    script = f"""
units lj
dimension 2
atom_style sphere
boundary f f p
read_data {case / 'data.lammps'}
set type 1 mass {p['m']!r}
pair_style harmonic/stochastic {p['C_I']!r} {12345 + p['seed']} vicinity 2.0
pair_coeff * * {p['K']!r}
compute enc all pair harmonic/stochastic
fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE
fix integrate all nve
fix gravity all gravity {p['g']!r} vector 1 0 0
fix_modify gravity energy yes
fix flat all enforce2d
neighbor 0.3 bin
neigh_modify every 1 delay 0 check yes
timestep {p['dt']!r}
variable px equal mass(all)*vcm(all,x)
variable py equal mass(all)*vcm(all,y)
variable contacts atom f_HARMONIC_STOCHASTIC_ENCOUNTERS
thermo_style custom {' '.join(thermo)}
thermo_modify norm no
thermo {ROW_STEPS}
dump snap all custom {DUMP_STEPS} {case / 'dump.lammpstrj'} id type x y z vx vy vz v_contacts
dump_modify snap sort id time yes format float %.17g
"""
    (case / "in.lammps").write_text(script + f"run {p['steps']}\n")
    rows = []
    lmp = make_lammps(["-log", str(case / "log.lammps")])
    try:
        lmp.commands_string(script)
        lmp.command("run 0 post no")
        rows.append(dict(lmp.last_thermo()))
        for _ in range(p["steps"] // ROW_STEPS):
            lmp.command(f"run {ROW_STEPS} pre no post no")
            rows.append(dict(lmp.last_thermo()))
            step = int(rows[-1]["Step"])
            if snapshot_hook is not None and step % DUMP_STEPS == 0:
                snapshot_hook(lmp, step)
    finally:
        lmp.close()
    _write_walls(case / "walls.csv", rows, p)
    _write_summary(case, rows, p)
    return p


def _write_walls(path: Path, rows, p):
    header = ["step", "time"]
    for w in WALLS:
        header += [f"I_{w}", f"hits_{w}", f"P_{w}", f"Pwin_{w}"]
    header += ["px", "py", "ke", "pe", "etotal", "encounters", "interacting"]
    out = [",".join(header)]
    prev = None
    for row in rows:
        t = row["Time"]
        cells = [str(int(row["Step"])), repr(t)]
        for k, w in enumerate(WALLS):
            imp, hits = row[f"f_walls[{3 * k + 1}]"], row[f"f_walls[{3 * k + 2}]"]
            run_p = imp / (p["L"] * t) if t > 0 else 0.0
            if prev is None:
                win = ""
            else:
                win = repr((imp - prev[f"f_walls[{3 * k + 1}]"]) / (p["L"] * (t - prev["Time"])))
            cells += [repr(imp), str(int(hits)), repr(run_p), win]
        cells += [repr(row["v_px"]), repr(row["v_py"]), repr(row["KinEng"]), repr(row["PotEng"]),
                  repr(row["TotEng"]), str(int(row["c_enc[1]"])), str(int(row["c_enc[2]"]))]
        out.append(",".join(cells))
        prev = row
    path.write_text("\n".join(out) + "\n")


def _write_summary(case: Path, rows, p):
    """summary.json of the contract, from the rows LAMMPS gave (what the workflow computes)."""
    t = np.array([r["Time"] for r in rows])
    imp = {w: np.array([r[f"f_walls[{3 * k + 1}]"] for r in rows]) for k, w in enumerate(WALLS)}
    px = np.array([r["v_px"] for r in rows])
    py = np.array([r["v_py"] for r in rows])
    e = np.array([r["TotEng"] for r in rows])
    nmg = p["N"] * p["m"] * p["g"]
    sx, sy = imp["A"] + imp["B"], imp["C"] + imp["D"]
    with np.errstate(invalid="ignore", divide="ignore"):
        # rows before the first hit have nothing to be relative to
        rx = np.where(sx > 0, np.abs(imp["B"] - imp["A"] - (nmg * t - (px - px[0]))) / sx, 0.0)
        ry = np.where(sy > 0, np.abs(imp["D"] - imp["C"] + (py - py[0])) / sy, 0.0)
    window = [0.5 * p["duration"], p["duration"]]
    i0 = int(np.searchsorted(t, window[0] - 1e-9))
    span = t[-1] - t[i0]
    delta_p = ((imp["B"][-1] - imp["B"][i0]) - (imp["A"][-1] - imp["A"][i0])) / (p["L"] * span)
    summary = {
        "status": "completed", "case_id": case.name, "scene": "tiny-analysis-test",
        "preset": "test", **{k: p[k] for k in ("C_E", "C_I", "seed", "dt", "steps", "duration",
                                                "N", "L", "r", "m", "v0", "g", "K", "dimension")},
        "pressure": {w: float(imp[w][-1] / (p["L"] * t[-1])) for w in WALLS},
        "steady_window": window,
        "delta_p": float(delta_p),
        "delta_p_theory": nmg / p["L"],
        "momentum_residual": float(max(rx.max(), ry.max())),
        "energy_rel_error": float(np.max(np.abs(e - e[0]) / abs(e[0]))),
        "encounters": int(rows[-1]["c_enc[1]"]), "interacting_encounters": int(rows[-1]["c_enc[2]"]),
        "wall_seconds": 1.0, "steps_per_second": p["steps"] / 1.0, "code_version": "test",
    }
    (case / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")


@pytest.fixture(scope="module")
def tiny_case(tmp_path_factory):
    """One real case folder, and the velocities LAMMPS held at every dump step (sorted by id)."""
    case = tmp_path_factory.mktemp("out") / "CE0.05_CI0.7_seed3"
    held = {}

    def hook(lmp, step):
        ids = np.array(lmp.numpy.extract_atom("id"), dtype=np.int64)
        v = np.array(lmp.numpy.extract_atom("v"), dtype=float)
        held[step] = v[np.argsort(ids)].copy()

    params = run_tiny_case(case, snapshot_hook=hook)
    return case, params, held


@pytest.mark.lammps
def test_dump_velocities_read_as_lammps_has_them(tiny_case):
    """read_dump and MDAnalysis read our dumps' velocities as LAMMPS held them on the same step.

    The dump text (%.17g) must give the doubles back bit for bit (read_dump's
    values). MDAnalysis stores coordinates and velocities as float32 (its
    Timestep dtype is fixed), so its values, and read_dump's float32
    velocities that the analysis histograms, must equal LAMMPS's doubles
    rounded to float32, exactly.
    """
    case, params, held = tiny_case
    assert len(held) == params["steps"] // DUMP_STEPS  # every dump step was seen
    with CaseDump(case / "dump.lammpstrj", params["dt"]) as dump:
        assert dump.has_written_time
        assert np.allclose(dump.times, dump.steps * params["dt"], rtol=0, atol=1e-12)
        frames = dump.frames
        assert frames.values.shape == (len(dump.steps), params["N"], 9)
        assert frames.column("id")[0].tolist() == list(range(1, params["N"] + 1))
        text = np.stack([frames.column(c) for c in ("vx", "vy", "vz")], axis=2)
        as_float32 = frames.velocities(3)
        u = dump.universe
        assert u.trajectory.n_frames == len(dump.steps)
        compared = 0
        for ts in u.trajectory:
            assert np.array_equal(ts.velocities, as_float32[ts.frame])
            assert np.array_equal(ts.data["v_contacts"], frames.column("v_contacts")[ts.frame])
            step = int(dump.steps[ts.frame])
            if step not in held:
                continue
            assert np.array_equal(text[ts.frame], held[step])
            assert ts.velocities.dtype == np.float32
            assert np.array_equal(ts.velocities, held[step].astype(np.float32))
            compared += 1
        assert compared == len(held)
    # collisions happened, so the velocities compared are not just the initial +-1
    last = held[max(held)]
    assert np.any(np.abs(np.abs(last[:, 0]) - 1.0) > 1e-3)


@pytest.mark.lammps
def test_wall_pressure_on_real_walls(tiny_case):
    """On LAMMPS's walls.csv: the momentum identity holds to round-off, delta_p as the summary has it."""
    case, params, _ = tiny_case
    summary = read_summary(case / "summary.json")
    walls = read_walls(case / "walls.csv")
    res = WallPressure(walls, params["N"], params["m"], params["g"], params["L"],
                       summary["steady_window"], r=params["r"], v0=params["v0"]).run().results
    assert min(res.hits.values()) > 10
    assert res.momentum_residual < 1e-9
    assert res.delta_p == pytest.approx(summary["delta_p"], rel=1e-12)
    t0, t1 = res.steady_window
    i0, i1 = np.searchsorted(walls["time"], [t0, t1])
    dpx = walls["px"][i1] - walls["px"][i0]
    # doc/model.md 2: the whole deviation from N m g / L is the gas's momentum change
    assert res.delta_p_theory - res.delta_p == pytest.approx(dpx / (params["L"] * (t1 - t0)),
                                                             rel=1e-8)
    assert res.delta_p_err > 0
    assert res.energy_rel_error == pytest.approx(summary["energy_rel_error"], rel=1e-12)
    # kT from the kinetic energy: the initial state has kT = m v0^2 = 1 exactly
    assert res.kT_kinetic == pytest.approx(1.0, rel=0.05)


@pytest.mark.lammps
def test_velocity_distribution_on_real_dump(tiny_case):
    """The v_x analysis over the last half of the tiny run: contacts seen, kT as m <v_x^2>."""
    case, params, _ = tiny_case
    with CaseDump(case / "dump.lammpstrj", params["dt"]) as dump:
        frames = dump.frames_in_window(5.0, 10.0)
        assert frames.size == 11
        vd = VelocityDistribution(dump.universe.atoms, m=params["m"], n_null=50,
                                  free_flight=(params["v0"], 0.01)).run(frames=frames)
    r = vd.results
    assert r.vx.n_samples == 11 * params["N"]
    assert r.contact_fraction > 0  # v_contacts > 0 for some atoms in some frames
    # collisions took most particles off the free-flight band |v_x| = v0
    assert r.free_flight_fraction < 0.5
    assert r.vx.kT_moment == pytest.approx(np.mean(r.samples["vx"].astype(float) ** 2), rel=1e-12)
    assert r.vx.kT == pytest.approx(r.vx.kT_moment, rel=0.3)
    assert params["N"] <= r.n_eff <= r.vx.n_samples


@pytest.mark.lammps
def test_case_velocities_from_read_dump_equal_mdanalysis(tiny_case):
    """analyse_case's histograms and fits (read_dump's arrays) are VelocityDistribution's on
    the MDAnalysis Universe of the same dump, number for number."""
    case, params, _ = tiny_case
    g = float(read_summary(case / "summary.json")["g"])
    band = (params["v0"], free_flight_half_width(params["v0"], g, params["L"]))
    ours = analyse_case(case, window=(5.0, 10.0), n_null=50, write=False).velocity
    with CaseDump(case / "dump.lammpstrj", params["dt"]) as dump:
        theirs = VelocityDistribution(dump.universe.atoms, m=params["m"], n_null=50,
                                      free_flight=band).run(
            frames=dump.frames_in_window(5.0, 10.0)).results
    assert ours.vx.n_samples == theirs.vx.n_samples == 11 * params["N"]
    for key in ("vx", "vy", "speed"):
        a, b = ours[key], theirs[key]
        assert np.array_equal(a.edges, b.edges) and np.array_equal(a.pdf, b.pdf)
        assert (a.kT, a.kT_err, a.r2, a.kT_moment) == (b.kT, b.kT_err, b.r2, b.kT_moment)
    assert np.array_equal(ours.samples["vx"], theirs.samples["vx"].astype(np.float32))
    assert np.array_equal(ours.r2_null, theirs.r2_null)
    for key in ("mean_vx", "tau_frames", "n_eff", "contact_fraction", "free_flight_fraction"):
        assert ours[key] == theirs[key], key
    assert 0 < ours.contact_fraction < 1 and 0 < ours.free_flight_fraction < 1


def _copy_case(tiny_case, out: Path, **summary_changes) -> Path:
    case, _, _ = tiny_case
    dest = out / case.name
    shutil.copytree(case, dest)
    if summary_changes:
        s = json.loads((dest / "summary.json").read_text())
        s.update(summary_changes)
        (dest / "summary.json").write_text(json.dumps(s))
    return dest


@pytest.mark.lammps
def test_report_from_tiny_real_case(tiny_case, tmp_path):
    """python -m report on a real case: results written back, figures, report, video."""
    import imageio_ffmpeg

    out = tmp_path / "OUT"
    out.mkdir()
    case = _copy_case(tiny_case, out, video=True)
    record = (case / "summary.json").read_bytes()
    proc = subprocess.run([sys.executable, "-m", "report", str(out), "--quiet",
                           "--null-draws", "40"], cwd=REPO, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "report:" in proc.stdout
    for name in ("fig2_pressure", "fig3_velocity", "fig4_r2", "fig5_delta_p"):
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert b"<svg" in (out / f"{name}.svg").read_bytes()[:2000]
    # the workflow's record is only read; the analysis's results are beside it
    assert (case / "summary.json").read_bytes() == record
    s = {**json.loads(record), **json.loads((case / "analysis.json").read_text())}
    assert s["status"] == "completed" and s["delta_p"] == pytest.approx(s["analysis"]["delta_p"])
    assert s["mb"]["r2"] < 1.0 and s["mb"]["kT"] > 0
    lo, hi = s["delta_p_ci"]
    assert lo < s["analysis"]["delta_p"] < hi
    l_free = 1.0 / (4 * math.sqrt(2) * s["r"] * s["N"] / s["L"] ** 2)
    assert s["Kn"] == pytest.approx(l_free / (s["C_I"] ** 2 * s["L"]))
    assert s["analysis"]["velocity_window"] == pytest.approx([5.0, 10.0], abs=1e-9)
    # analysis.csv agrees with the case's analysis.json
    with (out / "analysis.csv").open(newline="") as fh:
        header, row = list(csv.reader(fh))[:2]
    cols = dict(zip(header, row))
    assert float(cols["mb_r2"]) == s["mb"]["r2"]
    assert float(cols["delta_p_ci_0"]) == lo
    # the report is filled from this run's numbers
    md = (out / "report.md").read_text()
    assert case.name in md
    # 10 time units, under two free-flight round trips: a plumbing check, no physics verdict;
    # only the exact momentum identity is judged (findings.csv, one row per finding)
    assert "This run is a plumbing check: 10 time units" in md
    with (out / "findings.csv").open(newline="") as fh:
        findings = {r["id"]: r for r in csv.DictReader(fh)}
    assert findings["identity"]["verdict"] == "reproduced"
    assert int(findings["identity"]["cases"]) == 1
    others = [r for k, r in findings.items() if k != "identity"]
    assert len(others) >= 15
    assert all(r["verdict"] == "not applicable" and r["reason"].startswith("plumbing check")
               for r in others), others
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 4
    # the scene asked for a video: every snapshot is a frame
    video = case / "video.mp4"
    assert video.read_bytes()[4:8] == b"ftyp"
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert frames == params_frames(case)


def params_frames(case: Path) -> int:
    return read_dump(case / "dump.lammpstrj").n_frames


@pytest.mark.lammps
def test_report_rerun_is_idempotent_and_skips_failed(tiny_case, tmp_path):
    """A second report rewrites the same results; a failed case is listed, not analysed."""
    from report.build import make_report

    out = tmp_path / "OUT"
    out.mkdir()
    case = _copy_case(tiny_case, out)
    bad = out / "CE0_CI0.5_seed9"
    bad.mkdir()
    (bad / "summary.json").write_text(json.dumps({"status": "failed", "case_id": bad.name,
                                                  "error": "LAMMPS stopped: lost atoms"}))
    record = (case / "summary.json").read_bytes()
    first = make_report(out, n_null=20, videos=False)
    s1 = json.loads((case / "analysis.json").read_text())
    written = {p.name: p.read_bytes() for p in out.iterdir()
               if p.suffix in (".md", ".html", ".csv", ".png", ".svg")}
    second = make_report(out, n_null=20, videos=False)
    s2 = json.loads((case / "analysis.json").read_text())
    assert s1 == s2
    # the same bytes again, figures too (an SVG's ids from a fixed salt)
    assert {"fig2_pressure.svg", "fig2_pressure.png", "report.md"} <= set(written)
    for name, text in written.items():
        assert (out / name).read_bytes() == text, name
    assert (case / "summary.json").read_bytes() == record
    assert len(first.cases) == len(second.cases) == 1
    assert first.failed == [(bad.name, "LAMMPS stopped: lost atoms")]
    assert "lost atoms" in (out / "report.md").read_text()
    assert not (case / "video.mp4").exists()
    # analysis.csv has a row per analysed case; the failed one is listed in the report
    with (out / "analysis.csv").open(newline="") as fh:
        rows = list(csv.reader(fh))
    k = rows[0].index("case_id")
    assert [r[k] for r in rows[1:]] == [case.name]
