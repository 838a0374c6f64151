"""``python -m report OUT``: each case analysed (``analysis.json``), figures, report.

Writes into OUT: each case's ``analysis.json`` (its results; the workflow's
``summary.json`` is only read), ``analysis.csv`` (one row per case), ``fig2_pressure``,
``fig3_velocity``, ``fig4_r2``, ``fig5_delta_p`` (PNG and SVG), videos of the
cases whose scene asked for one (``<case>/video.mp4``), ``report.md`` and
``report.html``.
"""

from __future__ import annotations

import math
import os
import re
import textwrap
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import physics
from analysis.case import CaseResult, write_results
from analysis.ensemble import Group, make_groups, start_of
from analysis.findings import (NOT_APPLICABLE, NOT_REPRODUCED, NOT_RESOLVED, REPRODUCED, VERDICTS,
                               all_findings, findings_rows, plumbing_check, r2_interval)
from analysis.io import case_folders, write_analysis_csv, write_table_csv, write_text_atomic
from analysis.maxwell import DEFAULT_BINS
from analysis.out import analyse_all, split_completed
from analysis.power import protocol_blocks
from analysis.stats import bounds_text, ci_text, fmt

from .document import MARKS, to_html, to_markdown


class ReportError(ValueError):
    """OUT cannot be reported on (one-line message)."""


@dataclass
class AnalysedRun:
    """What :func:`make_report` produced from one OUT.

    Attributes
    ----------
    cases : list of CaseResult
    groups : list of Group
    findings : list of Finding
    failed : list of (str, str)
        ``(case_id, error)`` of the failed cases.
    files : list of Path
        Every file written.
    """

    cases: list
    groups: list
    findings: list
    failed: list
    files: list = field(default_factory=list)

    def counts(self) -> dict:
        c = {v: 0 for v in VERDICTS}
        for f in self.findings:
            c[f.verdict] += 1
        return c


def wants_video(summary: dict) -> bool:
    """The scene asked for a video (``"video": true`` in summary.json, from outputs.video)."""
    v = summary.get("video")
    if isinstance(v, dict):
        return bool(v.get("enabled", True))
    return bool(v)


