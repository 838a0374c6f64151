"""The power calculation behind a protocol: the interval each finding will have, before running.

A *pilot* is the per-case scatter of the numbers the findings read, measured
once over several seeds (:func:`studies.power.pilot_rows`, written to
``analysis/protocol_pilot.csv`` by ``python -m studies power --out OUT --write-pilot FILE``). From it and a protocol
(seeds per C_I) :func:`predict` gives, per finding, the half-width its deciding
interval will have at the finding's family-wise level, next to the distance of
the pilot's value from the finding's decision boundary (the *margin*): a finding
is expected to be decided when the half-width is below the margin.

The half-widths are those of the rules in :mod:`analysis.findings`:

- P_B - P_A at one gravity: the inverse-variance mean over every run at C_I > 0,
  ``z sigma / sqrt(runs)``, sigma each run's momentum-fluctuation error;
- a per-case mean over n seeds: ``t_(n-1) s / sqrt n``;
- a difference of two cases (Welch): ``t_dof sqrt(s_a^2 / n_a + s_b^2 / n_b)``;
- the change of R^2 across the gravities: ``t s span / sqrt(sum (x - xbar)^2)``.
"""

from __future__ import annotations

import csv
import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats as _stats

from .stats import family_level, fmt

#: the columns of a pilot (one row per (C_E, C_I))
PILOT_COLUMNS = ("C_E", "C_I", "seeds", "r2_mean", "r2_sd", "range_mean", "range_sd",
                 "memory_mean", "memory_sd", "memory_noise", "delta_p_err", "delta_p_sd",
                 "delta_p_theory", "delta_p_mean")

#: the decision boundaries of the findings (analysis.findings)
MEMORY_THRESHOLD_SPREADS = 3.0
R2_HIGH = 0.99
R2_SAME = 0.01  # analysis.findings.R2_SAME: the r2_low deficit, the gravity_independent band
R2_RISE = 0.0  # analysis.findings.R2_RISE: the gravity_helps rise
NMG_L_AT_001 = 0.005  # N m g / L at C_E = 0.01 in the paper's box: the delta_p margin
#: the steady C_I of P_B - P_A's pool (C_I = 0 and 0.1 fail the steady-state test)
STEADY_C_I = 0.3
#: the chance of the expected verdict a protocol is chosen for, per finding
TARGET = 0.99


def read_pilot(path: Path) -> list[dict]:
    """A pilot CSV (:func:`studies.power.write_pilot`); ValueError if its columns are not
    :data:`PILOT_COLUMNS` or a value is not a number."""
    with Path(path).open() as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) != PILOT_COLUMNS:
            raise ValueError(f"columns {reader.fieldnames}, expected {list(PILOT_COLUMNS)}")
        return [{k: (int(v) if k == "seeds" else float(v)) for k, v in row.items()}
                for row in reader]


@dataclass
class Prediction:
    """One finding's expected interval under a protocol.

    Attributes
    ----------
    key : str
        The finding (analysis.findings keys; per gravity for P_B - P_A).
    statistic : str
        The number that decides it.
    level : float
        Its family-wise level.
    value : float
        The pilot's value of the statistic.
    margin : float
        Distance of ``value`` from the decision boundary.
    half_width : float
        The predicted half-width of the deciding interval.
    se : float
        The standard error of the deciding statistic.
    """

    key: str
    statistic: str
    level: float
    value: float
    margin: float
    half_width: float
    se: float = math.nan

    @property
    def decided(self) -> bool:
        return bool(np.isfinite(self.half_width) and self.half_width < self.margin)

    @property
    def power(self) -> float:
        """The chance that the interval excludes the decision boundary if the truth is the
        pilot's value (normal approximation): Phi((margin - half-width) / standard error)."""
        if not np.isfinite(self.half_width):
            return 0.0
        se = self.se if np.isfinite(self.se) else self.half_width / float(_stats.norm.ppf(0.975))
        if se <= 0:
            return float(self.margin > self.half_width)
        return float(_stats.norm.cdf((self.margin - self.half_width) / se))

    def row(self) -> list[str]:
        return [self.key, self.statistic, f"{100 * self.level:.4g}%", fmt(self.value, ".4g"),
                fmt(self.margin, ".3g"), fmt(self.half_width, ".3g"),
                f"{100 * self.power:.0f}%"]


HEADER = ["finding", "deciding statistic", "level", "pilot value", "margin",
          "predicted half-width", "chance decided"]


def _t(level: float, dof: float) -> float:
    return float(_stats.t.ppf(0.5 + level / 2, dof)) if dof >= 1 else math.inf


