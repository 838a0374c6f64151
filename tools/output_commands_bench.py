"""The plugin's output fixes against LAMMPS's own output commands, side by side on make run's
cases (doc/studies/2026-12-19-output-fixes.md).

    python tools/output_commands_bench.py OUT CASE_ID[,CASE_ID...] [--variants custom,walls,dump,builtin]
    python tools/output_commands_bench.py OUT --table

Each case of ``make run`` (scenes/paper.toml, preset exact, protocol decisive) is rendered
as the workflow renders it ("custom": fix print/csv and fix snapshots/text), and again with
the wall rows from ``fix ave/time`` ("walls"), the snapshots from ``dump custom`` ("dump"),
or both ("builtin"). The variants of a case run one after the other, their order alternating
from case to case, each as the workflow's runner runs it (a child process, the run in the
same ``run N upto`` pieces) but with LAMMPS's timing breakdown after every piece, then
walls.csv and the dump check are made from its files as the sweep makes them. Per run:
the child's wall and CPU seconds, LAMMPS's Loop, Modify and Output seconds summed over the
pieces, the CPU seconds of walls.csv and the dump check. ``--table`` prints the means per
C_I and make run's simulation time extrapolated over its cases (CPU seconds / 2 cores).
Needs the commit that still has the two fixes.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from workflow import results  # noqa: E402
from workflow.render import prepare  # noqa: E402
from workflow.schema import load_scene  # noqa: E402

VARIANTS = ("custom", "walls", "dump", "builtin")

#: the child: workflow.runner.run_case's pieces, each with the timing breakdown (post yes)
CHILD = """
import json, os, sys, time
from pathlib import Path
from workflow.runner import split_final_run, piece_ends
from workflow.lmp import make_lammps
os.chdir(sys.argv[1])
setup, steps = split_final_run(Path("in.lammps").read_text())
lmp = make_lammps(["-log", "log.lammps", "-screen", "none"])
lmp.commands_string(setup)
for n, end in enumerate(piece_ends(steps)):
    lmp.command(f"run {end} upto{'' if n == 0 else ' pre no'}")
lmp.close()
"""


def make_run_cases() -> dict:
    return {c.case_id: c for c in
            load_scene(ROOT / "scenes/paper.toml", "exact", {}, "decisive", 0).cases()}


def wall_rows_by_ave_time(text: str) -> str:
    """fix print/csv's row -> fix ave/time over one sample, %.17g, the same columns."""
    m = re.search(r'^fix\s+wall_data all print/csv (\d+) (.*) file walls_raw.csv '
                  r'title "(.*)"$', text, re.M)
    every, values, title = m.group(1), m.group(2).split(), m.group(3)
    assert values[0] == "step"    # fix ave/time writes the step first by itself
    names = {"time": "time_row", "dt": "dt_row"}
    lines = [f"variable        {names[v]} equal {v}" for v in values[1:] if v in names]
    values = [f"v_{names[v]}" if v in names else v for v in values[1:]]
    lines.append(f"fix             wall_data all ave/time 1 1 {every} {' '.join(values)} "
                 f'file walls_raw.csv format ,%.17g title1 "# walls_raw" title2 "{title}"')
    return text[:m.start()] + "\n".join(lines) + text[m.end():]


def snapshots_by_dump(text: str) -> str:
    """fix snapshots/text -> dump custom, sort id, time yes, %.17g, the same schedule."""
    m = re.search(r"^fix\s+snapshots all snapshots/text (\d+) file dump.lammpstrj (.*) "
                  r"first (\d+) last (\d+)$", text, re.M)
    if not m:
        return text
    every, columns, first, last = m.groups()
    lines = [f"variable        dump_steps equal stride({first},{last},{every})",
             f"dump            snapshots all custom {every} dump.lammpstrj {columns}",
             "dump_modify     snapshots sort id time yes every v_dump_steps"
             f"{' first yes' if first == '0' else ''} format float %.17g"]
    return text[:m.start()] + "\n".join(lines) + text[m.end():]


def write_variant(rendered, folder: Path, variant: str) -> None:
    if folder.exists():
        shutil.rmtree(folder)
    rendered.write(folder)
    text = rendered.input_text
    if variant in ("walls", "builtin"):
        text = wall_rows_by_ave_time(text)
    if variant in ("dump", "builtin"):
        text = snapshots_by_dump(text)
    (folder / "in.lammps").write_text(text)


