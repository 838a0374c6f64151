"""``python -m studies bench``: what the project's styles cost against LAMMPS's own.

The paper's box (and boxes of 10x and 100x as many particles at the same
density), the same initial state, dt and steps, run with four sets of styles:

(a) ours:     pair harmonic/stochastic (CI = 1), fix wall/impulse, fix nve
(b) granular: pair gran/hooke (kn = K, all else 0), fix wall/reflect, fix nve/sphere
(c) harmonic: pair harmonic/cut (k = K/2, cutoff 2r), fix wall/harmonic, fix nve
(d) floor:    pair zero (cutoff of the vicinity), fix wall/reflect, fix nve

all with fix gravity and fix enforce2d. CI = 1 makes (a) the deterministic soft
sphere gas that (b) and (c) compute. Every figure is the median over repeats,
the variants interleaved so that a noisy machine slows all of them alike. Each
run's LAMMPS timing breakdown (Pair, Neigh, Comm, Modify, Other) says where
the time goes. Output: bench.csv, bench.png and bench.svg, and a table on stdout.

``--scaling`` measures the strong scaling instead (doc/scaling.md):
ours at N = 102400 (a 320 x 320 grid, the paper's density) on 1 and 2 MPI
ranks, the rank counts interleaved repeat by repeat, and the speed-up
steps/s(2 ranks) / steps/s(1 rank); its rows are merged into bench.csv
(column ``speedup``), with LAMMPS's own "% CPU use" of each run and the load
average of the machine, so that a figure taken on a busy machine says so.

``--presets`` compares the project's presets on the paper's case
(doc/accuracy.md): scenes/paper.toml at (C_E, C_I) = (0.05, 0.7), seed 1, run
through the workflow's executor as ``python -m workflow run`` would, one at a
time and interleaved repeat by repeat: ``exact`` (fix nve/subcycle, dt 0.01,
K = 1e6) and ``fast`` (Verlet, dt 2e-4, K = 1e4) over the paper's 500 time
units, and ``paper`` (Verlet, dt 1e-5, K = 1e6) over a shorter run whose wall
time is extrapolated (a run's cost is proportional to its duration; the
factor is printed). It prints steps and wall time side by side and the ratios
against exact: steps of dt = 1e-5 / steps of exact, wall time fast / exact,
wall time paper / exact, with the issue's targets (100, 30, 300), and the same
two ratios in processor time (the wall time times the share of it the case's
process was on a core: on a shared machine the wall time also counts the waits
for a core); its rows (``preset-exact``, ``preset-fast``, ``preset-paper``) are
merged into bench.csv.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workflow.cli_base import OneLineParser, above, at_least
from workflow.plugin import BUILD_DIR, REPO_ROOT

VENV_BIN = Path(sys.prefix) / "bin"

# the paper's values (doc/model.md 1)
RADIUS, MASS, V0, SPACING = 0.2, 1.0, 1.0, 1.0
K = MASS * (2 * math.sqrt(2) * V0) ** 2 / (2 * (RADIUS / 100) ** 2)  # 1e6
G = 0.05 * V0**2 / (2 * 20.0)  # C_E = 0.05 in the paper's box
DT = 1e-5

VARIANTS = {
    "ours": "harmonic/stochastic + wall/impulse + nve",
    "granular": "gran/hooke + wall/reflect + nve/sphere",
    "harmonic": "harmonic/cut + wall/harmonic + nve",
    "floor": "zero + wall/reflect + nve",
}

# (grid nx, ny, steps): same density as the paper's box, about a second a run
# (the largest, for --scaling, about 3 s on one rank)
SIZES = {400: (20, 20, 100000), 4000: (80, 50, 10000), 40000: (200, 200, 1000),
         102400: (320, 320, 1000)}
SCALING_N = 102400
#: the issue's target for 2 ranks against 1 at N >= 1e5
SCALING_TARGET = 1.6


@dataclass
class Measurement:
    variant: str
    n: int
    ranks: int
    steps: int
    steps_per_second: float
    breakdown: dict[str, float]  # percent of the loop time; "CPU" = LAMMPS's % CPU use


def write_state(path: Path, nx: int, ny: int, seed: int = 1) -> tuple[float, float]:
    """The grid of the paper (spacing 1, offset half a spacing), velocities +-v0."""
    lx, ly = nx * SPACING, ny * SPACING
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * SPACING, (np.arange(ny) + 0.5) * SPACING, indexing="ij")
    rng = np.random.default_rng(seed)
    v = rng.choice([-V0, V0], size=(nx * ny, 2))
    lines = [
        "benchmark box", "", f"{nx * ny} atoms", "1 atom types", "",
        f"0.0 {lx!r} xlo xhi", f"0.0 {ly!r} ylo yhi", "-0.5 0.5 zlo zhi", "", "Atoms # sphere", "",
    ]
    xs, ys = gx.ravel().tolist(), gy.ravel().tolist()
    lines += [f"{i + 1} 1 {2 * RADIUS!r} 1.0 {x!r} {y!r} 0.0" for i, (x, y) in enumerate(zip(xs, ys))]
    lines += ["", "Velocities", ""]
    lines += [f"{i + 1} {a!r} {b!r} 0.0 0.0 0.0 0.0" for i, (a, b) in enumerate(v.tolist())]
    path.write_text("\n".join(lines) + "\n")
    return lx, ly


def _box(data: Path) -> tuple[float, float]:
    """``(lx, ly)`` of a data file written by :func:`write_state` (the box starts at 0)."""
    sizes = {}
    for line in data.read_text().splitlines()[:20]:
        parts = line.split()
        if len(parts) == 4 and parts[2] in ("xlo", "ylo"):
            sizes[parts[2][0]] = float(parts[1]) - float(parts[0])
    return sizes["x"], sizes["y"]


def input_text(variant: str, data: Path, steps: int, skin: float) -> str:
    head = [
        "units lj", "dimension 2", "atom_style sphere", "boundary f f p",
        f"read_data {data}", f"set group all mass {MASS!r}",
        f"neighbor {skin} bin", "neigh_modify every 1 delay 0 check yes", f"timestep {DT!r}",
    ]
    # the centre reflects a radius inside the box, where the surface meets the face; plain
    # numbers: fix wall/reflect evaluates a variable coordinate every step, which cost the
    # floor and gran/hooke about a quarter of their speed at N = 400
    lx, ly = _box(data)
    reflect = (f"fix walls all wall/reflect xlo {RADIUS!r} xhi {lx - RADIUS!r} "
               f"ylo {RADIUS!r} yhi {ly - RADIUS!r}")
    body = {
        "ours": [
            "pair_style harmonic/stochastic 1.0 12345", f"pair_coeff * * {K!r}",
            "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE", "fix integrate all nve",
        ],
        "granular": [
            f"pair_style gran/hooke {K!r} 0.0 0.0 0.0 0.0 0", "pair_coeff * *", "comm_modify vel yes",
            reflect, "fix integrate all nve/sphere",
        ],
        "harmonic": [
            "pair_style harmonic/cut", f"pair_coeff * * {K / 2!r} {2 * RADIUS!r}",
            # E = eps (r - rc)^2 within rc = r of a wall: a wall as stiff as a contact
            f"fix walls all wall/harmonic xlo EDGE {K / 2!r} 1.0 {RADIUS!r} xhi EDGE {K / 2!r} 1.0 {RADIUS!r}"
            f" ylo EDGE {K / 2!r} 1.0 {RADIUS!r} yhi EDGE {K / 2!r} 1.0 {RADIUS!r}",
            "fix integrate all nve",
        ],
        "floor": [f"pair_style zero {4 * RADIUS!r}", "pair_coeff * *", reflect, "fix integrate all nve"],
    }[variant]
    tail = [f"fix gravity all gravity {G!r} vector 1 0 0", "fix flat all enforce2d", "thermo_modify norm no",
            f"thermo {steps}", f"run {steps}"]
    return "\n".join(head + body + tail) + "\n"


_SECTIONS = ("Pair", "Neigh", "Comm", "Output", "Modify", "Other")


def parse_log(text: str) -> tuple[float, dict[str, float]]:
    """Steps/s and the timing breakdown (percent) from a LAMMPS screen output."""
    match = re.search(r"Performance:.*?([0-9.]+) timesteps/s", text)
    if not match:
        raise RuntimeError("no 'Performance:' line in the LAMMPS output:\n" + text[-1500:])
    breakdown = {}
    # below 100% per rank when the machine is shared: the run waited for a core
    cpu = re.search(r"([0-9.]+)% CPU use with", text)
    if cpu:
        breakdown["CPU"] = float(cpu.group(1))
    for name in _SECTIONS:
        row = re.search(rf"^{name}\s*\|.*\|\s*([0-9.]+)\s*$", text, re.M)
        if row:
            breakdown[name] = float(row.group(1))
    return float(match.group(1)), breakdown


def run_one(variant: str, data: Path, steps: int, ranks: int, skin: float, workdir: Path) -> tuple[float, dict]:
    infile = workdir / f"in.{variant}"
    infile.write_text(input_text(variant, data, steps, skin))
    cmd = [str(VENV_BIN / "lmp"), "-in", str(infile), "-log", "none", "-nocite"]
    if ranks > 1:
        cmd = [str(VENV_BIN / "mpiexec"), "-n", str(ranks)] + cmd
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=workdir, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f"{variant} failed:\n{proc.stdout[-1500:]}{proc.stderr[-500:]}")
    return parse_log(proc.stdout)


def measure(sizes, variants, repeats, ranks_at_largest, skin, progress=print) -> list[Measurement]:
    results: list[Measurement] = []
    with tempfile.TemporaryDirectory(prefix="bench-") as tmp:
        workdir = Path(tmp)
        plan = [(n, 1) for n in sizes]
        if ranks_at_largest > 1:
            plan.append((max(sizes), ranks_at_largest))
        for n, ranks in plan:
            nx, ny, steps = SIZES[n]
            data = workdir / f"box{n}.data"
            if not data.exists():
                write_state(data, nx, ny)
            samples: dict[str, list[tuple[float, dict]]] = {v: [] for v in variants}
            for rep in range(repeats):
                for variant in variants:
                    t0 = time.perf_counter()
                    samples[variant].append(run_one(variant, data, steps, ranks, skin, workdir))
                    progress(f"  N={n:<6d} ranks={ranks} {variant:9s} repeat {rep + 1}/{repeats}: "
                             f"{samples[variant][-1][0]:10.0f} steps/s ({time.perf_counter() - t0:.1f} s)")
            for variant in variants:
                rates = [s[0] for s in samples[variant]]
                median = statistics.median(rates)
                # the breakdown of the run closest to the median
                closest = min(samples[variant], key=lambda s: abs(s[0] - median))
                results.append(Measurement(variant, n, ranks, steps, median, closest[1]))
    return results


def measure_scaling(repeats: int, skin: float, ranks: int = 2, variant: str = "ours",
                    progress=print) -> list[Measurement]:
    """Strong scaling at N = SCALING_N: 1 and ``ranks`` ranks, interleaved repeat by repeat.

    Interleaving makes a change of the machine's load between repeats slow
    both rank counts alike; each figure is the median over the repeats.
    """
    nx, ny, steps = SIZES[SCALING_N]
    samples: dict[int, list[tuple[float, dict]]] = {1: [], ranks: []}
    with tempfile.TemporaryDirectory(prefix="bench-scaling-") as tmp:
        workdir = Path(tmp)
        data = workdir / f"box{SCALING_N}.data"
        write_state(data, nx, ny)
        for rep in range(repeats):
            for r in (1, ranks):
                t0 = time.perf_counter()
                samples[r].append(run_one(variant, data, steps, r, skin, workdir))
                rate, b = samples[r][-1]
                progress(f"  N={SCALING_N} ranks={r} {variant} repeat {rep + 1}/{repeats}: "
                         f"{rate:10.1f} steps/s, {b.get('CPU', math.nan):.0f}% CPU use "
                         f"({time.perf_counter() - t0:.1f} s)")
    results = []
    for r, runs in samples.items():
        median = statistics.median(s[0] for s in runs)
        closest = min(runs, key=lambda s: abs(s[0] - median))
        results.append(Measurement(variant, SCALING_N, r, steps, median, closest[1]))
    return results


def speedup(results: list[Measurement], m: Measurement) -> float | None:
    """steps/s of ``m`` over that of the same variant and N on one rank (None on one rank)."""
    if m.ranks == 1:
        return None
    one = [x for x in results if (x.variant, x.n, x.ranks) == (m.variant, m.n, 1)]
    return m.steps_per_second / one[0].steps_per_second if one else None


def ratios(results: list[Measurement]) -> list[dict]:
    """a/b, a/c, a/d per size and rank count, and the 2-rank speed-up of each variant."""
    by = {(m.variant, m.n, m.ranks): m.steps_per_second for m in results}
    rows = []
    for n, ranks in sorted({(m.n, m.ranks) for m in results}):
        ours = by.get(("ours", n, ranks))
        row = {"N": n, "ranks": ranks}
        for other in ("granular", "harmonic", "floor"):
            if ours and by.get((other, n, ranks)):
                row[f"ours/{other}"] = ours / by[(other, n, ranks)]
        rows.append(row)
    for variant in VARIANTS:
        multi = [(n, r) for (v, n, r) in by if v == variant and r > 1]
        for n, r in multi:
            if (variant, n, 1) in by:
                rows.append({"N": n, "ranks": r, f"speedup_{variant}": by[(variant, n, r)] / by[(variant, n, 1)]})
    return rows


def instructions_per_step(variant: str, skin: float, steps: int = 2000) -> float:
    """Instructions per step of the N = 400 box under callgrind: repeatable on a busy machine.

    Two runs, of `steps` and of 2 `steps`; the difference removes start-up and set-up.
    """
    totals = []
    with tempfile.TemporaryDirectory(prefix="bench-cg-") as tmp:
        workdir = Path(tmp)
        data = workdir / "box400.data"
        write_state(data, *SIZES[400][:2])
        import lammps

        binary = Path(lammps.__file__).parent / "lmp"
        env = {"LD_LIBRARY_PATH": str(Path(sys.prefix) / "lib"), "LAMMPS_PLUGIN_PATH": str(BUILD_DIR),
               "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"}
        for n in (steps, 2 * steps):
            infile = workdir / f"in.{variant}.{n}"
            infile.write_text(input_text(variant, data, n, skin))
            out = workdir / f"cg.{n}"
            proc = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(binary),
                                   "-in", str(infile), "-log", "none", "-screen", "none"],
                                  capture_output=True, text=True, cwd=workdir, env=env, timeout=3600)
            if proc.returncode != 0:
                raise RuntimeError(f"callgrind of {variant} failed: {proc.stderr[-800:]}")
            summary = re.search(r"^summary:\s*(\d+)", out.read_text(), re.M)
            totals.append(int(summary.group(1)))
    return (totals[1] - totals[0]) / steps


CSV_COLUMNS = (["variant", "styles", "N", "ranks", "steps", "dt", "steps_per_second",
                "atom_steps_per_second"] + [f"pct_{s.lower()}" for s in _SECTIONS]
               + ["pct_cpu_use", "speedup", "load_average"]
               # --presets rows (preset_rows)
               + ["integrator", "K", "duration", "wall_seconds", "measured_duration",
                  "measured_wall_seconds", "extrapolation_factor", "energy_rel_error",
                  "momentum_residual", "rk4_substeps", "contacts_resolved", "exact_contacts",
                  "paper_steps_over_steps",
                  "fast_wall_over_wall", "paper_wall_over_wall", "cpu_seconds",
                  "measured_cpu_seconds", "fast_cpu_over_cpu", "paper_cpu_over_cpu"])


def write_csv(results: list[Measurement], out: Path, merge: bool = False,
              load: str = "", extra_rows: list[dict] = ()) -> Path:
    """bench.csv; with ``merge``, rows of an existing bench.csv for other (variant, N, ranks)
    kept. ``extra_rows`` are rows already made (``--presets``: :func:`preset_rows`)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "bench.csv"
    rows = []
    for m in results:
        up = speedup(results, m)
        rows.append(dict(zip(CSV_COLUMNS, [
            m.variant, VARIANTS[m.variant], m.n, m.ranks, m.steps, DT,
            f"{m.steps_per_second:.1f}", f"{m.steps_per_second * m.n:.4g}",
            *[m.breakdown.get(s, "") for s in _SECTIONS], m.breakdown.get("CPU", ""),
            "" if up is None else f"{up:.3f}", load])))
    rows += list(extra_rows)
    if merge and path.exists():
        with path.open(newline="") as fh:
            new = {(r["variant"], str(r["N"]), str(r["ranks"])) for r in rows}
            rows = [r for r in csv.DictReader(fh)
                    if (r.get("variant"), r.get("N"), r.get("ranks")) not in new] + rows
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    return path