def make_report(out: Path, window=None, bins: int = DEFAULT_BINS, n_null: int = 200,
                videos: bool | None = None, progress=None, jobs: int | None = None
                ) -> AnalysedRun:
    """Analyse every completed case of ``out`` and write figures and report.

    Parameters
    ----------
    out : Path
        A run output folder (doc/output_format.md).
    window : (float, float), optional
        Velocity-histogram window (time); default 250-500, or the last half
        of shorter runs.
    bins : int
        Bins of the velocity histograms.
    n_null : int
        Synthetic Maxwellian histograms per case for the R^2 band.
    videos : bool, optional
        True: a video of every case with a dump; False: none; None (default):
        the cases whose scene asked for one.
    progress : callable, optional
        Called with a one-line message per step.
    jobs : int, optional
        Cases analysed at a time, in child processes (default: one per core).

    Raises
    ------
    ReportError
        OUT missing, or without any completed case.
    OutputFormatError
        A file of a case does not follow doc/output_format.md.
    """
    out = Path(out)
    say = progress or (lambda msg: None)
    if not out.exists():
        raise ReportError(f"OUT '{out}' does not exist (give a folder written by "
                          "python -m workflow run)")
    if not out.is_dir():
        raise ReportError(f"OUT '{out}' is not a folder (give a folder written by "
                          "python -m workflow run)")
    folders = case_folders(out)
    if not folders:
        raise ReportError(f"OUT '{out}' holds no case folder with a summary.json "
                          "(doc/output_format.md)")
    completed, failed = split_completed(folders)
    # written only once every case has been read: a bad file stops the
    # report before anything that looks like a result is written
    cases = analyse_all(completed, dict(window=window, bins=bins, n_null=n_null, write=False),
                        jobs, say)
    if not cases:
        raise ReportError(f"OUT '{out}' holds no completed case ({len(failed)} failed)")
    files = [write_results(c) for c in cases]
    files.append(write_analysis_csv(out, [{"case_id": c.case_id, **c.results} for c in cases]))
    groups = make_groups(cases, n_null=n_null)
    findings = all_findings(groups)
    files.append(write_table_csv(out / "findings.csv", findings_rows(findings)))

    from .figures import make_figures  # noqa: PLC0415 (matplotlib only when drawing)
    from .video import make_video, video_source  # noqa: PLC0415

    wanted = []
    for c in cases:
        ask = wants_video(c.summary) if videos is None else videos
        if ask and video_source(c.folder) is not None:
            wanted.append(c)
        elif ask:
            c.notes.append("a video was asked for but the case has no video.lammpstrj or "
                           "dump.lammpstrj")
    # the R^2 sensitivity and the videos computed by worker processes while this one draws
    # the figures (the longest first)
    few = r2_groups(groups)
    workers = 0 if jobs == 1 else min(len(wanted) + 1, jobs or os.cpu_count() or 1)
    with ProcessPoolExecutor(max_workers=workers) if workers > 1 else nullcontext() as pool:
        r2_rows = pool.submit(r2_sensitivity_rows, few) if pool else None
        pending = []
        for c in wanted:
            say(f"video of {c.case_id}")
            pending.append(pool.submit(make_video, c.folder, c.summary) if pool else None)
        say("drawing figures")
        files += make_figures(groups, out)
        video_paths = [p.result() if p is not None else make_video(c.folder, c.summary)
                       for c, p in zip(wanted, pending)]
        say("the R^2 sensitivity")
        r2_rows = r2_rows.result() if r2_rows is not None else r2_sensitivity_rows(few)
    files += video_paths
    report = AnalysedRun(cases, groups, findings, failed, files)
    blocks = report_blocks(report, out, video_paths, r2_rows)
    write_text_atomic(out / "report.md", to_markdown(blocks, out))
    write_text_atomic(out / "report.html", to_html(blocks, f"Report: {out.name}", out))
    report.files += [out / "report.md", out / "report.html"]
    return report


def is_3d_case(c: CaseResult) -> bool:
    return int(c.summary.get("dimension", 2)) == 3


# --------------------------------------------------------------------------
# the report's content


def case_row(c: CaseResult) -> list:
    s = c.summary
    p = c.pressure
    dp = p.delta_p_ci
    eos = s.get("eos", {})
    r2 = s.get("mb", {}).get("r2") if s.get("mb") else None
    r2_null = s.get("mb", {}).get("r2_null_p05") if s.get("mb") else None
    return [
        c.case_id, fmt(c.C_E, "g"), fmt(c.C_I, "g"), str(c.seed),
        fmt(p.steady.get("A", math.nan)), fmt(p.steady.get("B", math.nan)),
        f"{fmt(dp.value)} {bounds_text(dp)}",
        fmt(p.delta_p_theory),
        f"{fmt(eos.get('P_B_modified_eos'))} ({fmt(eos.get('P_B_over_eos'), '.4f')})",
        (f"{fmt(r2, '.4f')} (null 5%: {fmt(r2_null, '.4f')})" if r2 is not None else "no dump"),
        fmt(s.get("mb", {}).get("kT")) if s.get("mb") else "n/a",
        fmt(s.get("mb", {}).get("kT_moment")) if s.get("mb") else "n/a",
        (f"{fmt(s['mb_vy'].get('r2'), '.4f')} / {fmt(s['mb_speed'].get('r2'), '.4f')}"
         if s.get("mb_vy") and s.get("mb_speed") else "n/a"),
        fmt(p.energy_rel_error, ".2e"),
        fmt(s.get("Kn", math.inf) if s.get("Kn") is not None else math.inf, ".3g"),
        fmt(s.get("wall_seconds"), ".3g"),
    ]


