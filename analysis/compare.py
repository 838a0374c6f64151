"""Two analysed runs of the same settings, compared over seeds: same physics or not.

``python -m analysis compare OUT_A OUT_B`` takes two folders that
``python -m report`` has analysed (for example the ``exact`` preset
with ``fix nve/subcycle`` and Verlet at dt = 2e-5 with the same springs), groups
the cases of each by (C_E, C_I) and, for every setting present in both, compares
the seed means of the quantities in :data:`QUANTITIES` by Welch's t-test. A
quantity agrees when the 95% interval of the difference of means contains 0;
the verdict over all comparisons is also given at the family-wise 95% level
(Bonferroni), so that one comparison in twenty does not decide it by chance.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from .case import dotted_value
from .stats import t_interval, welch_interval

#: (key in summary.json, label, unit)
QUANTITIES = (
    ("pressure_steady.A", "P_A", "pressure"),
    ("pressure_steady.B", "P_B", "pressure"),
    ("delta_p", "P_B - P_A", "pressure"),
    ("mb.kT", "kT", "energy"),
    ("mb.r2", "R^2", "-"),
    ("interacting_fraction", "interacting fraction", "-"),
)


class CompareError(ValueError):
    """An input folder the comparison cannot use (one-line message)."""


def read_groups(out: str | Path) -> dict[tuple[float, float], list[dict]]:
    """Completed, analysed cases of OUT by (C_E, C_I): each its summary.json with its
    analysis.json over it."""
    out = Path(out)
    if not out.is_dir():
        raise CompareError(f"'{out}' is not a folder written by python -m workflow run")
    groups: dict[tuple[float, float], list[dict]] = {}
    for path in sorted(out.glob("*/summary.json")):
        try:
            summary = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise CompareError(f"{path}: unreadable ({exc})") from None
        if summary.get("status") != "completed":
            continue
        try:
            summary.update(json.loads((path.parent / "analysis.json").read_text()))
        except (OSError, json.JSONDecodeError):
            raise CompareError(f"{path.parent}: not analysed (no readable analysis.json); run "
                               f"python -m report {out} first") from None
        groups.setdefault((float(summary["C_E"]), float(summary["C_I"])), []).append(summary)
    if not groups:
        raise CompareError(f"'{out}' holds no completed case")
    return groups


@dataclass
class Comparison:
    """One quantity at one setting, in A and in B.

    Attributes
    ----------
    C_E, C_I : float
        The setting.
    label, unit : str
        The quantity.
    mean_a, half_a, mean_b, half_b : float
        Seed mean and half-width of its Student-t 95% interval, in A and in B.
    n_a, n_b : int
        Seeds behind each mean.
    diff, diff_lo, diff_hi : float
        Mean of A minus mean of B and the 95% interval of Welch's test.
    p_value : float
        Welch's two-sided p-value.
    """

    C_E: float
    C_I: float
    label: str
    unit: str
    mean_a: float
    half_a: float
    n_a: int
    mean_b: float
    half_b: float
    n_b: int
    diff: float
    diff_lo: float
    diff_hi: float
    p_value: float

    @property
    def agrees(self) -> bool:
        return bool(self.diff_lo <= 0.0 <= self.diff_hi)


def compare(out_a: str | Path, out_b: str | Path) -> list[Comparison]:
    """Every quantity of :data:`QUANTITIES` at every setting found in both folders."""
    a, b = read_groups(out_a), read_groups(out_b)
    common = sorted(set(a) & set(b))
    if not common:
        raise CompareError(f"'{out_a}' and '{out_b}' share no (C_E, C_I)")
    rows = []
    for key in common:
        for dotted, label, unit in QUANTITIES:
            va = np.array([dotted_value(s, dotted) for s in a[key]])
            vb = np.array([dotted_value(s, dotted) for s in b[key]])
            va, vb = va[np.isfinite(va)], vb[np.isfinite(vb)]
            if len(va) < 2 or len(vb) < 2:
                continue
            diff = welch_interval(va, vb)
            rows.append(Comparison(key[0], key[1], label, unit,
                                   float(va.mean()), t_interval(va).half_width, len(va),
                                   float(vb.mean()), t_interval(vb).half_width, len(vb),
                                   diff.value, diff.lo, diff.hi,
                                   float(stats.ttest_ind(va, vb, equal_var=False).pvalue)))
    if not rows:
        raise CompareError("no quantity has two or more seeds on both sides")
    return rows


def family_agrees(rows: list[Comparison], level: float = 0.95) -> bool:
    """All comparisons agree at the family-wise level (Bonferroni over the rows)."""
    return all(r.p_value > (1.0 - level) / len(rows) for r in rows)


def table(rows: list[Comparison], name_a: str, name_b: str) -> str:
    """The comparison as aligned text, one row per quantity and setting."""
    head = (f"{'C_E':>5} {'C_I':>4}  {'quantity':<21} {name_a[:24]:>24} {name_b[:24]:>24} "
            f"{'A - B (95%)':>26} {'p':>6}  agree")
    lines = [head]
    for r in rows:
        lines.append(
            f"{r.C_E:5g} {r.C_I:4g}  {r.label:<21} {r.mean_a:13.6g} +- {r.half_a:<7.2g} "
            f"{r.mean_b:13.6g} +- {r.half_b:<7.2g} {r.diff:10.3g} [{r.diff_lo:.3g}, "
            f"{r.diff_hi:.3g}] {r.p_value:6.3f}  {'yes' if r.agrees else 'NO'}")
    n_agree = sum(r.agrees for r in rows)
    lines.append(f"{n_agree} of {len(rows)} agree at 95% each (about {0.05 * len(rows):.1f} "
                 f"expected to miss by chance); family-wise 95% (Bonferroni): "
                 f"{'same physics' if family_agrees(rows) else 'DIFFERENT'}")
    return "\n".join(lines)


def write_csv(rows: list[Comparison], path: str | Path) -> None:
    """The comparison as CSV, one row per quantity and setting."""
    fields = ["C_E", "C_I", "quantity", "mean_a", "half_a", "n_a", "mean_b", "half_b", "n_b",
              "diff", "diff_lo", "diff_hi", "p_value", "agrees"]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(fields)
        for r in rows:
            w.writerow([r.C_E, r.C_I, r.label, r.mean_a, r.half_a, r.n_a, r.mean_b, r.half_b,
                        r.n_b, r.diff, r.diff_lo, r.diff_hi, r.p_value, int(r.agrees)])
