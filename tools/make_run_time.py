#!/usr/bin/env python3
"""Time `make run`'s two commands for one or more checkouts, one after another, and print
them side by side with their ratios to the first.

    .venv/bin/python tools/make_run_time.py OLD_CHECKOUT NEW_CHECKOUT [--root DIR]

Each checkout runs with its own code (it is the working folder and PYTHONPATH of every
process, so the sweep's case processes run it too) and this venv's Python, LAMMPS and, if
the checkout has no build/ of its own, this checkout's plugin. For each: the sweep
(``python -m workflow run scenes/paper.toml --preset exact --protocol decisive``) into a
fresh ``DIR/<n>-<commit>``, then ``python -m report`` on it, each timed by the wall clock.
At the end, the files of the case folders and findings.csv are compared between the
checkouts' OUTs (the number of files that differ). Needs a quiet machine: these are wall
times.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent
CASE_FILES = ("walls.csv", "walls_raw.csv", "dump.lammpstrj", "analysis.json", "in.lammps",
              "data.lammps")


def commit(tree: Path) -> str:
    return subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True, check=True).stdout.strip()


def timed(cmd: list[str], tree: Path, log: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree))
    if not (tree / "build" / "rarefiedplugin.so").exists():
        env["RAREFIED_PLUGIN"] = str(HERE / "build" / "rarefiedplugin.so")
    start = time.perf_counter()
    with log.open("w") as fh:
        done = subprocess.run(cmd, cwd=tree, env=env, stdout=fh, stderr=subprocess.STDOUT)
    wall = time.perf_counter() - start
    if done.returncode not in (0, 1):  # 1: a finding or case failed, still a full run
        sys.exit(f"{' '.join(cmd[:4])} in {tree} exited {done.returncode}: see {log}")
    return wall


def differing(a: Path, b: Path) -> tuple[int, int]:
    """(files compared, files that differ) over the case folders and findings.csv."""
    n = d = 0
    for case in sorted(p.name for p in a.iterdir() if (p / "summary.json").is_file()):
        for name in CASE_FILES:
            n += 1
            d += not filecmp.cmp(a / case / name, b / case / name, shallow=False)
    n += 1
    d += not filecmp.cmp(a / "findings.csv", b / "findings.csv", shallow=False)
    return n, d


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("trees", nargs="+", type=Path, help="checkouts of the project")
    ap.add_argument("--root", type=Path, default=Path("make-run-time"),
                    help="where the OUTs go (default ./make-run-time)")
    args = ap.parse_args()
    py = sys.executable
    rows = []
    for i, tree in enumerate(args.trees):
        tree = tree.resolve()
        name = f"{i}-{commit(tree)}"
        out = args.root.resolve() / name
        shutil.rmtree(out, ignore_errors=True)
        out.parent.mkdir(parents=True, exist_ok=True)
        run = timed([py, "-m", "workflow", "run", "scenes/paper.toml", "--preset", "exact",
                     "--protocol", "decisive", "--out", str(out), "--no-bars"], tree,
                    out.parent / f"{name}.run.log")
        report = timed([py, "-m", "report", str(out), "--quiet"], tree,
                       out.parent / f"{name}.report.log")
        rows.append((name, out, run, report))
        print(f"{name}: sweep {run:.1f} s, report {report:.1f} s, total {run + report:.1f} s",
              flush=True)
    name0, out0, run0, rep0 = rows[0]
    print(f"\n{'checkout':<14} {'sweep s':>8} {'report s':>9} {'total s':>8} "
          f"{'total / first':>14} {'files differing':>16}")
    for name, out, run, report in rows:
        n, d = differing(out0, out)
        print(f"{name:<14} {run:8.1f} {report:9.1f} {run + report:8.1f} "
              f"{(run + report) / (run0 + rep0):14.3f} {f'{d} of {n}':>16}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