CASE_HEADER = ["case", "C_E", "C_I", "seed", "P_A", "P_B", "P_B - P_A [95% CI]", "N m g / L",
               "P_B mod. EOS (P_B / EOS)", "R^2 of v_x", "kT (fit)", "m <v_x^2>",
               "R^2 of v_y / speed", "energy error", "Kn", "wall s"]


def group_row(g: Group) -> list:
    pooled = g.pooled
    return [
        fmt(g.C_E, "g"), fmt(g.C_I, "g"), str(g.n_seeds),
        ci_text(g.delta_p()), fmt(g.delta_p_theory()),
        ci_text(r2_interval(g), ".4f") if g.has_velocity() else "no dump",
        (f"{pooled.r2:.4f} (null 5%: {fmt(g.pooled_r2_null[0], '.4f')})"
         if pooled is not None else "no dump"),
        ci_text(g.interval("mb.kT"), ".4g") if g.has_velocity() else "n/a",
        ci_text(g.interval("periodic_memory"), ".3f"),
        ci_text(g.interval("running_range"), ".3g"),
        ci_text(g.interacting_fraction(), ".4f") if g.C_I > 0 else "n/a",
    ]


def three_d_row(c: CaseResult) -> list:
    s = c.summary
    p = c.pressure
    dp = p.delta_p_ci
    eos = s.get("eos", {})
    axes = s.get("analysis", {}).get("identity_axes", {})
    extra = physics.many_body_fraction(int(s["N"]), float(s["r"]), float(s["L"]), c.C_I, 3)
    return [
        c.case_id, str(s["N"]),
        " / ".join(str(p.hits.get(w, 0)) for w in "EF"),
        " / ".join(fmt(axes.get(a), ".1e") for a in "xyz"),
        f"{fmt(dp.value)} {bounds_text(dp)}", fmt(p.delta_p_theory),
        fmt(p.steady.get("B", math.nan)), fmt(eos.get("P_B_modified_eos")),
        fmt(eos.get("P_B_over_eos"), ".4f"), fmt(extra, ".3g"),
    ]


THREE_D_HEADER = ["case", "N", "hits E / F", "identity residual x / y / z",
                  "P_B - P_A [95% CI]", "N m g / L^2", "P_B", "(N kT + N m g L) / L^3",
                  "P_B V / (N kT + N m g L)", "many-body term C_I^2 B2 n"]


GROUP_HEADER = ["C_E", "C_I", "seeds", "P_B - P_A mean [95%]", "N m g / L",
                "R^2 mean [95% t]", "R^2 pooled", "kT (fit) [95% t]", "periodic memory",
                "running-pressure range", "interacting / encounters [95%]"]


#: the figures' captions (Figure 2 shares the first screen with the findings summary)
FIGURE_CAPTIONS = {
    "fig2_pressure": "Figure 2: running pressure on walls A and B; dashed the theory's "
                     "P_B = P_A + N m g / L over the steady window",
    "fig3_velocity": "Figure 3: v_x PDF and least-squares Maxwell-Boltzmann fit, R^2",
    "fig4_r2": "Figure 4: R^2 against C_I and C_E, 95% t intervals over seeds",
    "fig5_delta_p": "Figure 5: measured P_B - P_A against N m g / L, 95% intervals",
}

SUMMARY_HEADER = ["#", "claim", "paper", "margin", "this run", "verdict"]

#: one line of ``Finding.ours``: "(C_E, C_I) = (a, b): numbers -> verdict"
OURS_LINE = re.compile(r"^(?:(?P<group>[^:]{1,60}?): )?(?P<text>.*?)"
                       r"(?: -> (?P<verdict>reproduced|not reproduced|not resolved|not applicable))?$",
                       re.DOTALL)

SHORT_CLAIM = 72
SHORT_VALUE = 60
SHORT_MARGIN = 36


