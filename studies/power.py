"""``python -m studies power``: the interval each finding will have under each protocol, from a
pilot (doc/protocol.md).

A pilot is measured once, over several seeds of an analysed OUT
(:func:`pilot_of_out`, written by ``--write-pilot FILE``); the report reads the one in
``analysis/protocol_pilot.csv`` (:data:`analysis.power.PILOT`). The predictions are
:func:`analysis.power.predict`'s; this module adds the pilot's making and the table of
the named protocols side by side.
"""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

import numpy as np

from analysis.case import CaseResult
from analysis.compare import CompareError, read_groups
from analysis.ensemble import make_groups, start_of
from analysis.power import PAPER_DURATION, PILOT_COLUMNS, predict, protocol_seeds, read_pilot
from analysis.stats import fmt
from workflow.plugin import REPO_ROOT
from workflow.schema import load_scene


def pilot_rows(groups) -> list[dict]:
    """The pilot of these groups (each with >= 2 seeds for a scatter): one dict per group."""
    rows = []
    for g in groups:
        def mean_sd(dotted):
            v = g.values(dotted)
            v = v[np.isfinite(v)]
            return (float(v.mean()) if v.size else math.nan,
                    float(v.std(ddof=1)) if v.size >= 2 else math.nan)
        r2m, r2s = mean_sd("mb.r2")
        rgm, rgs = mean_sd("running_range")
        mm, ms = mean_sd("periodic_memory")
        dpm, dps = mean_sd("analysis.delta_p")
        rows.append({"C_E": g.C_E, "C_I": g.C_I, "seeds": g.n_seeds, "r2_mean": r2m,
                     "r2_sd": r2s, "range_mean": rgm, "range_sd": rgs, "memory_mean": mm,
                     "memory_sd": ms,
                     "memory_noise": float(np.nanmean(g.values("periodic_memory_noise"))),
                     "delta_p_err": float(np.nanmean(g.values("delta_p_err"))),
                     "delta_p_sd": dps, "delta_p_theory": g.delta_p_theory(),
                     "delta_p_mean": dpm})
    return rows


def write_pilot(rows: list[dict], path: Path) -> Path:
    path = Path(path)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(PILOT_COLUMNS)
        for r in rows:
            w.writerow([repr(float(r[c])) if c != "seeds" else int(r[c]) for c in PILOT_COLUMNS])
    return path


def seeds_of_protocol(n: int):
    """``seeds(C_E, C_I)``: n everywhere."""
    return lambda ce, ci: n


def table(pilot: list[dict], protocols: dict) -> tuple[list[str], list[list[str]]]:
    """Predicted half-width per finding (rows) under each named protocol (columns)."""
    preds = {name: predict(pilot, s) for name, s in protocols.items()}
    first = next(iter(preds.values()))
    header = ["finding", "deciding statistic", "pilot value", "margin"] + [
        f"{name}: half-width (chance decided)" for name in preds]
    rows = []
    for k, p in enumerate(first):
        row = [p.key, p.statistic, fmt(p.value, ".4g"), fmt(p.margin, ".3g")]
        for name in preds:
            q = preds[name][k]
            row.append(f"{fmt(q.half_width, '.3g')} ({100 * q.power:.0f}%)")
        rows.append(row)
    return header, rows


def pilot_of_out(out: Path) -> list[dict]:
    """The pilot of an analysed OUT folder (python -m report OUT first): its cases'
    summary.json with analysis.json over them, grouped over seeds, not analysed again."""
    cases = [CaseResult(Path(str(s.get("case_id"))), s, None, None, None)
             for records in read_groups(out).values() for s in records]
    # the lattice start's groups: those the paper's findings judge
    return pilot_rows([g for g in make_groups(cases, n_null=0)
                       if start_of(g.first.summary) == "lattice"
                       and float(g.first.summary.get("duration", PAPER_DURATION)) == PAPER_DURATION])


#: the scene whose named protocols the table shows
PAPER_SCENE = REPO_ROOT / "scenes" / "paper.toml"


def seeds_of_scene_protocol(name: str, scene: Path = PAPER_SCENE):
    """``seeds(C_E, C_I)`` of a named protocol of a scene, read from the scene itself (its
    sweep with ``--protocol name``), so the table shows what ``make run`` runs."""
    return protocol_seeds((c.scene.effects.gravity.C_E, c.scene.effects.collisions.C_I,
                           c.scene.particles.start, c.scene.run.duration, 1)
                          for c in load_scene(scene, protocol=name).cases())


def protocols() -> dict:
    """The protocols the doc and the report compare: seeds per case (and at C_I = 0.1); the
    scene's own ``paper`` and ``decisive`` beside uniform seed counts."""
    return {"paper (1 seed)": seeds_of_scene_protocol("paper"), "3 seeds": seeds_of_protocol(3),
            "5 seeds": seeds_of_protocol(5),
            "decisive (make run's)": seeds_of_scene_protocol("decisive"),
            "10 seeds": seeds_of_protocol(10)}


def main(args) -> int:
    """``python -m studies power (--out OUT | --pilot FILE) [--write-pilot FILE]``."""
    try:
        pilot = pilot_of_out(args.out) if args.out else read_pilot(args.pilot)
    except CompareError as exc:
        print(f"studies power: {exc}", file=sys.stderr)
        return 2
    except (OSError, KeyError, ValueError) as exc:
        print(f"studies power: --pilot {args.pilot}: not a pilot CSV ({exc}); allowed the "
              "file --write-pilot writes", file=sys.stderr)
        return 2
    if any(r["seeds"] < 2 for r in pilot):
        print("studies power: the pilot needs >= 2 seeds in every case (a scatter)",
              file=sys.stderr)
        return 2
    header, rows = table(pilot, protocols())
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    for line in [header, *rows]:
        print("  ".join(str(x).ljust(w) for x, w in zip(line, widths)).rstrip())
    if args.write_pilot:
        if not args.out:
            print("studies power: --write-pilot needs --out", file=sys.stderr)
            return 2
        write_pilot(pilot, args.write_pilot)
        print(f"pilot: {args.write_pilot}")
    return 0