def load_average() -> str:
    """The machine's 1, 5 and 15 minute load averages and its core count, as one cell."""
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} cores"


def write_outputs(results: list[Measurement], out: Path) -> None:
    write_csv(results, out, load=load_average())
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for variant in VARIANTS:
        pts = sorted((m.n, m.steps_per_second * m.n) for m in results if m.variant == variant and m.ranks == 1)
        if pts:
            left.plot(*zip(*pts), marker="o", label=f"{variant}: {VARIANTS[variant]}")
    left.set(xscale="log", yscale="log", xlabel="N (particles)", ylabel="atom-steps per second (1 rank)",
             title="cost against N at the paper's density")
    left.legend(fontsize=7)
    sizes = sorted({m.n for m in results if m.ranks == 1})
    width = 0.8 / max(1, len(VARIANTS) - 1)
    by = {(m.variant, m.n, m.ranks): m.steps_per_second for m in results}
    for k, other in enumerate(("granular", "harmonic", "floor")):
        values = [by.get(("ours", n, 1), math.nan) / by.get((other, n, 1), math.nan) for n in sizes]
        right.bar(np.arange(len(sizes)) + k * width, values, width, label=f"ours / {other}")
    right.axhline(1.0, color="k", lw=0.8)
    right.set_xticks(np.arange(len(sizes)) + width, [str(n) for n in sizes])
    right.set(xlabel="N", ylabel="steps/s ratio", title="ours against LAMMPS's styles (>1: ours faster)")
    right.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "bench.png", dpi=120)
    fig.savefig(out / "bench.svg")
    plt.close(fig)