def short_claim(f) -> str:
    """The claim in one short line: ``Finding.short`` if set, else the claim cut at a word."""
    return f.short or textwrap.shorten(f.claim, SHORT_CLAIM, placeholder=" …")


def short_paper(f) -> str:
    """The paper's value, its first clause (the full text is in the evidence)."""
    return textwrap.shorten(f.paper.split(";")[0], SHORT_VALUE, placeholder=" …")


def ours_rows(f) -> list:
    """``Finding.ours`` as rows (case group, numbers, verdict), one per line."""
    rows = []
    for line in f.ours:
        m = OURS_LINE.match(" ".join(str(line).split()))
        rows.append([m["group"] or "all", m["text"], m["verdict"] or ""])
    return rows


def short_ours(f) -> str:
    """This run's deciding number: ``Finding.summary`` if set, else derived from ``ours``.

    One line of ``ours`` is shortened; several are counted by verdict
    ("5 groups: 1 reproduced, 4 not resolved"), their numbers being in the
    finding's evidence.
    """
    if f.summary:
        return f.summary
    rows = ours_rows(f)
    if not rows:
        return "no data"
    if len(rows) == 1:
        line = " ".join(str(f.ours[0]).split()).removesuffix(f" -> {rows[0][2]}")
        return textwrap.shorten(line, SHORT_VALUE, placeholder=" …")
    counts = Counter(r[2] for r in rows if r[2])
    told = ", ".join(f"{counts[v]} {v}" for v in (REPRODUCED, NOT_REPRODUCED, NOT_RESOLVED)
                     if counts[v])
    return f"{len(rows)} groups: {told}" if told else f"{len(rows)} groups (see evidence)"


def summary_rows(findings: list) -> list:
    return [[str(i + 1), short_claim(f), short_paper(f),
             textwrap.shorten(f.margin.split(":")[0].split(" (")[0], SHORT_MARGIN,
                              placeholder=" …"),
             short_ours(f), f.verdict] for i, f in enumerate(findings)]


def evidence_blocks(i: int, f) -> tuple:
    """A ``details`` block: the full claim, the paper's value, the numbers per case."""
    inner = [("p", f"Claim: {' '.join(f.claim.split())}"), ("p", f"Paper: {f.paper}")]
    if f.summary:
        inner.append(("p", f"This run: {f.summary}"))
    if f.evidence:
        header, rows = f.evidence
        inner.append(("table", list(header), [list(r) for r in rows]))
        # the same numbers in words, with what the table cannot say (why a case is not
        # resolved, the pooled estimate, the fits)
        inner.append(("list", list(f.ours)))
    elif f.ours:
        inner.append(("table", ["case group", "this run", "verdict"], ours_rows(f)))
    if f.protocol:
        inner.append(("p", f"Protocol: {f.protocol}"))
    return ("details", f"{i + 1}. {MARKS[f.verdict]} {f.verdict}: {short_claim(f)}", inner)


def start_and_seeding(cases: list) -> str:
    """The cases' initial state and seeding (doc/model.md 1), e.g. "lattice start, seeds per
    case (each case its own initial state)"; a summary without the keys is the lattice
    with shared seeds."""
    starts = sorted({start_of(c.summary) for c in cases})
    seedings = sorted({str(c.summary.get("seeding") or "shared") for c in cases})
    text = {"per_case": "seeds per case (each case its own initial state)",
            "shared": "seeds shared (seed k: one initial state at every C_E, C_I)"}
    return (f"{' and '.join(starts)} start, "
            f"{' and '.join(text.get(s, s) for s in seedings)}")


