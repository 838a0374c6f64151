"""The paper's Figures 2-4, and Figure 5 (P_B - P_A against theory), as PNG and SVG.

Panel layout as in the paper: columns C_E, rows C_I, panels lettered down
the columns (A-E: the first C_E with C_I rising). Where a case has several
seeds the curves are their mean with a 95% Student-t band, and the first
seed is drawn thin as the paper drew its single run.
"""

from __future__ import annotations

import math
import textwrap
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .ensemble import Group, grid_layout  # noqa: E402
from .findings import by_gravity, pooled_delta_p, r2_interval  # noqa: E402
from .maxwell import component_pdf  # noqa: E402
from .stats import t_bounds  # noqa: E402


def _title(fig, text: str) -> None:
    """A figure title wrapped to the figure's width (a 1 x 1 grid is narrow)."""
    width = int(fig.get_size_inches()[0] * 13)
    fig.suptitle(textwrap.fill(text, max(width, 30)), fontsize=9)


def _save(fig, out: Path, name: str) -> list[Path]:
    paths = []
    for ext in ("png", "svg"):
        p = out / f"{name}.{ext}"
        fig.savefig(p, dpi=110 if ext == "png" else None, metadata={"Date": None}
                    if ext == "svg" else None)
        paths.append(p)
    plt.close(fig)
    return paths


def _grid(groups: list[Group], panel_size=(3.2, 2.4)):
    ces, cis, cells = grid_layout(groups)
    # at least 6 inches wide so that the title fits above one column
    width = max(panel_size[0] * len(ces), 6.0)
    fig, axes = plt.subplots(len(cis), len(ces), figsize=(width, panel_size[1] * len(cis)),
                             squeeze=False, constrained_layout=True)
    placed = {}
    for g in groups:
        key = (g.C_E, g.C_I)
        if key in placed:
            continue  # a second scene with the same (C_E, C_I): the first is drawn
        placed[key] = g
    for (ce, ci), (i, j, letter) in cells.items():
        ax = axes[i][j]
        ax.set_title(f"({letter}) (C_E, C_I) = ({ce:g}, {ci:g})", fontsize=8)
        ax.tick_params(labelsize=7)
        if (ce, ci) not in placed:
            ax.text(0.5, 0.5, "no run", ha="center", va="center", transform=ax.transAxes)
    return fig, axes, cells, placed


def _mean_band(curves: list[np.ndarray]):
    a = np.vstack(curves)
    n = a.shape[0]
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        # the running pressure is undefined (nan) at t = 0
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(a, axis=0)
        if n < 2:
            return mean, None, None
        sem = np.nanstd(a, axis=0, ddof=1) / math.sqrt(n)
    lo, hi = t_bounds(mean, sem, n - 1)
    return mean, lo, hi


def figure_pressure(groups: list[Group], out: Path) -> list[Path]:
    """Figure 2: running P_A and P_B against time, theory's P_B = P_A + N m g / L dashed."""
    fig, axes, cells, placed = _grid(groups)
    for key, g in placed.items():
        i, j, _ = cells[key]
        ax = axes[i][j]
        t = g.first.pressure.time
        lo_all, hi_all = [], []
        means = {}
        th = g.delta_p_theory()
        for wall, colour in (("A", "tab:blue"), ("B", "tab:red")):
            if wall not in g.first.pressure.running:
                continue
            curves = [np.interp(t, c.pressure.time, c.pressure.running[wall]) for c in g.cases]
            mean, lo, hi = _mean_band(curves)
            means[wall] = mean
            ax.plot(t, mean, color=colour, lw=0.9,
                    label=f"P_{wall}" + (" (mean)" if g.n_seeds > 1 else ""))
            if lo is not None:
                ax.fill_between(t, lo, hi, color=colour, alpha=0.25, lw=0)
                ax.plot(t, curves[0], color=colour, lw=0.4, alpha=0.7,
                        label=f"seed {g.first.seed}" if wall == "A" else None)
        if "A" in means:
            # the running P_B - P_A tends to N m g / L as 1/t (doc/model.md 2 identity)
            means["theory"] = means["A"] + th
            ax.plot(t, means["theory"], color="k", ls="--", lw=0.8, label="P_A + N m g / L")
        late = t >= 0.1 * t[-1]
        for mean in means.values():
            if np.isfinite(mean[late]).any():
                lo_all.append(np.nanmin(mean[late]))
                hi_all.append(np.nanmax(mean[late]))
        s0, s1 = g.first.pressure.steady_window
        if np.isfinite(s0):
            ax.axvspan(s0, s1, color="0.92", zorder=0)
        dp = g.delta_p()
        txt = f"P_B-P_A = {dp.value:.3g}" if np.isfinite(dp.value) else "P_B-P_A n/a"
        if dp.defined:
            txt += f" [{dp.lo:.3g}, {dp.hi:.3g}]"
        txt += f", theory {th:.3g}" + (f", {g.n_seeds} seeds" if g.n_seeds > 1 else "")
        ax.set_title(f"{ax.get_title()}\n{txt}", fontsize=7)
        if lo_all:
            lo, hi = min(lo_all), max(hi_all)
            pad = 0.15 * max(hi - lo, 0.05 * abs(hi), 1e-12)
            ax.set_ylim(lo - 2 * pad, hi + pad)
        ax.set_xlabel("time", fontsize=7)
        ax.set_ylabel("pressure", fontsize=7)
        if (i, j) == (0, 0):
            ax.legend(fontsize=6, loc="upper right")
    seeds = max((g.n_seeds for g in groups), default=1)
    ens = (f"; mean over {seeds} seeds with its 95% band, the first seed thin" if seeds > 1
           else "")
    _title(fig, "Running wall pressure P = I / (L t) (paper's Figure 2); dashed: the theory's P_B "
                f"= P_A + N m g / L; grey: steady window of P_B - P_A{ens}")
    return _save(fig, out, "fig2_pressure")