def _mean_half(sd: float, n: int, level: float, single: str = "none") -> tuple[float, float]:
    """Half-width and standard error of a t interval of a mean over n seeds. With one seed
    the findings' single-run rules: ``"point"`` (the value itself decides: half-width 0,
    its seed scatter the error), ``"none"`` (no interval: never decided)."""
    if n >= 2:
        return _t(level, n - 1) * sd / math.sqrt(n), sd / math.sqrt(n)
    return (0.0, sd) if single == "point" else (math.inf, math.inf)


def _welch_half(sa: float, na: int, sb: float, nb: int, level: float) -> tuple[float, float]:
    if na < 2 or nb < 2:
        return math.inf, math.inf
    va, vb = sa * sa / na, sb * sb / nb
    dof = (va + vb) ** 2 / (va * va / (na - 1) + vb * vb / (nb - 1)) if va + vb > 0 else 1
    return _t(level, dof) * math.sqrt(va + vb), math.sqrt(va + vb)


def long_weight(duration: float) -> float:
    """What a steady run of ``duration`` weighs in P_B - P_A against one of the paper's 500
    time units (the same window fraction): its error is a difference of two momenta over
    the window's length, so the weight grows as the square of the length."""
    return (float(duration) / PAPER_DURATION) ** 2


def with_long_runs(seeds, long_runs):
    """``seeds`` with the protocol's longer steady runs attached, ``long_runs`` a list of
    ``(C_E, C_I, runs, duration)``: :func:`predict` adds them to P_B - P_A and its slope."""
    def counted(ce, ci):
        return seeds(ce, ci)
    counted.long_runs = [tuple(r) for r in long_runs]
    return counted