def headline(report: AnalysedRun) -> str:
    """The title line: scene, preset and protocol, cases, the findings counts."""
    cases, groups = report.cases, report.groups
    counts = report.counts()
    plumbing = plumbing_check(groups)
    scenes = sorted({str(c.summary.get("scene")) for c in cases})
    presets = sorted({str(c.summary.get("preset")) for c in cases})
    durations = sorted({float(c.summary["duration"]) for c in cases})
    seeds = sorted({g.n_seeds for g in groups})
    failed = f", {len(report.failed)} failed" if report.failed else ""
    protocols = sorted({str(c.summary.get("protocol", "none")) for c in cases})
    return (f"Scene {', '.join(scenes)}, preset {', '.join(presets)}, protocol "
            f"{', '.join(protocols)}: {len(cases)} cases"
            f"{failed} in {len(groups)} (C_E, C_I) groups, {', '.join(map(str, seeds))} "
            f"seed(s) each, {', '.join(f'{d:g}' for d in durations)} time units, "
            f"{start_and_seeding(cases)}. "
            + (f"This run is a {plumbing}. " if plumbing else "") + "Findings: "
            f"{MARKS[REPRODUCED]} {counts[REPRODUCED]} reproduced, {MARKS[NOT_REPRODUCED]} "
            f"{counts[NOT_REPRODUCED]} not reproduced, {MARKS[NOT_RESOLVED]} "
            f"{counts[NOT_RESOLVED]} not resolved, {MARKS[NOT_APPLICABLE]} "
            f"{counts[NOT_APPLICABLE]} not applicable (each claim against its margin, 95% "
            "family-wise intervals; not applicable: the run cannot answer it).")


def first_screen(report: AnalysedRun, out: Path) -> list:
    """Title, and the findings summary beside Figure 2."""
    return [("h", 1, f"Rarefied gas under weak gravity: report on {out.name}"),
            ("p", headline(report)),
            ("columns",
             [("h", 2, "The paper's findings and this run"),
              ("summary", SUMMARY_HEADER, summary_rows(report.findings)),
              ("p", "Each finding's full claim and numbers per case: Evidence, below; how "
                    "each verdict is decided: the last section.")],
             [("figure", out / "fig2_pressure.png", FIGURE_CAPTIONS["fig2_pressure"])])]


def figure_blocks(out: Path, video_paths: list) -> list:
    b: list = [("h", 2, "Figures 3-5" + (" and videos" if video_paths else ""))]
    b += [("figure", out / f"{name}.png", cap) for name, cap in FIGURE_CAPTIONS.items()
          if name != "fig2_pressure"]
    b += [("video", Path(p).relative_to(out),
           f"{Path(p).parent.name}: particles red while in an interacting contact "
           "(v_contacts > 0)")
          for p in video_paths]
    return b


TRANSIENT_HEADER = ["(C_E, C_I)", "seeds", "rate theory", "rate measured", "diff",
                    "1/e time", "collisions at 1/e", "collisions before window",
                    "p_x shared until", "steady window"]


def _iv(x, spec=".3g") -> str:
    if not np.isfinite(x.value):
        return "-"
    if not x.defined:
        return f"{x.value:{spec}}"
    return f"{x.value:{spec}} [{x.lo:{spec}}, {x.hi:{spec}}]"