def figure_velocity(groups: list[Group], out: Path) -> list[Path]:
    """Figure 3: v_x PDF (pooled over seeds) with the least-squares Maxwell-Boltzmann fit."""
    fig, axes, cells, placed = _grid(groups)
    for key, g in placed.items():
        i, j, _ = cells[key]
        ax = axes[i][j]
        fit = g.pooled
        if fit is None:
            ax.text(0.5, 0.5, "no dump", ha="center", va="center", transform=ax.transAxes)
            continue
        ax.stairs(fit.pdf, fit.edges, fill=True, color="0.6",
                  label="v_x PDF" + (" (pooled)" if g.n_seeds > 1 else ""))
        if g.n_seeds > 1:
            centres = 0.5 * (fit.edges[1:] + fit.edges[:-1])
            per_seed = [np.interp(centres, 0.5 * (c.velocity.vx.edges[1:] +
                                                  c.velocity.vx.edges[:-1]),
                                  c.velocity.vx.pdf, left=0.0, right=0.0) for c in g.cases]
            _, lo, hi = _mean_band(per_seed)
            ax.fill_between(centres, lo, hi, step="mid", color="0.2", alpha=0.25, lw=0,
                            label="95% band over seeds")
            ax.stairs(g.first.velocity.vx.pdf, g.first.velocity.vx.edges, color="0.1",
                      lw=0.5, label=f"seed {g.first.seed}")
        v = np.linspace(fit.edges[0], fit.edges[-1], 400)
        if np.isfinite(fit.kT):
            ax.plot(v, component_pdf(v, fit.kT, fit.m), color="red", lw=1.0, label="MB fit")
        r2 = r2_interval(g)
        txt = f"R^2 = {r2.value:.4f}"
        if g.n_seeds > 1 and r2.defined:
            txt += f" [{r2.lo:.4f}, {r2.hi:.4f}]\n{g.n_seeds} seeds; pooled {fit.r2:.4f}"
        txt += f"\nkT = {fit.kT:.3g}"
        ax.text(0.02, 0.97, txt, transform=ax.transAxes, fontsize=6, va="top")
        ax.set_xlabel("v_x", fontsize=7)
        ax.set_ylabel("PDF", fontsize=7)
        if (i, j) == (0, 0):
            ax.legend(fontsize=6, loc="upper right")
    w = next((g.first.velocity_window for g in groups if g.first.velocity_window), None)
    span = f" between {w[0]:g} and {w[1]:g}" if w else ""
    seeds = max((g.n_seeds for g in groups), default=1)
    ens = (f"; pooled over {seeds} seeds, the 95% band of the seeds' PDFs, the first seed as "
           "a line" if seeds > 1 else "")
    _title(fig, f"v_x distribution{span} with least-squares Maxwell-Boltzmann fit "
                f"(paper's Figure 3){ens}")
    return _save(fig, out, "fig3_velocity")


