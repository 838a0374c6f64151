"""``python -m studies eos OUT...``: the excess pressure Z - 1 against C_I over one or more OUT
folders (doc/eos.md): the finding's table and verdict (:func:`analysis.eos.judge_excess_pressure`,
the same as the report's), and on request ``eos.csv`` and the figure.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

import physics
from analysis.ensemble import make_groups
from analysis.eos import EOSPoint, eos_points, judge_excess_pressure, two_d
from analysis.io import OutputFormatError
from analysis.out import read_cases
from workflow.files import write_table_csv


def eos_csv_rows(points: list[EOSPoint]) -> list[dict]:
    """One row per C_I: Z - 1 with its 95% interval, the two laws (for ``eos.csv``)."""
    return [{"C_I": p.C_I, "cases": p.interval.n, "z_minus_1": p.interval.value,
             "sem": p.sem, "hypothesis": p.hypothesis, "virial_law": p.virial, "eta": p.eta}
            for p in points]


def eos_figure(points: list[EOSPoint], path: Path) -> list[Path]:
    """Z - 1 against C_I (95% intervals) with both laws; PNG and SVG beside ``path``."""
    import matplotlib  # noqa: PLC0415 (only when drawing)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    eta = points[0].eta
    c = np.linspace(0.0, 1.0, 201)
    fig, (ax, rx) = plt.subplots(1, 2, figsize=(10, 4))
    ax.plot(c, [physics.excess_pressure_hypothesis(x, eta) for x in c], "--",
            label="C_I^2 (Z_HD - 1), Henderson")
    ax.plot(c, [physics.stochastic_virial_excess(x, eta) for x in c], "-",
            label="C_I^2 2 eta + C_I^6 (25/8) eta^2")
    for p in points:
        iv = p.interval
        if np.isfinite(iv.value):
            ax.errorbar([p.C_I], [iv.value], yerr=[[iv.value - iv.lo], [iv.hi - iv.value]]
                        if iv.defined else None, fmt="o", color="k", ms=4)
            ratio = iv.value / p.hypothesis if p.hypothesis > 0 else math.nan
            if np.isfinite(ratio) and iv.defined:
                rx.errorbar([p.C_I], [ratio], yerr=[[ratio - iv.lo / p.hypothesis],
                                                    [iv.hi / p.hypothesis - ratio]],
                            fmt="o", color="k", ms=4)
    rx.plot(c[1:], [physics.stochastic_virial_excess(x, eta) /
                    physics.excess_pressure_hypothesis(x, eta) for x in c[1:]], "-")
    rx.axhline(1.0, ls="--")
    ax.set_xlabel("C_I")
    ax.set_ylabel("Z - 1 = P L (L - 2r) / (N kT) - 1")
    ax.legend(fontsize=8)
    rx.set_xlabel("C_I")
    rx.set_ylabel("(Z - 1) / [C_I^2 (Z_HD - 1)]")
    fig.suptitle(f"excess pressure, eta = {eta:.4f} (95% intervals over the cases)")
    fig.tight_layout()
    path = Path(path)
    files = [path.with_suffix(".png"), path.with_suffix(".svg")]
    for f in files:
        fig.savefig(f, dpi=120)
    plt.close(fig)
    return files


def main(args) -> int:
    """``python -m studies eos OUT... [--csv FILE] [--figure FILE]``."""
    try:
        cases = read_cases(args.outs)
    except OutputFormatError as exc:
        print(f"studies eos: {exc}", file=sys.stderr)
        return 2
    groups = two_d(make_groups(cases, n_null=0))
    if not groups:
        print(f"studies eos: no completed 2D case in {', '.join(args.outs)}", file=sys.stderr)
        return 2
    j = judge_excess_pressure(groups, groups)
    header, rows = j.evidence
    print(" | ".join(header))
    for r in rows:
        print(" | ".join(r))
    print("\n".join(j.lines))
    print(f"finding: {j.verdict}; {j.summary}; {j.protocol}")
    points = eos_points(groups)
    try:
        if args.csv:
            write_table_csv(args.csv, eos_csv_rows(points))
        if args.figure:
            eos_figure(points, args.figure)
    except OSError as exc:
        print(f"studies eos: cannot write ({exc.strerror}: {exc.filename})", file=sys.stderr)
        return 2
    return 0