def transient_blocks(groups: list[Group], out: Path) -> list:
    """The transients of the lattice start: Figures 6 and 7, a table per group, and what
    they say about C_I = 0.1 (analysis.transients)."""
    from analysis.transients import (E_FOLDS, KURTOSIS_MARGIN, MOMENTUM_MARGIN,  # noqa: PLC0415
                             collisions_before_window, group_transient, steady_state)

    rows = []
    for g in groups:
        tr = group_transient(g)
        if tr is None:
            continue
        before, bi = collisions_before_window(g)
        ok, why = steady_state(g)
        settle = ("never (to the end)" if tr.settle == math.inf else "none resolved"
                  if tr.settle == 0 else f"t = {tr.settle:g}")
        rows.append([f"({g.C_E:g}, {g.C_I:g})", tr.n_seeds, f"{tr.rate_theory:.4g}",
                     _iv(tr.rate, ".4g"), f"{100 * tr.rate_rel_diff:+.1f}%"
                     if np.isfinite(tr.rate_rel_diff) else "-",
                     _iv(tr.tau) if g.C_I > 0 else "no decay (C_I = 0)",
                     _iv(tr.tau_collisions), _iv(bi), settle, why])
    b: list = [("h", 2, "Transients of the lattice start")]
    if not rows:
        return b + [("p", "walls.csv has no velocity moments (sum_vx ... sum_vx4): the "
                          "transients are not shown.")]
    low = [r for g, r in zip(groups, rows) if abs(g.C_I - 0.1) < 1e-9]
    b += [
        ("p", "The start is a lattice of uniform density with every velocity component +v0 "
              "or -v0. Under gravity that is not the barometric state, and the gas moves as "
              "a whole, the same way in every seed (the seeds share the lattice): Figure 6 "
              "shows the mean p_x over seeds. Its velocity distribution starts with an excess "
              "kurtosis of -2 and relaxes to a Maxwellian's (about 0; "
              f"{-9 / 401:+.3f} for 400 sampled velocities) only through interacting contacts "
              "(Figure 7). At C_I = 0 neither relaxes: there is no decay to fit."),
        ("p", "Kinetic theory gives the rate of interacting contacts per particle from the "
              "scene's parameters alone: C_I^2 times Enskog's 2 n sigma g(sigma) sqrt(pi kT / "
              "m) (sigma = 2 r, kT = m v0^2), with n = N / (L - 2r)^2 over the square the "
              "centres reach, minus the contact circles cut by the walls (4 sigma / (pi (L - "
              "2r)) of them), and the contact value of the stochastic gas, g = 1 + C_I^4 "
              "(g_Henderson - 1): pairs that do not interact pass through, so each of the "
              "two bonds to a third disc counts with C_I^2 (exact at first order in density "
              "and at C_I = 1). 'rate measured' is 2 x contacts / N per time unit over the "
              "steady window, from fix nve/subcycle's count. Theory leaves out the walls' "
              "adsorption, which lowers the bulk density by about C_I^2 x 0.9%."),
        ("p", "Decay time: the 1/e time of the kurtosis's deficit (K - K_eq) / (K(0) - "
              "K_eq), from a straight line through ln of the deficit between 0.7 and 0.15 of "
              "it, with a jackknife 95% interval over seeds; the relaxation starts late (the "
              "lattice's first contacts are head-on and swap velocities), so no single "
              "exponential fits it from t = 0. In collisions per particle (the measured count "
              "at that time) the decay times collapse if the theory holds. 'p_x shared "
              "until': the end of the last 10-time-unit block whose mean p_x over seeds "
              "excludes 0 at the family-wise 95% level (Bonferroni over the blocks)."),
        ("p", f"Steady window (analysis.transients.steady_state): it starts at least "
              f"{E_FOLDS:g} upper-bound 1/e times after t = 0; the mean kurtosis over it lies "
              f"within +-{KURTOSIS_MARGIN:g} of the relaxed value (a Gram-Charlier density of "
              f"excess kurtosis 0.1 changes R^2 of a Maxwellian fit by 6e-5); and with two "
              f"seeds or more, the mean p_x over each half of it lies within +-"
              f"{MOMENTUM_MARGIN:g} sqrt(N m kT) (one run's own thermal fluctuation of p_x "
              "is sqrt(N m kT)) at the 97.5% level."),
        ("figure", out / "fig6_momentum.png", "Figure 6: mean p_x over seeds with its 95% "
                                               "band, the whole run"),
        ("figure", out / "fig7_relaxation.png", "Figure 7: excess kurtosis of v_x against "
                                                 "time and against collisions per particle; "
                                                 "1/e times against C_I with kinetic "
                                                 "theory's line; contact rates"),
        ("table", TRANSIENT_HEADER, rows),
    ]
    if low:
        b.append(("p", "The paper's 'transition' between C_I = 0.1 and 0.3 is the number of "
                       "interacting collisions per particle before the window: the "
                       "velocity distribution needs about 3 of them for each 1/e of its "
                       "relaxation, at every C_I. At C_I = 0.1 the window starts after "
                       f"{low[0][7]} of them, about one 1/e time, so over the window the "
                       "distribution is still relaxing from the lattice's (Figure 7); at "
                       "C_I = 0.3 about nine times as many have passed (C_I^2), ten 1/e "
                       "times, and the distribution has relaxed before the window."))
    return b


