"""R^2 of the Maxwell-Boltzmann fit of v_x under readings of the paper's method.

doc/r2_sensitivity.md has the numbers and the reading adopted.


The paper fits "the arithmetic mean of spatial distribution between 250 and
500" of v_x and reports R^2 of a least-squares MB fit (about 0.98 at
C_I = 0.3, >= 0.99 at 0.5 and 0.7). This module recomputes R^2 of each case
under variants of that method, one aspect changed at a time from the
project's reading (:data:`BASE`: every snapshot 250-500 pooled, 41 bins over
+-4 rms, density, kT free, the bin-averaged PDF; analysis/maxwell.py):

- bins: 20, 40, 80, 160;
- range: +-3 v0, +-4 v0, the data's min-max;
- normalisation: counts (R^2 is invariant under a common scale), max-normalised
  (histogram and model each scaled to peak 1);
- fit: kT fixed to m <v_x^2>, the model sampled at bin centres instead of
  bin-averaged, the cumulative distribution fitted instead of the PDF;
- snapshots: 1 (each single snapshot fitted alone, R^2 averaged over them),
  10, 50 evenly spaced, all; and the time mean of the snapshots' normalised
  histograms (identical to the pooled histogram when every snapshot has the
  same particles and bins);
- window: 0-500, 100-500 (needs dumps over the whole run), and 0-500 with
  80 bins.

Each variant gives R^2 per case, then a mean with its Student-t interval over
the seeds of a group (C_E, C_I). The fits are those of analysis/maxwell.py
(:func:`~analysis.maxwell.histogram_edges`,
:func:`~analysis.maxwell.density_histogram`, :func:`~analysis.maxwell.fit_histogram`
and :func:`~analysis.maxwell.r_squared`: the base reading is exactly
:func:`~analysis.maxwell.fit_maxwell_boltzmann`'s); only the readings that change the
fitted model (kT fixed, centre-sampled, peak-normalised, CDF) fit here, with
:func:`fit_kT`.

The report shows :func:`r2_section` over a few seeds per case; ``python -m studies
r2-sensitivity OUT`` (:mod:`studies.r2_sensitivity`) over every seed, written to
``OUT/r2_sensitivity.csv`` and ``OUT/r2_sensitivity.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy import optimize

from .ensemble import Group
from .io import read_dump
from .judging import levels, same
from .maxwell import (COMPONENT_SPAN, DEFAULT_BINS, component_cdf, component_pdf,
                      bin_model, density_histogram, fit_histogram, histogram_edges, r_squared)
from .stats import ci_text, fmt, integrated_autocorrelation_time, t_interval
from .velocity import PAPER_WINDOW

#: the band counted as the paper's "about 0.98" at C_I = 0.3
ABOUT_BAND = (0.975, 0.985)
#: the paper's claim at C_I = 0.5 and 0.7
PAPER_R2_HIGH = 0.99


@dataclass(frozen=True)
class Variant:
    """One reading of the paper's R^2.

    Attributes
    ----------
    aspect : str
        What it changes (``"bins"``, ``"range"``, ...; ``"base"``).
    label : str
        The setting, for the table.
    window : (float, float)
        Time window of the snapshots as fractions of the run's duration
        (the paper's 250-500 of 500 is (0.5, 1.0)).
    snapshots : int or None
        Evenly spaced snapshots of the window (None: all of them).
    mode : {"pooled", "single", "mean_hist"}
        One histogram of every sample; each snapshot fitted alone (R^2
        averaged); the mean of the snapshots' normalised histograms.
    bins : int
    span : str
        ``"rms4"`` (+-4 rms, the project's), ``"v0_3"``, ``"v0_4"``, ``"minmax"``.
    norm : {"density", "counts", "max"}
    fit : {"free", "fixed", "centre", "cdf"}
        kT free (bin-averaged model); kT = m <v_x^2>; kT free with the PDF at
        bin centres; kT free on the cumulative distribution.
    """

    aspect: str
    label: str
    window: tuple = (0.5, 1.0)
    snapshots: int | None = None
    mode: str = "pooled"
    bins: int = DEFAULT_BINS
    span: str = "rms4"
    norm: str = "density"
    fit: str = "free"


BASE = Variant("base", "project: 250-500 (second half), all snapshots pooled, 41 bins +-4 rms, "
                       "density, kT free, bin-averaged PDF")


def variants() -> list[Variant]:
    """The base and every variant, one aspect changed at a time."""
    v = [BASE]
    v += [replace(BASE, aspect="bins", label=f"{b} bins", bins=b) for b in (20, 40, 80, 160)]
    v += [replace(BASE, aspect="range", label=lab, span=s)
          for lab, s in (("+-3 v0", "v0_3"), ("+-4 v0", "v0_4"), ("data min-max", "minmax"))]
    v += [replace(BASE, aspect="normalisation", label="counts", norm="counts"),
          replace(BASE, aspect="normalisation", label="max-normalised (peak 1)", norm="max")]
    v += [replace(BASE, aspect="fit", label="kT fixed = m <v_x^2>", fit="fixed"),
          replace(BASE, aspect="fit", label="PDF at bin centres", fit="centre"),
          replace(BASE, aspect="fit", label="CDF fitted", fit="cdf")]
    v += [replace(BASE, aspect="snapshots", label="1 (each alone, R^2 averaged)", mode="single")]
    v += [replace(BASE, aspect="snapshots", label=f"{n} evenly spaced", snapshots=n)
          for n in (10, 50)]
    v += [replace(BASE, aspect="snapshots", label="time mean of the snapshots' histograms",
                  mode="mean_hist"),
          replace(BASE, aspect="snapshots", label="1 snapshot, 20 bins", mode="single", bins=20)]
    v += [replace(BASE, aspect="window", label=f"{500 * w[0]:g}-{500 * w[1]:g} (of 500)",
                  window=w) for w in ((0.0, 1.0), (0.2, 1.0))]
    v += [replace(BASE, aspect="combined", label="0-500 (of 500), 80 bins", window=(0.0, 1.0),
                  bins=80)]
    return v


# --------------------------------------------------------------------------
# the snapshots of a case


def case_frames(folder: Path, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Times (time) and v_x (velocity) of every snapshot of a case's dump, shape (frames, atoms)."""
    frames = read_dump(Path(folder) / "dump.lammpstrj", dt)
    # float32 values, as MDAnalysis holds them (the case analysis's histograms)
    return np.asarray(frames.times, dtype=float), frames.velocities(1)[:, :, 0].astype(float)


def select_frames(times: np.ndarray, window, snapshots: int | None) -> np.ndarray | None:
    """Indices of the snapshots in ``window`` (``snapshots`` evenly spaced); None if not covered.

    The window counts as covered when the dump's first and last snapshots
    lie within one snapshot interval of its ends.
    """
    t0, t1 = window
    step = float(np.median(np.diff(times))) if times.size > 1 else 0.0
    if times.size == 0 or times[0] > t0 + step + 1e-9 or times[-1] < t1 - step - 1e-9:
        return None
    idx = np.flatnonzero((times >= t0 - 1e-9) & (times <= t1 + 1e-9))
    if snapshots is not None and snapshots < idx.size:
        idx = idx[np.unique(np.round(np.linspace(0, idx.size - 1, snapshots)).astype(int))]
    return idx


# --------------------------------------------------------------------------
# R^2 of one histogram under a reading


def edges_for(samples: np.ndarray, v: Variant, v0: float = 1.0) -> np.ndarray:
    """Bin edges of a variant: the project's +-4 rms, +-3 or +-4 v0, or the data's min-max."""
    if v.span == "rms4":
        return histogram_edges(samples, "component", v.bins)
    if v.span == "minmax":
        return np.linspace(float(np.min(samples)), float(np.max(samples)), v.bins + 1)
    span = {"v0_3": 3.0, "v0_4": COMPONENT_SPAN}[v.span] * v0
    return np.linspace(-span, span, v.bins + 1)


def fit_kT(model, observed: np.ndarray, kT0: float) -> float:
    """Least-squares kT of ``model(kT)`` against ``observed`` (kT = exp(p) kept positive)."""
    sol = optimize.least_squares(lambda p: model(math.exp(p[0])) - observed,
                                 x0=[math.log(max(kT0, 1e-12))], method="lm")
    return math.exp(sol.x[0])


def histogram_r2(samples: np.ndarray, edges: np.ndarray, v: Variant, m: float = 1.0,
                 pdf: np.ndarray | None = None) -> float:
    """R^2 of the MB fit of one v_x histogram under a variant's normalisation and fit.

    Parameters
    ----------
    samples : ndarray
        The v_x values behind the histogram (velocity).
    edges : ndarray
        Bin edges (velocity).
    pdf : ndarray, optional
        The density histogram to fit instead of the samples' own (the time mean
        of several snapshots' histograms).
    """
    x = np.asarray(samples, dtype=float).ravel()
    kT_moment = m * float(np.mean(x * x))
    if pdf is None:
        pdf = density_histogram(x, edges)
    if v.fit == "fixed":
        return r_squared(pdf, bin_model(edges, kT_moment, m, "component"))
    if v.fit == "centre":
        centres = 0.5 * (edges[:-1] + edges[1:])
        kT = fit_kT(lambda k: component_pdf(centres, k, m), pdf, kT_moment)
        return r_squared(pdf, component_pdf(centres, kT, m))
    if v.fit == "cdf":
        below = float(np.mean(x < edges[0]))
        observed = below + np.cumsum(pdf * np.diff(edges))
        kT = fit_kT(lambda k: component_cdf(edges[1:], k, m), observed, kT_moment)
        return r_squared(observed, component_cdf(edges[1:], kT, m))
    if v.norm == "max":
        centres = 0.5 * (edges[:-1] + edges[1:])
        peak = pdf / np.max(pdf) if np.max(pdf) > 0 else pdf
        kT = fit_kT(lambda k: np.exp(-m * centres**2 / (2.0 * k)), peak, kT_moment)
        return r_squared(peak, np.exp(-m * centres**2 / (2.0 * kT)))
    kT, _, r2, model = fit_histogram(edges, pdf, m, "component", kT0=kT_moment)
    if v.norm == "counts":
        # counts = density x samples x width, and the model the same: R^2 unchanged
        scale = x.size * np.diff(edges)
        return r_squared(pdf * scale, model * scale)
    return r2


def time_window(v: Variant, duration: float) -> tuple[float, float]:
    """A variant's window in time units for a run of ``duration``."""
    return (v.window[0] * duration, v.window[1] * duration)


def variant_r2(times: np.ndarray, vx: np.ndarray, v: Variant, m: float = 1.0,
               v0: float = 1.0, duration: float = PAPER_WINDOW[1]) -> float:
    """R^2 of one case's snapshots under a variant; nan when its window is not in the dump."""
    idx = select_frames(times, time_window(v, duration), v.snapshots)
    if idx is None or idx.size == 0:
        return math.nan
    frames = vx[idx]
    if v.mode == "single":
        return float(np.mean([histogram_r2(f, edges_for(f, v, v0), v, m) for f in frames]))
    samples = frames.ravel()
    edges = edges_for(samples, v, v0)
    if v.mode == "mean_hist":
        mean_pdf = np.mean([density_histogram(f, edges) for f in frames], axis=0)
        return histogram_r2(samples, edges, v, m, pdf=mean_pdf)
    return histogram_r2(samples, edges, v, m)


# --------------------------------------------------------------------------
# what a perfect Maxwellian gives under the same reading


def effective_samples(vx: np.ndarray, idx: np.ndarray) -> int:
    """Independent v_x samples behind the snapshots ``idx``: atoms x frames / tau (at least atoms).

    tau is the integrated autocorrelation time of each particle's v_x^2 over
    those snapshots (:func:`analysis.stats.integrated_autocorrelation_time`),
    as in :class:`analysis.velocity.VelocityDistribution`.
    """
    frames = vx[idx]
    tau = integrated_autocorrelation_time(frames**2) if len(idx) > 1 else 1.0
    return int(max(frames.shape[1], round(frames.size / tau)))


def null_r2(v: Variant, n_eff: int, n_atoms: int, kT: float, m: float = 1.0, v0: float = 1.0,
            draws: int = 20, seed: int = 0) -> float:
    """Mean R^2 a perfect Maxwellian at kT gives under the variant with this much data (-).

    Pooled readings: ``n_eff`` independent samples in one histogram; one
    snapshot: ``n_atoms`` samples per histogram. Each draw is fitted exactly
    as the data (:func:`histogram_r2` with the variant's edges).
    """
    rng = np.random.default_rng(seed)
    n = n_atoms if v.mode == "single" else n_eff
    out = []
    for _ in range(draws):
        x = rng.normal(0.0, math.sqrt(kT / m), int(n))
        out.append(histogram_r2(x, edges_for(x, v, v0), v, m))
    return float(np.mean(out))


# --------------------------------------------------------------------------
# over the cases of each C_I


@dataclass
class Row:
    """One variant over the C_I levels: R^2 per case, and a perfect Maxwellian's, per C_I.

    Attributes
    ----------
    variant : Variant
    values : dict of float to ndarray
        C_I -> R^2 of every case there (seeds and C_E) (-).
    null : dict of float to ndarray
        C_I -> :func:`null_r2` of every case (-).
    """

    variant: Variant
    values: dict
    null: dict

    def interval(self, C_I: float):
        """Mean R^2 over the cases of one C_I with its Student-t 95% interval."""
        return t_interval(self.values[C_I])

    def null_mean(self, C_I: float) -> float:
        v = self.null[C_I]
        return float(np.nanmean(v)) if np.isfinite(v).any() else math.nan


def case_r2s(case, vs: list[Variant], draws: int = 20) -> list[tuple[float, float]]:
    """(R^2, a perfect Maxwellian's R^2) of one case under every variant (one read of its dump)."""
    s = case.summary
    m, v0, duration = float(s["m"]), float(s.get("v0", 1.0)), float(s["duration"])
    times, vx = case_frames(case.folder, float(s["dt"]))
    out = []
    for v in vs:
        idx = select_frames(times, time_window(v, duration), v.snapshots)
        if idx is None or idx.size == 0:
            out.append((math.nan, math.nan))
            continue
        kT = m * float(np.mean(vx[idx] ** 2))
        out.append((variant_r2(times, vx, v, m, v0, duration),
                    null_r2(v, effective_samples(vx, idx), vx.shape[1], kT, m, v0, draws)))
    return out


def sensitivity(groups: list[Group], vs: list[Variant] | None = None,
                draws: int = 20) -> list[Row]:
    """Every variant's R^2 over the cases (with a dump) of these groups, by C_I."""
    vs = variants() if vs is None else vs
    r2, null = {}, {}
    for ci in levels(g.C_I for g in groups):
        cases = [c for g in groups if same(g.C_I, ci) for c in g.cases
                 if (Path(c.folder) / "dump.lammpstrj").is_file()]
        if cases:
            arr = np.array([case_r2s(c, vs, draws) for c in cases], dtype=float)
            r2[ci], null[ci] = arr[:, :, 0], arr[:, :, 1]
    return [Row(v, {ci: a[:, i] for ci, a in r2.items()}, {ci: a[:, i] for ci, a in null.items()})
            for i, v in enumerate(vs)]


def mid_groups(groups: list[Group]) -> list[Group]:
    """The 2D groups of the paper's R^2 claims with a dump: C_I = 0.3, 0.5 and 0.7."""
    return [g for g in groups if any(same(g.C_I, ci) for ci in (0.3, 0.5, 0.7))
            and g.has_velocity() and int(g.first.summary.get("dimension", 2)) == 2]


def reading_matches(row: Row) -> tuple[str, str]:
    """Whether a reading gives "about 0.98" at C_I = 0.3 and >= 0.99 at 0.5 and 0.7.

    "About 0.98": the interval over the cases (or the single value) meets
    :data:`ABOUT_BAND`; ">= 0.99": the interval's upper end reaches 0.99.

    Returns
    -------
    (str, str)
        ``"yes"``, ``"no"`` or ``"n/a"`` (no value) for C_I = 0.3 and for 0.5 / 0.7.
    """
    mid, high = [], []
    for ci in row.values:
        iv = row.interval(ci)
        if not np.isfinite(iv.value):
            continue
        lo, hi = (iv.lo, iv.hi) if iv.defined else (iv.value, iv.value)
        if same(ci, 0.3):
            mid.append(lo <= ABOUT_BAND[1] and hi >= ABOUT_BAND[0])
        else:
            high.append(hi >= PAPER_R2_HIGH)

    def word(flags):
        return "n/a" if not flags else ("yes" if all(flags) else "no")

    return word(mid), word(high)


# --------------------------------------------------------------------------
# outputs: the table, the CSV, the report section


def table(rows: list[Row]) -> tuple[list, list]:
    """(header, rows): one row per variant; per C_I its R^2 [95% t] and a perfect Maxwellian's."""
    cis = sorted(rows[0].values) if rows else []
    header = ["aspect", "reading"]
    for ci in cis:
        header += [f"R^2 at C_I = {ci:g}", f"perfect MB at C_I = {ci:g}"]
    header += ["about 0.98 at C_I = 0.3", ">= 0.99 at C_I = 0.5, 0.7"]
    out = []
    for r in rows:
        cells = []
        for ci in cis:
            cells += [ci_text(r.interval(ci), ".4f"), fmt(r.null_mean(ci), ".4f")]
        out.append([r.variant.aspect, r.variant.label] + cells + list(reading_matches(r)))
    return header, out


def csv_rows(rows: list[Row]) -> list[dict]:
    """Flat rows for ``r2_sensitivity.csv``: one per (variant, C_I)."""
    out = []
    for r in rows:
        for ci in sorted(r.values):
            iv = r.interval(ci)
            out.append({"aspect": r.variant.aspect, "reading": r.variant.label, "C_I": ci,
                        "cases": iv.n, "r2": iv.value, "r2_lo": iv.lo, "r2_hi": iv.hi,
                        "r2_perfect_mb": r.null_mean(ci)})
    return out


def verdict_text(rows: list[Row]) -> str:
    """Which readings give about 0.98 at C_I = 0.3 and keep >= 0.99 at 0.5 and 0.7 (or none)."""
    both = [r.variant.label for r in rows if reading_matches(r) == ("yes", "yes")]
    mid_only = [r.variant.label for r in rows if reading_matches(r) == ("yes", "no")]
    text = ("Readings giving about 0.98 at C_I = 0.3 while keeping R^2 >= 0.99 at "
            f"C_I = 0.5 and 0.7: {', '.join(both) if both else 'none'}.")
    if mid_only:
        text += (" Readings giving about 0.98 at C_I = 0.3 but below 0.99 at C_I = 0.5 or 0.7 "
                 f"too: {', '.join(mid_only)}.")
    return text


def has_mid_03(groups: list[Group]) -> bool:
    """Whether :func:`r2_section` has something to show: a group of :func:`mid_groups` at
    C_I = 0.3."""
    return any(same(g.C_I, 0.3) for g in mid_groups(groups))


def section_rows(groups: list[Group]) -> list[Row] | None:
    """:func:`sensitivity` over the groups :func:`r2_section` reads (:func:`mid_groups`), or
    None when it has nothing to show (:func:`has_mid_03`)."""
    return sensitivity(mid_groups(groups)) if has_mid_03(groups) else None


def r2_section(groups: list[Group], rows: list[Row] | None = None) -> list:
    """The report's section on the R^2 sensitivity: blocks ``("h" | "p" | "table", ...)``.

    Parameters
    ----------
    groups : list of Group
        Every group of the run; the 2D ones at C_I = 0.3, 0.5, 0.7 with dumps
        are used, every case (seed and C_E) of one C_I a measurement.
    rows : list of Row, optional
        Precomputed :func:`sensitivity` rows (computed here otherwise).
    """
    blocks = [("h", 2, "R^2 at C_I = 0.3: sensitivity to the reading of the paper's method")]
    if not has_mid_03(groups):
        blocks.append(("p", "No case at C_I = 0.3 with a dump: nothing to recompute."))
        return blocks
    rows = section_rows(groups) if rows is None else rows
    header, body = table(rows)
    blocks.append(("p", "R^2 of the Maxwell-Boltzmann fit of v_x recomputed from the dumps "
                        "under one change at a time from this project's reading (first row); "
                        "per C_I the mean over its cases (seeds and C_E) with the 95% "
                        "Student-t interval, and the mean R^2 a perfect Maxwellian gives "
                        "under the same reading with the same amount of independent data. "
                        "'About 0.98' means the interval meets [0.975, 0.985]; a reading "
                        "explains the paper only if it also keeps R^2 >= 0.99 at C_I = 0.5 "
                        "and 0.7, as the paper reports. Windows the dumps do not cover are "
                        "n/a (make run dumps 250-500 only). See doc/r2_sensitivity.md."))
    blocks.append(("table", header, body))
    blocks.append(("p", verdict_text(rows)))
    return blocks