def predict(pilot: list[dict], seeds) -> list[Prediction]:
    """Every finding with an interval, under ``seeds(C_E, C_I)`` seeds per case of the
    paper's 500 time units, and the longer steady runs of ``seeds.long_runs``
    (:func:`with_long_runs`, if any) in P_B - P_A and its slope."""
    rows = sorted(pilot, key=lambda r: (r["C_E"], r["C_I"]))
    ces = sorted({r["C_E"] for r in rows})
    at = {(r["C_E"], r["C_I"]): r for r in rows}
    n = {k: int(seeds(*k)) for k in at}
    # the longer runs as rows of the pilot (its scatter at their (C_E, C_I)) with their weight
    longer = [(at[(ce, ci)], runs * long_weight(d)) for ce, ci, runs, d in
              getattr(seeds, "long_runs", ()) if (ce, ci) in at]
    out: list[Prediction] = []
    # P_B - P_A per gravity, pooled over the steady C_I, inside N m g / L +- the margin
    for ce in ces:
        coll = [r for r in rows if r["C_E"] == ce and r["C_I"] >= STEADY_C_I - 1e-9]
        w = sum(n[(ce, r["C_I"])] / r["delta_p_err"] ** 2 for r in coll)
        w += sum(k / r["delta_p_err"] ** 2 for r, k in longer if r["C_E"] == ce)
        se = 1.0 / math.sqrt(w) if w > 0 else math.inf
        th = coll[0]["delta_p_theory"] if coll else math.nan
        mean = ((sum(n[(ce, r["C_I"])] * r["delta_p_mean"] / r["delta_p_err"] ** 2
                     for r in coll)
                 + sum(k * r["delta_p_mean"] / r["delta_p_err"] ** 2 for r, k in longer
                       if r["C_E"] == ce)) / w) if w > 0 else math.nan
        out.append(Prediction(f"delta_p_CE{ce:g}", "P_B - P_A pooled over C_I >= 0.3", 0.95,
                              mean, NMG_L_AT_001 - abs(mean - th),
                              float(_stats.norm.ppf(0.975)) * se, se))

    # the slope of P_B - P_A against N m g / L over every steady run, inside 1 +- the
    # delta_p margin over the largest N m g / L (analysis.findings.judge_delta_p_slope)
    coll = [(r, n[(r["C_E"], r["C_I"])]) for r in rows if r["C_I"] >= STEADY_C_I - 1e-9]
    coll += longer
    w = np.array([k / r["delta_p_err"] ** 2 for r, k in coll])
    x = np.array([r["delta_p_theory"] for r, _ in coll])
    y = np.array([r["delta_p_mean"] for r, _ in coll])
    if len(set(x)) >= 2:
        xm = float((w * x).sum() / w.sum())
        sxx = float((w * (x - xm) ** 2).sum())
        slope = float((w * (x - xm) * (y - (w * y).sum() / w.sum())).sum() / sxx)
        se = 1.0 / math.sqrt(sxx)
        out.append(Prediction("delta_p_slope", "slope of P_B - P_A against N m g / L", 0.95,
                              slope, NMG_L_AT_001 / float(x.max()) - abs(slope - 1.0),
                              float(_stats.norm.ppf(0.975)) * se, se))

    def per_case(key, statistic, cis, value, margin, sd_key, single="none"):
        items = [r for r in rows if any(math.isclose(r["C_I"], c) for c in cis)]
        if not items:
            return
        level = family_level(len(items))

        def half(r):
            k = n[(r["C_E"], r["C_I"])]
            if k == 1 and single == "noise":  # one run's value +- z x its no-memory spread
                return float(_stats.norm.ppf(0.5 + level / 2)) * r["memory_noise"], r[sd_key]
            return _mean_half(r[sd_key], k, level, single)
        worst = min(items, key=lambda r: margin(r) - half(r)[0])
        h, q = half(worst)
        out.append(Prediction(key, f"{statistic} (worst of {len(items)} cases)", level,
                              value(worst), margin(worst), h, q))

    per_case("periodic", "periodic memory at C_I = 0", (0.0,), lambda r: r["memory_mean"],
             lambda r: r["memory_mean"] - MEMORY_THRESHOLD_SPREADS * r["memory_noise"],
             "memory_sd", "noise")
    per_case("steady", "periodic memory at C_I = 0.5, 0.7", (0.5, 0.7),
             lambda r: r["memory_mean"],
             lambda r: MEMORY_THRESHOLD_SPREADS * r["memory_noise"] - r["memory_mean"],
             "memory_sd", "noise")
    per_case("r2_high", "R^2 at C_I = 0.5, 0.7", (0.5, 0.7), lambda r: r["r2_mean"],
             lambda r: r["r2_mean"] - R2_HIGH, "r2_sd", "point")
    per_case("r2_mid", "R^2 at C_I = 0.3 (against the band [0.97, 0.99])", (0.3,),
             lambda r: r["r2_mean"], lambda r: abs(r["r2_mean"] - R2_HIGH), "r2_sd", "point")
    # differences against the reference (largest C_I >= 0.5) at each gravity
    for key, statistic, col in (("r2_low", "R^2 deficit, reference - C_I = 0.1", "r2"),
                                ("unsteady", "range excess, C_I = 0.1 - reference", "range")):
        items = []
        for ce in ces:
            refs = [r for r in rows if r["C_E"] == ce and r["C_I"] >= 0.5]
            low = at.get((ce, 0.1))
            if refs and low:
                ref = max(refs, key=lambda r: r["C_I"])
                items.append((low, ref))
        if not items:
            continue
        level = family_level(len(items))

        def diff_half(p):
            low, ref = p
            d = abs(ref[f"{col}_mean"] - low[f"{col}_mean"])
            h, q = _welch_half(low[f"{col}_sd"], n[(low["C_E"], 0.1)], ref[f"{col}_sd"],
                               n[(ref["C_E"], ref["C_I"])], level)
            return d, h, q
        worst = min(items, key=lambda p: diff_half(p)[0] - diff_half(p)[1])
        d, h, q = diff_half(worst)
        bound = R2_SAME if key == "r2_low" else 0.0
        out.append(Prediction(key, f"{statistic} (worst of {len(items)} gravities)", level, d,
                              d - bound, h, q))
    # the change of R^2 across the gravities
    span = ces[-1] - ces[0] if len(ces) >= 2 else math.nan

    def change_half(ci, level):
        pts = [(r["C_E"], n[(r["C_E"], r["C_I"])], r["r2_sd"]) for r in rows
               if math.isclose(r["C_I"], ci)]
        if len(pts) < 2:
            return math.nan, math.inf, math.inf
        x = np.concatenate([[ce] * k for ce, k, _ in pts])
        sd = math.sqrt(np.mean([s * s for _, _, s in pts]))
        sxx = float(((x - x.mean()) ** 2).sum())
        vals = [r["r2_mean"] for r in rows if math.isclose(r["C_I"], ci)]
        xs = [r["C_E"] for r in rows if math.isclose(r["C_I"], ci)]
        # the least-squares slope over every seed of the protocol: the means weighted by
        # its seeds per C_E (np.polyfit weights multiply the residuals)
        ws = [math.sqrt(k) for _, k, _ in pts]
        slope = float(np.polyfit(xs, vals, 1, w=ws)[0]) if len(xs) >= 2 else math.nan
        se = sd * span / math.sqrt(sxx)
        return slope * span, _t(level, x.size - 2) * se, se

    change, half, q = change_half(0.1, 0.95)
    out.append(Prediction("gravity_helps", "R^2 change over C_E at C_I = 0.1", 0.95, change,
                          abs(change - R2_RISE), half, q))
    level = family_level(3)
    worst = None
    for ci in (0.3, 0.5, 0.7):
        change, half, q = change_half(ci, level)
        p = Prediction("gravity_independent", f"R^2 change over C_E at C_I = {ci:g} (worst of "
                       "3)", level, change, R2_SAME - abs(change), half, q)
        if worst is None or p.margin - p.half_width < worst.margin - worst.half_width:
            worst = p
    out.append(worst)
    return out