def run(folder: Path) -> dict:
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(folder)], cwd=folder,
                            stdout=subprocess.DEVNULL, env={**os.environ, "PYTHONPATH": str(ROOT)})
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if status != 0:
        raise SystemExit(f"error: the run of {folder} failed (status {status})")
    log = (folder / "log.lammps").read_text()

    def total(section):
        return sum(float(x) for x in re.findall(rf"^{section}\s+\|\s+(\S+)", log, re.M))

    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime,
            "loop": sum(float(x) for x in re.findall(r"^Loop time of (\S+)", log, re.M)),
            "modify": total("Modify"), "output": total("Output")}


def measure(out: Path, case_ids: list[str], variants: list[str]) -> None:
    cases = make_run_cases()
    unknown = [c for c in case_ids if c not in cases]
    if unknown:
        raise SystemExit(f"error: not cases of make run: {', '.join(unknown)}")
    with (out / "bench.jsonl").open("a") as log:
        for i, case_id in enumerate(case_ids):
            rendered = prepare(cases[case_id])
            for variant in variants if i % 2 == 0 else variants[::-1]:
                folder = out / case_id / variant
                write_variant(rendered, folder, variant)
                row = run(folder)
                t0 = time.process_time()
                results.write_walls(folder, rendered.case, rendered.derived)
                results.check_dump(folder / "dump.lammpstrj", rendered.derived)
                row["post"] = time.process_time() - t0
                row.update(case=case_id, variant=variant,
                           C_I=cases[case_id].scene.effects.collisions.C_I)
                log.write(json.dumps(row) + "\n")
                log.flush()
                print(f"{case_id:34s} {variant:8s} cpu {row['cpu']:.3f} s, post "
                      f"{row['post']:.3f} s, loop {row['loop']:.3f} s, modify "
                      f"{row['modify']:.3f} s, output {row['output']:.3f} s", flush=True)


def table(out: Path) -> None:
    rows = [json.loads(line) for line in (out / "bench.jsonl").read_text().splitlines()]
    count = collections.Counter(c.scene.effects.collisions.C_I
                                for c in make_run_cases().values())
    variants = [v for v in VARIANTS if any(r["variant"] == v for r in rows)]
    by = collections.defaultdict(list)
    for r in rows:
        by[(r["C_I"], r["variant"])].append(r)
    mean = statistics.mean
    print("CPU seconds per case (the child's and walls.csv's), and LAMMPS's Modify + Output")
    print(f"{'C_I':>4} {'runs':>4} {'cases':>5}" +
          "".join(f" {v + ' cpu':>12} {'mod+out':>8}" for v in variants))
    total = collections.Counter()
    for ci in sorted({r["C_I"] for r in rows}):
        line = f"{ci:>4g} {len(by[(ci, variants[0])]):>4} {count[ci]:>5}"
        for v in variants:
            cpu = mean(r["cpu"] + r["post"] for r in by[(ci, v)])
            line += f" {cpu:>12.3f} {mean(r['modify'] + r['output'] for r in by[(ci, v)]):>8.3f}"
            total[v] += cpu * count[ci]
        print(line)
    print(f"make run's simulation part over its {sum(count.values())} cases, extrapolated "
          "(CPU s / 2 cores):")
    for v in variants:
        print(f"  {v:8s} {total[v] / 2:7.1f} s   {total[v] / total['custom']:.3f} of custom")
    print("paired per case, variant - custom (CPU s): mean, standard error, n")
    for v in variants[1:]:
        d = []
        for case in sorted({r["case"] for r in rows}):
            a = [r for r in rows if r["case"] == case and r["variant"] == "custom"]
            b = [r for r in rows if r["case"] == case and r["variant"] == v]
            if a and b:
                d.append(b[0]["cpu"] + b[0]["post"] - a[0]["cpu"] - a[0]["post"])
        se = statistics.stdev(d) / len(d) ** 0.5 if len(d) > 1 else float("nan")
        print(f"  {v:8s} {mean(d):+.3f} s +- {se:.3f} (n {len(d)})")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", type=Path)
    p.add_argument("cases", nargs="?", default=None, help="case ids of make run, comma-separated")
    p.add_argument("--variants", default=",".join(VARIANTS))
    p.add_argument("--table", action="store_true")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.cases:
        variants = args.variants.split(",")
        bad = [v for v in variants if v not in VARIANTS]
        if bad or variants[0] != "custom":
            raise SystemExit(f"error: --variants {args.variants}: allowed custom first, then "
                             f"any of {', '.join(VARIANTS[1:])}")
        measure(args.out, args.cases.split(","), variants)
    if args.table:
        table(args.out)


if __name__ == "__main__":
    main()