def case_blocks(report: AnalysedRun) -> list:
    cases, groups = report.cases, report.groups
    b: list = [("h", 2, "Cases"), ("table", CASE_HEADER, [case_row(c) for c in cases]),
               ("p", "P_A, P_B: impulse per wall length and time over the steady window. "
                     "P_B mod. EOS: the paper's (N kT + N m g L) / L^2 with kT from the fit "
                     "(kinetic energy at C_I = 0), its virial term left out. "
                     "Kn = l / (C_I^2 L), l = 1 / (4 sqrt(2) r n) (paper's Discussion; "
                     "L / (16 sqrt 2) in its box).")]
    b.append(("h", 2, "Seed ensembles"))
    if max(g.n_seeds for g in groups) < 2:
        b.append(("p", "One seed per (C_E, C_I): the intervals are those of single runs. "
                       "Sweep over seed for Student-t intervals."))
    b.append(("table", GROUP_HEADER, [group_row(g) for g in groups]))
    three_d = [c for c in cases if is_3d_case(c)]
    if three_d:
        b.append(("h", 2, "3D cases: the paper's 3D forms"))
        b.append(("p", "A cube of side L with six walls (A, B = xlo, xhi; C, D = ylo, yhi; "
                       "E, F = zlo, zhi), walls of area L^2, V = L^3. The momentum identity of "
                       "doc/model.md 2 on each axis (I_F - I_E = -(Pz(t) - Pz(0)) along z), "
                       "recomputed here from walls.csv; in steady state P_B - P_A = N m g / L^2; "
                       "the paper's modified equation of state P_B V = N kT + N m g L with kT "
                       "from the v_x fit (kinetic energy at C_I = 0). That form leaves out the "
                       "many-body (virial) term, of relative size C_I^2 B2 n to first order (B2 "
                       "= 2 pi (2r)^3 / 3, the hard-sphere second virial coefficient; n = N / "
                       "V): the ratio is expected above 1 by about that much."))
        b.append(("table", THREE_D_HEADER, [three_d_row(c) for c in three_d]))
    if report.failed:
        b.append(("h", 2, "Failed cases"))
        b.append(("table", ["case", "error"], [[cid, err] for cid, err in report.failed]))
    notes = [f"{c.case_id}: {n}" for c in cases for n in c.notes]
    if notes:
        b.append(("h", 2, "Notes on the input"))
        b.append(("list", notes))
    return b


