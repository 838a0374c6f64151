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

from analysis.ensemble import Group, grid_layout  # noqa: E402
from analysis.findings import by_gravity, pooled_delta_p, r2_interval  # noqa: E402
from analysis.maxwell import component_pdf  # noqa: E402
from analysis.stats import t_bounds  # noqa: E402


def _title(fig, text: str) -> None:
    """A figure title wrapped to the figure's width (a 1 x 1 grid is narrow)."""
    width = int(fig.get_size_inches()[0] * 13)
    fig.suptitle(textwrap.fill(text, max(width, 30)), fontsize=9)


def _save(fig, out: Path, name: str) -> list[Path]:
    paths = []
    for ext in ("png", "svg"):
        p = out / f"{name}.{ext}"
        # an SVG's ids from a fixed salt, not a random one: the same figure, the same bytes
        with plt.rc_context({"svg.hashsalt": name}):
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


def _no_data(ax, text="no velocity moments in walls.csv"):
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=8)


def figure_momentum(groups: list[Group], out: Path) -> list[Path]:
    """Figure 6: mean p_x(t) over seeds with its 95% band over the whole run, one panel
    per C_E, one colour per C_I (analysis.transients)."""
    from analysis.transients import group_transient  # noqa: PLC0415

    ces = sorted({g.C_E for g in groups})
    cis = sorted({g.C_I for g in groups})
    colours = plt.get_cmap("viridis")(np.linspace(0, 0.9, max(len(cis), 1)))
    fig, axes = plt.subplots(1, len(ces), figsize=(max(4.2 * len(ces), 6.0), 3.2),
                             squeeze=False, constrained_layout=True)
    for j, ce in enumerate(ces):
        ax = axes[0][j]
        drawn = False
        scale = []
        for g in groups:
            tr = group_transient(g) if g.C_E == ce else None
            if tr is None:
                continue
            c = colours[cis.index(g.C_I)]
            label = f"C_I = {g.C_I:g} ({tr.n_seeds})"
            if g.C_I > 0:
                band = np.r_[tr.px_lo, tr.px_hi] if np.isfinite(tr.px_lo).any() else tr.px
                scale.append(np.nanmax(np.abs(band)))
            else:
                # no collisions: the motion never decays and would hide the others
                label += f", up to {np.nanmax(np.abs(tr.px)):.0f}"
            ax.plot(tr.t, tr.px, color=c, lw=0.7, label=label)
            if np.isfinite(tr.px_lo).any():
                ax.fill_between(tr.t, tr.px_lo, tr.px_hi, color=c, alpha=0.2, lw=0)
            s0, s1 = tr.steady_window
            drawn = True
        if drawn and scale:
            ax.set_ylim(-1.15 * max(scale), 1.15 * max(scale))
        if drawn:
            ax.axvspan(s0, s1, color="0.93", zorder=0)
            ax.axhline(0, color="k", lw=0.5)
            ax.legend(fontsize=6, loc="lower left")
        else:
            _no_data(ax)
        ax.set_title(f"C_E = {ce:g}", fontsize=8)
        ax.set_xlabel("time", fontsize=7)
        ax.set_ylabel("mean p_x over seeds", fontsize=7)
        ax.tick_params(labelsize=7)
    _title(fig, "Figure 6: the gas's momentum p_x, mean over seeds with its 95% band (seeds in "
                "brackets): the motion the seeds share; grey the steady window")
    return _save(fig, out, "fig6_momentum")