def seeds_per_case(counts: dict):
    """``seeds(C_E, C_I)`` from ``(C_E, C_I) -> seeds`` (1 where there is no such case)."""
    return lambda ce, ci: next((k for (e, i), k in counts.items() if math.isclose(e, ce) and
                                math.isclose(i, ci)), 1)


#: the pilot the report predicts from: 5 seeds per case (10 at C_I = 0.1) of the exact
#: preset, made by `python -m studies power --out OUT --write-pilot` (doc/protocol.md)
PILOT = Path(__file__).with_name("protocol_pilot.csv")


#: the paper's run (time units): the pilot's and the paper's findings' cases
PAPER_DURATION = 500.0
#: the scene of make run
PAPER_SCENE = Path(__file__).resolve().parent.parent / "scenes" / "paper.toml"


def decisive_text(scene: Path = PAPER_SCENE) -> str:
    """The seeds of make run's protocol, read from the scene: its runs and the seeds per case
    of the paper's 500 time units (the others named by what sets them apart)."""
    from workflow.schema import load_scene  # noqa: PLC0415

    cases = load_scene(scene, protocol="decisive").cases()
    paper = Counter((c.scene.effects.gravity.C_E, c.scene.effects.collisions.C_I)
                    for c in cases if c.scene.particles.start == "lattice"
                    and c.scene.run.duration == PAPER_DURATION)
    others = Counter((c.scene.particles.start, c.scene.run.duration) for c in cases
                     if (c.scene.particles.start, c.scene.run.duration) != ("lattice",
                                                                          PAPER_DURATION))
    counts = sorted(set(paper.values()))
    text = (f"{len(cases)} runs: {' to '.join(map(str, counts[::max(1, len(counts) - 1)]))} "
            f"seeds per (C_E, C_I) of the paper's 500 time units")
    for (start, duration), n in sorted(others.items()):
        what = f"the {start} start" if start != "lattice" else f"{duration:g} time units"
        text += f", {n} runs of {what}"
    return text


def protocol_seeds(runs) -> object:
    """``seeds(C_E, C_I)`` for :func:`predict` from ``runs``, each ``(C_E, C_I, start,
    duration, count)``: the seeds per case of the paper's 500 time units and lattice start
    (1 where there is none), with the longer lattice runs attached (:func:`with_long_runs`);
    runs of another start are not the paper's findings' cases."""
    paper, longer = Counter(), Counter()
    for ce, ci, start, duration, count in runs:
        if str(start or "lattice") != "lattice":
            continue
        if float(duration) == PAPER_DURATION:
            paper[(ce, ci)] += count
        else:
            longer[(ce, ci, float(duration))] += count
    return with_long_runs(seeds_per_case(paper),
                          [(ce, ci, k, d) for (ce, ci, d), k in sorted(longer.items())])


def seeds_of_groups(groups):
    """``seeds(C_E, C_I)`` of a run's groups (:func:`protocol_seeds`)."""
    return protocol_seeds((g.C_E, g.C_I, g.first.summary.get("start"),
                           g.first.summary.get("duration", PAPER_DURATION), g.n_seeds)
                          for g in groups)


def protocol_blocks(groups, findings, pilot_path: Path = PILOT) -> list:
    """The report's section on the protocol: which one, and the power calculation (each
    finding's predicted half-width under this run's seeds, from the pilot, beside its
    verdict)."""
    protocols = sorted({str(c.summary.get("protocol", "none")) for g in groups for c in g.cases})
    seeds = sorted({g.n_seeds for g in groups})
    durations = sorted({float(c.summary["duration"]) for g in groups for c in g.cases})
    b: list = [("h", 2, "Protocol and power")]
    b.append(("p", f"Protocol(s) of this run: {', '.join(protocols)}; seeds per case "
                   f"{'/'.join(map(str, seeds))}; {', '.join(f'{d:g}' for d in durations)} "
                   "time units. The paper's own protocol is one run of 500 time units per "
                   "case (python -m workflow run scenes/paper.toml --protocol paper); make run "
                   f"uses 'decisive' ({decisive_text()}), chosen by the power calculation "
                   "below so that each verdict is stable (doc/protocol.md)."))
    try:
        pilot = read_pilot(pilot_path)
    except OSError:
        b.append(("p", f"No pilot ({pilot_path}): no power calculation."))
        return b
    verdict = {f.key: f.verdict for f in findings}
    preds = predict(pilot, seeds_of_groups(groups))
    b.append(("p", "Before running: each finding's deciding interval, predicted from the "
                   "pilot's seed-to-seed scatter for this run's seeds, at the finding's "
                   "family-wise level; expected decided when its half-width is below the "
                   "margin (the pilot value's distance from the decision boundary)."))
    b.append(("table", HEADER + ["verdict of this run"],
              [p.row() + [verdict.get(p.key, "n/a")] for p in preds]))
    return b