def rule_blocks(report: AnalysedRun, out: Path) -> list:
    """How each verdict is decided, the uncertainties, and where the numbers come from."""
    versions = sorted({str(c.summary.get("code_version")) for c in report.cases})
    return [
        ("h", 2, "How each verdict is decided"),
        ("p", "The paper shows single 500-time-unit runs without error bars; every number "
              "here carries its 95% interval. Each claim states a margin: the region of "
              "values that counts as the claim, from the paper's precision or the physics "
              "(doc/verdicts.md). Reproduced: the interval lies inside the margin. Not "
              "reproduced: it lies outside. Not resolved: neither. Not applicable: the run "
              "cannot answer the claim: a claim of the paper's scene in another scene, a "
              "claim about the steady state where no case passes the steady-state test, a "
              "claim with no case to judge, and every physics claim of a run too short to "
              "relax (a plumbing check). A finding about m cases puts each case's interval "
              "at the family-wise level 1 - 0.05 / m (Bonferroni), so that the finding as a "
              "whole is right with probability >= 95% and a true claim is not failed by the "
              "one case in twenty that a 95% interval misses. OUT/findings.csv has one row "
              "per finding: id, claim, margin, value, interval, cases, verdict, reason."),
        ("list", [f"{i + 1}. {f.key}: margin {f.margin}; {' '.join(f.rule.split())}"
                  for i, f in enumerate(report.findings)]),
        ("p", "Uncertainties: P_B - P_A of one run deviates from N m g / L by exactly "
              "-[Px(t1) - Px(t0)] / (L T) (the momentum identity), so its standard error "
              "is sqrt(2) std(Px) / (L T) with std(Px) measured in the window; over "
              "several seeds, Student-t 95% intervals of the per-seed values. R^2 of one "
              "run is compared with the R^2 that a perfect Maxwellian gives with the same "
              "number of independent samples (atoms x frames / autocorrelation time of "
              "v_x^2), drawn 200 times ('null 5%' = its 5% quantile)."),
        ("h", 2, "Provenance"),
        ("p", f"Made by `python -m report {out}` from walls.csv, dump.lammpstrj and "
              "summary.json (doc/output_format.md). Code version(s) of the cases: "
              f"{', '.join(versions)}."),
    ]


#: seeds per case the report's R^2 sensitivity section reads again (each dump is read once
#: more; the full study over every seed: python -m studies r2-sensitivity OUT)
R2_SENSITIVITY_SEEDS = 2


def r2_groups(groups: list[Group]) -> list[Group]:
    """The groups with the first :data:`R2_SENSITIVITY_SEEDS` seeds of each case."""
    return [Group(g.C_E, g.C_I, g.cases[:R2_SENSITIVITY_SEEDS]) for g in groups]


def r2_sensitivity_rows(few: list[Group]) -> list | None:
    """The R^2 sensitivity's rows over :func:`r2_groups` (None: no case at C_I = 0.3 with a
    dump, nothing to compute)."""
    from analysis.r2_sensitivity import section_rows  # noqa: PLC0415

    return section_rows(few)


def r2_blocks(groups: list[Group], rows: list | None = None) -> list:
    """The R^2 sensitivity section (analysis.r2_sensitivity) over the first
    :data:`R2_SENSITIVITY_SEEDS` seeds of each case (``rows``: its
    :func:`r2_sensitivity_rows`, computed here otherwise)."""
    from analysis.r2_sensitivity import r2_section  # noqa: PLC0415

    blocks = r2_section(r2_groups(groups), rows)
    seeds = max((g.n_seeds for g in groups), default=1)
    if seeds > R2_SENSITIVITY_SEEDS:
        blocks.insert(1, ("p", f"Over the first {R2_SENSITIVITY_SEEDS} seeds of each case (of "
                               f"{seeds}); every seed: python -m studies r2-sensitivity OUT."))
    return blocks


def report_blocks(report: AnalysedRun, out: Path, video_paths: list, r2_rows: list | None = None
                  ) -> list:
    """The report as blocks of :mod:`report.document`, in reading order.

    First screen: the title line, the findings summary beside Figure 2; then
    Figures 3-5 and the videos, the evidence of each finding (``details``),
    the case tables, seed ensembles, 3D section, failed cases and notes, and
    at the end the rules of the verdicts and the code versions.
    """
    b = first_screen(report, out)
    b += figure_blocks(out, video_paths)
    b += transient_blocks(report.groups, out)
    from .start_effect import start_blocks  # noqa: PLC0415

    b += start_blocks(report.groups)
    b.append(("h", 2, "Evidence per finding"))
    b += [evidence_blocks(i, f) for i, f in enumerate(report.findings)]
    b += protocol_blocks(report.groups, report.findings)
    b += r2_blocks(report.groups, r2_rows)
    b += case_blocks(report)
    b += rule_blocks(report, out)
    return b