def format_table(results: list[Measurement]) -> str:
    lines = [f"{'variant':10s} {'N':>6s} {'ranks':>5s} {'steps/s':>10s}  pair% neigh% comm% modify% other%"]
    for m in results:
        b = m.breakdown
        lines.append(f"{m.variant:10s} {m.n:6d} {m.ranks:5d} {m.steps_per_second:10.0f}  "
                     + " ".join(f"{b.get(s, float('nan')):5.1f}" for s in ("Pair", "Neigh", "Comm", "Modify", "Other")))
    lines.append("")
    for row in ratios(results):
        rest = ", ".join(f"{k} = {v:.2f}" for k, v in row.items() if k not in ("N", "ranks"))
        lines.append(f"N = {row['N']:<6d} ranks = {row['ranks']}: {rest}")
    return "\n".join(lines)


def _sizes(text: str) -> list[int]:
    """``--sizes``: a comma list of the N values of :data:`SIZES`."""
    try:
        sizes = [int(s) for s in text.split(",")]
    except ValueError:
        sizes = []
    if not sizes or any(n not in SIZES for n in sizes):
        raise argparse.ArgumentError(None, "--sizes must be a comma list of "
                                     f"{', '.join(map(str, SIZES))}, got {text!r}")
    return sizes


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m studies bench", lead="error: studies bench: ",
                           hint=" (see python -m studies bench --help)",
                           description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("OUT-bench"), help="output folder (OUT-bench)")
    parser.add_argument("--repeats", type=at_least(1, "must be >= 1"), default=3,
                        help="runs per figure, median taken (3)")
    parser.add_argument("--sizes", type=_sizes, default="400,4000,40000",
                        help="N values among 400, 4000, 40000, 102400")
    parser.add_argument("--ranks", type=at_least(1, "must be >= 1"), default=2,
                        help="MPI ranks for the largest N (2; 1 = skip)")
    parser.add_argument("--skin", type=above(0, "must be > 0"), default=0.1,
                        help="neighbor skin, the same for all (0.1)")
    parser.add_argument("--scaling", action="store_true",
                        help=f"only the strong scaling: ours at N = {SCALING_N} on 1 and --ranks "
                        "ranks, merged into bench.csv")
    parser.add_argument("--presets", action="store_true",
                        help="only the presets side by side at (C_E, C_I) = (0.05, 0.7): exact "
                        "(fix nve/subcycle) and fast over --duration, paper over "
                        "--paper-duration extrapolated to --duration, merged into bench.csv")
    parser.add_argument("--duration", type=above(0, "must be > 0"), default=500.0,
                        help="with --presets: time units of exact and fast (500, the paper's)")
    parser.add_argument("--paper-duration", type=above(0, "must be > 0"), default=5.0,
                        help="with --presets: time units the paper preset runs, extrapolated "
                        "to --duration (5)")
    parser.add_argument("--instructions", action="store_true",
                        help="also count instructions per step at N = 400 under valgrind's callgrind")
    args = parser.parse_args(argv)
    sizes = args.sizes
    if args.scaling and args.presets:
        print("error: studies bench: --scaling and --presets are separate runs", file=sys.stderr)
        return 2
    if args.scaling:
        return scaling_main(args)
    if args.presets:
        return presets_main(args)
    print(f"benchmark: dt = {DT}, K = {K:g}, N in {sizes}, {args.repeats} repeats, skin {args.skin}")
    results = measure(sizes, list(VARIANTS), args.repeats, args.ranks, args.skin)
    write_outputs(results, args.out)
    print(format_table(results))
    if args.instructions:
        counts = {v: instructions_per_step(v, args.skin) for v in VARIANTS}
        with open(args.out / "instructions.csv", "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["variant", "styles", "N", "instructions_per_step"])
            for v, c in counts.items():
                writer.writerow([v, VARIANTS[v], 400, f"{c:.0f}"])
        print("instructions per step at N = 400 (callgrind): "
              + ", ".join(f"{v} {c:,.0f}" for v, c in counts.items()))
        print("ratios (fewer is faster): "
              + ", ".join(f"{other}/ours = {counts[other] / counts['ours']:.2f}"
                          for other in ("granular", "harmonic", "floor")))
    print(f"wrote {args.out / 'bench.csv'} and {args.out / 'bench.png'}")
    return 0


def scaling_main(args) -> int:
    """``bench --scaling``: measure, print the speed-up and the load, merge into bench.csv."""
    if args.ranks < 2:
        print("error: studies bench: --scaling needs --ranks >= 2", file=sys.stderr)
        return 2

    def table(results: list[Measurement]) -> str:
        one, many = results
        up = speedup(results, many)
        return (f"N = {SCALING_N}: {one.steps_per_second:.1f} steps/s on 1 rank "
                f"({one.breakdown.get('CPU', math.nan):.0f}% CPU use), "
                f"{many.steps_per_second:.1f} on {args.ranks} "
                f"({many.breakdown.get('CPU', math.nan):.0f}% CPU use): speed-up {up:.2f}x "
                f"(target {SCALING_TARGET}x: {'met' if up >= SCALING_TARGET else 'not met'})")

    return measured_run(
        f"strong scaling: ours at N = {SCALING_N}, dt = {DT}, {SIZES[SCALING_N][2]} steps, "
        f"1 and {args.ranks} ranks, {args.repeats} repeats, skin {args.skin}",
        lambda: measure_scaling(args.repeats, args.skin, args.ranks),
        lambda results, load: (results, []), table, args.out)


def measured_run(plan: str, measure, rows, table, out: Path) -> int:
    """Say ``plan`` and the load average, ``measure()``, merge ``rows(measured, load)``
    (measurements and rows already made) into bench.csv, print ``table(measured)`` and the
    load average after: ``--scaling`` and ``--presets``."""
    before = load_average()
    print(f"{plan}; load average before: {before}")
    measured = measure()
    after = load_average()
    load = f"{before} / {after}"
    results, extra = rows(measured, load)
    path = write_csv(results, out, merge=True, load=load, extra_rows=extra)
    print(table(measured))
    print(f"load average after: {after}")
    print(f"wrote {path}")
    return 0


# ---------------------------------------------------------------------------
# --presets: the project's presets on the paper's case

#: the case the presets are compared on (scenes/paper.toml, seed 1)
PRESET_CASE = {"C_E": 0.05, "C_I": 0.7}
PRESET_STYLES = {
    "exact": "scenes/paper.toml --preset exact: harmonic/stochastic + wall/impulse + "
             "nve/subcycle (dt 0.05, K 1e6, contacts solved exactly or in 200 RK4 sub-steps)",
    "fast": "scenes/paper.toml --preset fast: harmonic/stochastic + wall/impulse + nve "
            "(dt 2e-4, K 1e4)",
    "paper": "scenes/paper.toml --preset paper: harmonic/stochastic + wall/impulse + nve "
             "(dt 1e-5, K 1e6)",
}
#: the issue's targets, against exact: steps of dt = 1e-5, wall time of fast, of paper
PRESET_TARGETS = {"paper_steps_over_steps": 100.0, "fast_wall_over_wall": 30.0,
                  "paper_wall_over_wall": 300.0}


@dataclass
class PresetRun:
    """One preset on the paper's case: measured over ``measured_duration``, figures for
    ``duration`` (``factor`` = duration / measured_duration; 1 when run in full).

    ``wall_seconds`` is the median over repeats of the LAMMPS run commands' wall
    time (summary.json ``wall_seconds``: no start-up, no set-up), times ``factor``.
    ``cpu_seconds`` is the same for their processor time, estimated as the wall
    time times the share of it the case's process was on a core
    (:func:`processor_share`): on a shared machine a run waits for a core, which
    lengthens its wall time but not its processor time.
    """

    preset: str
    integrator: str
    dt: float
    K: float
    duration: float
    measured_duration: float
    measured_steps: int
    measured_wall_seconds: list
    energy_rel_error: float | None
    momentum_residual: float | None
    rk4_substeps: int | None = None
    contacts_resolved: int | None = None
    exact_contacts: int | None = None
    measured_cpu_seconds: list = field(default_factory=list)

    @property
    def factor(self) -> float:
        return self.duration / self.measured_duration

    @property
    def extrapolated(self) -> bool:
        return self.factor != 1.0

    @property
    def steps(self) -> int:
        """Steps over ``duration`` (exact: the run takes duration / dt steps)."""
        return round(self.measured_steps * self.factor)

    @property
    def wall_seconds(self) -> float:
        return statistics.median(self.measured_wall_seconds) * self.factor

    @property
    def cpu_seconds(self) -> float | None:
        """Median processor seconds over repeats, times ``factor`` (None if not measured)."""
        if not self.measured_cpu_seconds:
            return None
        return statistics.median(self.measured_cpu_seconds) * self.factor


def processor_share(run, *args, **kwargs):
    """Call ``run(*args, **kwargs)``, which runs child processes and waits for them;
    return its result and the fraction of its wall time the children spent on a core
    (their user + system time over the elapsed time, at most 1)."""
    import resource

    def used() -> float:
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        return usage.ru_utime + usage.ru_stime

    cpu0, wall0 = used(), time.perf_counter()
    result = run(*args, **kwargs)
    cpu, wall = used() - cpu0, time.perf_counter() - wall0
    return result, (min(1.0, cpu / wall) if wall > 0 else 1.0)


def preset_case(preset: str, duration: float):
    """The paper's case at :data:`PRESET_CASE` with ``preset`` over ``duration`` time units.

    The preset's snapshots (every 1.0 over the second half) are kept; a run too short
    for them takes one every half run instead.
    """
    from workflow.schema import PRESETS, load_scene

    sets = [("C_E", PRESET_CASE["C_E"]), ("C_I", PRESET_CASE["C_I"]), ("seed", 1),
            ("duration", duration)]
    interval = PRESETS[preset]["outputs.dumps.interval"]
    if interval > duration / 2:
        sets.append(("outputs.dumps.interval", duration / 2))
    cases = load_scene(REPO_ROOT / "scenes" / "paper.toml", preset, sets).cases()
    assert len(cases) == 1
    return cases[0]


def measure_presets(duration: float, paper_duration: float, repeats: int,
                    progress=print) -> list[PresetRun]:
    """exact and fast over ``duration``, paper over ``paper_duration`` (extrapolated to
    ``duration``), interleaved repeat by repeat, each through the workflow's executor."""
    from workflow.execute import run_cases

    plan = [("exact", duration), ("fast", duration), ("paper", paper_duration)]
    cases = {p: preset_case(p, d) for p, d in plan}  # every case valid before any runs
    runs: dict[str, PresetRun] = {}
    with tempfile.TemporaryDirectory(prefix="bench-presets-") as tmp:
        for rep in range(repeats):
            for preset, measured in plan:
                case = cases[preset]
                out = Path(tmp) / f"{preset}-{rep}"
                report, share = processor_share(run_cases, [case], out, jobs=1, bars=False,
                                                log=lambda _text: None)
                folder = out / case.case_id
                try:
                    data = json.loads((folder / "summary.json").read_text())
                except (OSError, json.JSONDecodeError):
                    data = {}
                if report.failed or data.get("status") != "completed":
                    raise RuntimeError(f"preset {preset} failed: {data.get('error', '')}\n"
                                       f"{data.get('log_tail', '')[-1500:]}")
                s = case.scene
                run = runs.setdefault(preset, PresetRun(
                    preset, s.run.integrator, s.run.dt, data["K"], duration, measured,
                    data["steps"], [], data["energy_rel_error"], data["momentum_residual"],
                    *((data.get("subcycle") or {}).get(k) for k in (
                        "rk4_substeps", "contacts_resolved", "exact_contacts"))))
                run.measured_wall_seconds.append(data["wall_seconds"])
                cpu = data["wall_seconds"] * share
                run.measured_cpu_seconds.append(cpu)
                progress(f"  {preset:6s} repeat {rep + 1}/{repeats}: {data['steps']} steps over "
                         f"{measured:g} time units in {data['wall_seconds']:.2f} s "
                         f"({share:.0%} on a core: {cpu:.2f} s of processor time)")
    return [runs[p] for p, _ in plan]


def preset_ratios(runs: list[PresetRun], base: PresetRun) -> dict[str, float]:
    """Against ``base``: steps of paper (dt = 1e-5), wall time of fast and of paper."""
    by = {r.preset: r for r in runs}
    out = {}
    if "paper" in by:
        out["paper_steps_over_steps"] = by["paper"].steps / base.steps
    if "fast" in by:
        out["fast_wall_over_wall"] = by["fast"].wall_seconds / base.wall_seconds
    if "paper" in by:
        out["paper_wall_over_wall"] = by["paper"].wall_seconds / base.wall_seconds
    return out


def preset_cpu_ratios(runs: list[PresetRun], base: PresetRun) -> dict[str, float]:
    """Against ``base``: processor time of fast and of paper (runs without it left out)."""
    by = {r.preset: r for r in runs}
    if base.cpu_seconds is None:
        return {}
    return {f"{p}_cpu_over_cpu": by[p].cpu_seconds / base.cpu_seconds
            for p in ("fast", "paper") if p in by and by[p].cpu_seconds is not None}


def preset_rows(runs: list[PresetRun], load: str) -> list[dict]:
    """Rows of bench.csv, one per preset (variant ``preset-<name>``); the ratio columns
    are against that row's preset (on the exact row: the issue's ratios)."""
    rows = []
    for r in runs:
        rate = r.measured_steps / statistics.median(r.measured_wall_seconds)
        row = {"variant": f"preset-{r.preset}", "styles": PRESET_STYLES[r.preset],
               "N": 400, "ranks": 1, "steps": r.steps, "dt": r.dt,
               "steps_per_second": f"{rate:.1f}", "atom_steps_per_second": f"{rate * 400:.4g}",
               "load_average": load, "integrator": r.integrator, "K": f"{r.K:g}",
               "duration": f"{r.duration:g}", "wall_seconds": f"{r.wall_seconds:.4g}",
               "measured_duration": f"{r.measured_duration:g}",
               "measured_wall_seconds": " ".join(f"{w:.4g}" for w in r.measured_wall_seconds),
               "extrapolation_factor": f"{r.factor:g}",
               "energy_rel_error": "" if r.energy_rel_error is None else f"{r.energy_rel_error:.3g}",
               "momentum_residual": "" if r.momentum_residual is None else f"{r.momentum_residual:.3g}",
               "rk4_substeps": "" if r.rk4_substeps is None else r.rk4_substeps,
               "contacts_resolved": "" if r.contacts_resolved is None else r.contacts_resolved,
               "exact_contacts": "" if r.exact_contacts is None else r.exact_contacts}
        row.update({k: f"{v:.4g}" for k, v in preset_ratios(runs, r).items()})
        if r.cpu_seconds is not None:
            row["cpu_seconds"] = f"{r.cpu_seconds:.4g}"
            row["measured_cpu_seconds"] = " ".join(f"{c:.4g}" for c in r.measured_cpu_seconds)
        row.update({k: f"{v:.4g}" for k, v in preset_cpu_ratios(runs, r).items()})
        rows.append(row)
    return rows


def format_presets(runs: list[PresetRun]) -> str:
    """The side-by-side table and the issue's ratios against exact."""
    case = f"(C_E, C_I) = ({PRESET_CASE['C_E']:g}, {PRESET_CASE['C_I']:g})"
    lines = [f"presets at {case}, scenes/paper.toml, seed 1, over {runs[0].duration:g} time "
             "units (wall and processor time of the LAMMPS run commands, median over repeats)",
             f"{'preset':7s} {'integrator':10s} {'dt':>7s} {'K':>7s} {'steps':>12s} "
             f"{'wall s':>9s} {'cpu s':>9s} {'steps/s':>9s} {'energy err':>15s}  measured"]
    for r in runs:
        how = (f"extrapolated x{r.factor:g} from {r.measured_duration:g} time units "
               f"({r.measured_steps:,} steps in {statistics.median(r.measured_wall_seconds):.2f} s)"
               if r.extrapolated else f"in full ({r.duration:g} time units)")
        err = "-" if r.energy_rel_error is None else f"{r.energy_rel_error:.2g}"
        if r.extrapolated:  # not extrapolated: the error over the measured run
            err += f" (over {r.measured_duration:g})"
        rate = r.measured_steps / statistics.median(r.measured_wall_seconds)
        cpu = "-" if r.cpu_seconds is None else f"{r.cpu_seconds:.2f}"
        lines.append(f"{r.preset:7s} {r.integrator:10s} {r.dt:7g} {r.K:7.0e} {r.steps:12,d} "
                     f"{r.wall_seconds:9.2f} {cpu:>9s} {rate:9.3g} {err:>15s}  {how}")
    exact = next(r for r in runs if r.preset == "exact")
    names = {"paper_steps_over_steps": "steps of dt = 1e-5 / steps of exact",
             "fast_wall_over_wall": "wall time fast / exact",
             "paper_wall_over_wall": "wall time paper / exact"}
    lines.append("ratios against exact:")
    for key, value in preset_ratios(runs, exact).items():
        target = PRESET_TARGETS[key]
        lines.append(f"  {names[key]} = {value:.4g} (target >= {target:g}: "
                     f"{'met' if value >= target else 'not met'})")
    cpu = preset_cpu_ratios(runs, exact)
    if cpu:
        # the same comparison in processor time, which waiting for a core does not lengthen
        lines.append("  processor time: " + ", ".join(
            f"{p} / exact = {cpu[f'{p}_cpu_over_cpu']:.4g}" for p in ("fast", "paper")
            if f"{p}_cpu_over_cpu" in cpu))
    return "\n".join(lines)


def presets_main(args) -> int:
    """``bench --presets``: measure, print side by side, merge into bench.csv."""
    if args.paper_duration > args.duration:
        print("error: studies bench: --paper-duration must be at most --duration",
              file=sys.stderr)
        return 2
    from workflow.schema import SceneError

    try:
        for preset, d in (("exact", args.duration), ("fast", args.duration),
                          ("paper", args.paper_duration)):
            preset_case(preset, d)
    except SceneError as err:
        print(f"error: studies bench --presets: {err}", file=sys.stderr)
        return 2
    return measured_run(
        f"presets: exact and fast over {args.duration:g} time units, paper over "
        f"{args.paper_duration:g} (extrapolated to {args.duration:g}), {args.repeats} "
        "repeats, one at a time",
        lambda: measure_presets(args.duration, args.paper_duration, args.repeats),
        lambda runs, load: ([], preset_rows(runs, load)), format_presets, args.out)


if __name__ == "__main__":
    sys.exit(main())