def figure_r2(groups: list[Group], out: Path) -> list[Path]:
    """Figure 4: R^2 against C_I (a line per C_E) and against C_E (a line per C_I)."""
    fig, (ax_a, ax_b) = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    with_v = [g for g in groups if g.has_velocity()]
    for ax, x_of, line_of, xlabel, line_name in (
            (ax_a, lambda g: g.C_I, lambda g: g.C_E, "C_I", "C_E"),
            (ax_b, lambda g: g.C_E, lambda g: g.C_I, "C_E", "C_I")):
        for lv in sorted({line_of(g) for g in with_v}):
            pts = sorted((g for g in with_v if line_of(g) == lv), key=x_of)
            x = np.array([x_of(g) for g in pts])
            cis = [r2_interval(g) for g in pts]
            y = np.array([c.value for c in cis])
            err = np.array([[c.value - c.lo if c.defined else 0.0 for c in cis],
                            [c.hi - c.value if c.defined else 0.0 for c in cis]])
            ax.errorbar(x, y, yerr=err, marker="o", ms=4, capsize=3, lw=1,
                        label=f"{line_name} = {lv:g}")
        ax.axhline(0.99, color="0.5", ls=":", lw=0.8)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("R^2 of the MB fit")
        if with_v:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no dumps: no velocity histograms", ha="center",
                    transform=ax.transAxes)
    ax_a.set_title("(a) R^2 against C_I", fontsize=9)
    ax_b.set_title("(b) R^2 against C_E", fontsize=9)
    _title(fig, "Dependence of R^2 on C_E and C_I (paper's Figure 4); bars: 95% t over seeds")
    return _save(fig, out, "fig4_r2")


def figure_delta_p(groups: list[Group], out: Path) -> list[Path]:
    """Figure 5: measured P_B - P_A against N m g / L with 95% intervals."""
    fig, ax = plt.subplots(figsize=(5, 4), constrained_layout=True)
    cmap = plt.get_cmap("viridis")
    cis_levels = sorted({g.C_I for g in groups})
    theory_vals = []
    for k, ci_level in enumerate(cis_levels):
        pts = [g for g in groups if g.C_I == ci_level]
        x = np.array([g.delta_p_theory() for g in pts])
        ivs = [g.delta_p() for g in pts]
        y = np.array([iv.value for iv in ivs])
        err = np.array([[iv.value - iv.lo if iv.defined else 0.0 for iv in ivs],
                        [iv.hi - iv.value if iv.defined else 0.0 for iv in ivs]])
        # spread the C_I series a little along x so that the bars do not overlap
        dx = (k - (len(cis_levels) - 1) / 2) * 4e-4
        ax.errorbar(x + dx, y, yerr=err, fmt="o", ms=4, capsize=3,
                    color=cmap(k / max(len(cis_levels) - 1, 1)), label=f"C_I = {ci_level:g}")
        theory_vals += list(x)
    # the finding's own estimate: every run at one gravity pooled over C_I and seeds
    pooled = [(members[0].delta_p_theory(), pooled_delta_p(members)) for members in
              by_gravity(groups)]
    pooled = [(x, iv) for x, iv in pooled if iv.defined]
    if pooled:
        ax.errorbar([x + 1.5e-3 for x, _ in pooled], [iv.value for _, iv in pooled],
                    yerr=[[iv.value - iv.lo for _, iv in pooled],
                          [iv.hi - iv.value for _, iv in pooled]],
                    fmt="s", ms=5, capsize=4, color="k", label="pooled over C_I")
    hi = max(theory_vals + [0.03]) * 1.1
    ax.plot([0, hi], [0, hi], "k--", lw=0.9, label="theory N m g / L")
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("N m g / L (theory)")
    ax.set_ylabel("measured P_B - P_A (steady window)")
    ax.legend(fontsize=7)
    ax.set_title("P_B - P_A against momentum balance; 95% intervals\n(t over seeds, or one "
                 "run's momentum-fluctuation interval)", fontsize=8)
    return _save(fig, out, "fig5_delta_p")


def make_figures(groups: list[Group], out: Path) -> list[Path]:
    """All four figures into ``out`` (PNG and SVG each)."""
    out = Path(out)
    paths = []
    for fn in (figure_pressure, figure_velocity, figure_r2, figure_delta_p):
        paths += fn(groups, out)
    return paths