def figure_relaxation(groups: list[Group], out: Path) -> list[Path]:
    """Figure 7: the excess kurtosis of v_x against time and against the measured
    interacting collisions per particle, its 1/e times against C_I with the kinetic-theory
    line, and the measured contact rates against the theory's."""
    from analysis.transients import group_transient  # noqa: PLC0415

    fig, axes = plt.subplots(2, 2, figsize=(9.0, 6.6), constrained_layout=True)
    (a_t, a_n), (a_tau, a_rate) = axes
    ces = sorted({g.C_E for g in groups})
    cis = sorted({g.C_I for g in groups})
    colours = plt.get_cmap("viridis")(np.linspace(0, 0.9, max(len(cis), 1)))
    styles = ["-", "--", ":", "-."]
    rows = []
    for g in groups:
        tr = group_transient(g)
        if tr is None:
            continue
        c = colours[cis.index(g.C_I)]
        ls = styles[ces.index(g.C_E) % len(styles)]
        lab = f"({g.C_E:g}, {g.C_I:g})"
        a_t.plot(np.maximum(tr.t, 1e-2), tr.kx, color=c, ls=ls, lw=0.8, label=lab)
        if g.C_I > 0 and np.isfinite(tr.coll).all():
            a_n.plot(np.maximum(tr.coll, 1e-3), tr.kx, color=c, ls=ls, lw=0.8, label=lab)
        if g.C_I > 0:
            rows.append((g, tr))
    if not rows and not a_t.lines:
        for ax in axes.ravel():
            _no_data(ax)
        _title(fig, "Figure 7: relaxation of the v_x distribution (no data)")
        return _save(fig, out, "fig7_relaxation")
    for ax in (a_t, a_n):
        ax.set_xscale("log")
        ax.axhline(-2, color="0.6", lw=0.5)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel("excess kurtosis of v_x (mean over seeds)", fontsize=7)
        ax.tick_params(labelsize=7)
    a_t.set_xlabel("time", fontsize=7)
    a_t.set_xlim(0.1, None)
    a_n.set_xlabel("interacting collisions per particle (measured)", fontsize=7)
    a_n.set_xlim(0.05, None)
    a_t.legend(fontsize=5, ncol=2, title="(C_E, C_I)", title_fontsize=6)
    a_t.set_title("from the +-v0 start (-2) to the Maxwellian (0)", fontsize=8)
    a_n.set_title("the same against collisions: they collapse if kinetic theory holds",
                  fontsize=8)
    ncoll = [tr.tau_collisions.value for _, tr in rows if np.isfinite(tr.tau_collisions.value)]
    n_e = float(np.mean(ncoll)) if ncoll else math.nan
    for g, tr in rows:
        c = colours[cis.index(g.C_I)]
        mk = "os^D"[ces.index(g.C_E) % 4]
        if np.isfinite(tr.tau.value):
            err = [[tr.tau.value - tr.tau.lo], [tr.tau.hi - tr.tau.value]] if tr.tau.defined \
                else None
            a_tau.errorbar(g.C_I, tr.tau.value, yerr=err, fmt=mk, color=c, ms=4, capsize=2)
        if np.isfinite(tr.rate.value) and tr.rate_theory > 0:
            err = [[tr.rate.value - tr.rate.lo], [tr.rate.hi - tr.rate.value]] \
                if tr.rate.defined else None
            a_rate.errorbar(g.C_I, tr.rate.value / tr.rate_theory, yerr=None if err is None
                            else np.asarray(err) / tr.rate_theory, fmt=mk, color=c, ms=4,
                            capsize=2, label=f"C_E = {g.C_E:g}" if g.C_I == max(
                                x.C_I for x, _ in rows if x.C_E == g.C_E) else None)
    ci_line = np.linspace(max(min(cis[1:] or [0.1]), 0.05), max(cis), 100)
    g0 = rows[0][0] if rows else None
    if g0 is not None and np.isfinite(n_e):
        import physics  # noqa: PLC0415

        s = g0.first.summary
        nu = np.array([physics.interacting_collision_rate(
            int(s["N"]), float(s["r"]), float(s["L"]), ci, float(s["m"]) * float(
                s.get("v0", 1.0)) ** 2, float(s["m"])) for ci in ci_line])
        a_tau.plot(ci_line, n_e / nu, color="k", lw=0.8,
                   label=f"{n_e:.2f} collisions / kinetic-theory rate")
        a_tau.legend(fontsize=6)
    a_tau.set_xscale("log")
    a_tau.set_yscale("log")
    a_tau.set_xlabel("C_I", fontsize=7)
    a_tau.set_ylabel("1/e time of the kurtosis (time)", fontsize=7)
    a_tau.set_title("decay time against C_I, 95% jackknife intervals", fontsize=8)
    a_rate.axhline(1, color="k", lw=0.8)
    a_rate.set_xlabel("C_I", fontsize=7)
    a_rate.set_ylabel("measured / kinetic-theory contact rate", fontsize=7)
    a_rate.set_title("interacting contacts over the steady window, 95% t intervals", fontsize=8)
    if a_rate.lines:
        a_rate.legend(fontsize=6)
    for ax in (a_tau, a_rate):
        ax.tick_params(labelsize=7)
    _title(fig, "Figure 7: relaxation of the v_x distribution from the lattice start, and "
                "kinetic theory's rate of interacting contacts")
    return _save(fig, out, "fig7_relaxation")


def make_figures(groups: list[Group], out: Path) -> list[Path]:
    """All figures into ``out`` (PNG and SVG each)."""
    out = Path(out)
    paths = []
    for fn in (figure_pressure, figure_velocity, figure_r2, figure_delta_p, figure_momentum,
               figure_relaxation):
        paths += fn(groups, out)
    return paths
