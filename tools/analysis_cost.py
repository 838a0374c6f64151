"""The analysis of a case against its simulation, side by side, per case (CPU seconds).

    python tools/analysis_cost.py OUT [CASE_ID,CASE_ID,...]

Each case of ``make run`` (scenes/paper.toml, preset exact, protocol decisive; default: every
C_I at C_E = 0.05 and C_I = 1 at C_E = 0, seeds 2 and 3) is rendered into OUT/<case_id>/,
simulated as the sweep does it (``python -m workflow.runner``, a child process: its CPU
seconds, LAMMPS's start included), its summary.json written, and then analysed by
``analysis.case.analyse_case`` in this process (its CPU seconds; the imports are done once
before, as ``python -m report`` forks its workers after them). Prints one row per
case and the means per C_I: C_I, sim s, analysis s, analysis / sim.
"""

from __future__ import annotations

import collections
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis.case import analyse_case  # noqa: E402
from workflow import results  # noqa: E402
from workflow.files import write_json_atomic  # noqa: E402
from workflow.render import prepare  # noqa: E402
from workflow.schema import load_scene  # noqa: E402

DEFAULT = [f"CE0.05_CI{ci}_seed{s}" for s in (2, 3) for ci in ("0", "0.1", "0.3", "0.5", "0.7")] \
    + ["CE0_CI1_seed2", "CE0_CI1_seed3"]


def main() -> None:
    if len(sys.argv) not in (2, 3):
        raise SystemExit("usage: " + __doc__.strip().splitlines()[2].strip())
    out = Path(sys.argv[1])
    wanted = sys.argv[2].split(",") if len(sys.argv) == 3 else DEFAULT
    cases = {c.case_id: c for c in
             load_scene(ROOT / "scenes/paper.toml", "exact", {}, "decisive", 0).cases()}
    unknown = [c for c in wanted if c not in cases]
    if unknown:
        raise SystemExit(f"error: not cases of make run: {', '.join(unknown)}")
    rows = []
    print(f"{'case':34s} {'C_I':>4} {'sim s':>7} {'analysis s':>10} {'ratio':>6}", flush=True)
    for case_id in wanted:
        rendered = prepare(cases[case_id])
        folder = out / case_id
        rendered.write(folder)
        proc = subprocess.Popen([sys.executable, "-m", "workflow.runner", str(folder.resolve())],
                                cwd=folder, stdout=subprocess.DEVNULL)
        _, status, usage = os.wait4(proc.pid, 0)
        if status != 0:
            raise SystemExit(f"error: the run of {case_id} failed (status {status})")
        sim = usage.ru_utime + usage.ru_stime
        run_info = json.loads((folder / "run.json").read_text())
        write_json_atomic(folder / "summary.json",
                          results.summarize(folder, rendered, run_info))
        t0 = time.process_time()
        analyse_case(folder)
        ana = time.process_time() - t0
        ci = cases[case_id].scene.effects.collisions.C_I
        rows.append((ci, sim, ana))
        print(f"{case_id:34s} {ci:>4g} {sim:>7.3f} {ana:>10.3f} {ana / sim:>6.2f}", flush=True)
    print("means per C_I")
    print(f"{'C_I':>4} {'n':>3} {'sim s':>7} {'analysis s':>10} {'ratio':>6}")
    by = collections.defaultdict(list)
    for ci, sim, ana in rows:
        by[ci].append((sim, ana))
    for ci in sorted(by):
        sim = statistics.mean(s for s, _ in by[ci])
        ana = statistics.mean(a for _, a in by[ci])
        print(f"{ci:>4g} {len(by[ci]):>3} {sim:>7.3f} {ana:>10.3f} {ana / sim:>6.2f}")


if __name__ == "__main__":
    main()
