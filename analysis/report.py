"""``python -m analysis report OUT``: each case analysed (``analysis.json``), figures, report.

Writes into OUT: each case's ``analysis.json`` (its results; the workflow's
``summary.json`` is only read), ``analysis.csv`` (one row per case), ``fig2_pressure``,
``fig3_velocity``, ``fig4_r2``, ``fig5_delta_p`` (PNG and SVG), videos of the
cases whose scene asked for one (``<case>/video.mp4``), ``report.md`` and
``report.html``.
"""

from __future__ import annotations

import concurrent.futures
import math
import multiprocessing
import os
import re
import textwrap
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import physics

from .case import CaseResult, analyse_case, write_results
from .document import MARKS, to_html, to_markdown
from .ensemble import Group, make_groups
from .findings import NOT_REPRODUCED, NOT_RESOLVED, REPRODUCED, all_findings, r2_interval
from .io import case_folders, read_summary, write_analysis_csv, write_text_atomic
from .maxwell import DEFAULT_BINS
from .power import protocol_blocks
from .stats import bounds_text, ci_text, fmt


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
        c = {REPRODUCED: 0, NOT_REPRODUCED: 0, NOT_RESOLVED: 0}
        for f in self.findings:
            c[f.verdict] += 1
        return c


def wants_video(summary: dict) -> bool:
    """The scene asked for a video (``"video": true`` in summary.json, from outputs.video)."""
    v = summary.get("video")
    if isinstance(v, dict):
        return bool(v.get("enabled", True))
    return bool(v)


def split_completed(folders: list[Path]) -> tuple[list[Path], list[tuple[str, str]]]:
    """The completed case folders, and ``(case_id, error)`` of the others (summary.json)."""
    completed, failed = [], []
    for folder in folders:
        summary = read_summary(folder / "summary.json")
        if summary.get("status") != "completed":
            failed.append((str(summary.get("case_id", folder.name)),
                           str(summary.get("error", f"status {summary.get('status')!r}"))))
            continue
        completed.append(folder)
    return completed, failed


def analyse_all(folders: list[Path], options: dict, jobs: int | None, say) -> list[CaseResult]:
    """:func:`analyse_case` of every folder, ``jobs`` at a time in child processes (None:
    one per core; 1: in this process), in the folders' order."""
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(folders)))
    if jobs == 1:
        out = []
        for folder in folders:
            say(f"analysing {folder.name}")
            out.append(analyse_case(folder, **options))
        return out
    results: dict[Path, CaseResult] = {}
    ctx = multiprocessing.get_context("fork")
    with concurrent.futures.ProcessPoolExecutor(jobs, mp_context=ctx) as pool:
        futures = {pool.submit(analyse_case, folder, **options): folder for folder in folders}
        try:
            for fut in concurrent.futures.as_completed(futures):
                folder = futures[fut]
                results[folder] = fut.result()  # a bad file: its error, here
                say(f"analysed {folder.name} ({len(results)} of {len(folders)})")
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return [results[f] for f in folders]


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

    from .figures import make_figures  # noqa: PLC0415 (matplotlib only when drawing)

    say("drawing figures")
    files += make_figures(groups, out)
    video_paths = []
    for c in cases:
        ask = wants_video(c.summary) if videos is None else videos
        from .video import make_video, video_source  # noqa: PLC0415

        if ask and video_source(c.folder) is not None:
            say(f"video of {c.case_id}")
            video_paths.append(make_video(c.folder, c.summary))
        elif ask:
            c.notes.append("a video was asked for but the case has no video.lammpstrj or "
                           "dump.lammpstrj")
    files += video_paths
    report = AnalysedRun(cases, groups, findings, failed, files)
    blocks = report_blocks(report, out, video_paths)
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

SUMMARY_HEADER = ["#", "claim", "paper", "this run", "verdict"]

#: one line of ``Finding.ours``: "(C_E, C_I) = (a, b): numbers -> verdict"
OURS_LINE = re.compile(r"^(?:(?P<group>[^:]{1,60}?): )?(?P<text>.*?)"
                       r"(?: -> (?P<verdict>reproduced|not reproduced|not resolved))?$",
                       re.DOTALL)

SHORT_CLAIM = 72
SHORT_VALUE = 60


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
    return [[str(i + 1), short_claim(f), short_paper(f), short_ours(f), f.verdict]
            for i, f in enumerate(findings)]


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
    starts = sorted({str(c.summary.get("start") or "lattice") for c in cases})
    seedings = sorted({str(c.summary.get("seeding") or "shared") for c in cases})
    text = {"per_case": "seeds per case (each case its own initial state)",
            "shared": "seeds shared (seed k: one initial state at every C_E, C_I)"}
    return (f"{' and '.join(starts)} start, "
            f"{' and '.join(text.get(s, s) for s in seedings)}")


def headline(report: AnalysedRun) -> str:
    """The title line: scene, preset and protocol, cases, the findings counts."""
    cases, groups = report.cases, report.groups
    counts = report.counts()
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
            f"{start_and_seeding(cases)}. Findings: "
            f"{MARKS[REPRODUCED]} {counts[REPRODUCED]} reproduced, {MARKS[NOT_REPRODUCED]} "
            f"{counts[NOT_REPRODUCED]} not reproduced, {MARKS[NOT_RESOLVED]} "
            f"{counts[NOT_RESOLVED]} not resolved (95% intervals; a claim the data cannot "
            "decide is not resolved).")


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
              "here carries its 95% interval, and a claim the data cannot decide is "
              "'not resolved'. A finding about m cases puts each case's interval at the "
              "family-wise level 1 - 0.05 / m (Bonferroni), so that the finding as a whole "
              "is right with probability >= 95% and a true claim is not failed by the one "
              "case in twenty that a 95% interval misses."),
        ("list", [f"{i + 1}. {f.key}: {' '.join(f.rule.split())}"
                  for i, f in enumerate(report.findings)]),
        ("p", "Uncertainties: P_B - P_A of one run deviates from N m g / L by exactly "
              "-[Px(t1) - Px(t0)] / (L T) (the momentum identity), so its standard error "
              "is sqrt(2) std(Px) / (L T) with std(Px) measured in the window; over "
              "several seeds, Student-t 95% intervals of the per-seed values. R^2 of one "
              "run is compared with the R^2 that a perfect Maxwellian gives with the same "
              "number of independent samples (atoms x frames / autocorrelation time of "
              "v_x^2), drawn 200 times ('null 5%' = its 5% quantile)."),
        ("h", 2, "Provenance"),
        ("p", f"Made by `python -m analysis report {out}` from walls.csv, dump.lammpstrj and "
              "summary.json (doc/output_format.md). Code version(s) of the cases: "
              f"{', '.join(versions)}."),
    ]


#: seeds per case the report's R^2 sensitivity section reads again (each dump is read once
#: more; the full study over every seed: python -m analysis r2-sensitivity OUT)
R2_SENSITIVITY_SEEDS = 2


def r2_blocks(groups: list[Group]) -> list:
    """The R^2 sensitivity section (analysis.r2_sensitivity) over the first
    :data:`R2_SENSITIVITY_SEEDS` seeds of each case."""
    from .r2_sensitivity import r2_section  # noqa: PLC0415

    few = [Group(g.C_E, g.C_I, g.cases[:R2_SENSITIVITY_SEEDS]) for g in groups]
    blocks = r2_section(few)
    seeds = max((g.n_seeds for g in groups), default=1)
    if seeds > R2_SENSITIVITY_SEEDS:
        blocks.insert(1, ("p", f"Over the first {R2_SENSITIVITY_SEEDS} seeds of each case (of "
                               f"{seeds}); every seed: python -m analysis r2-sensitivity OUT."))
    return blocks


def report_blocks(report: AnalysedRun, out: Path, video_paths: list) -> list:
    """The report as blocks of :mod:`analysis.document`, in reading order.

    First screen: the title line, the findings summary beside Figure 2; then
    Figures 3-5 and the videos, the evidence of each finding (``details``),
    the case tables, seed ensembles, 3D section, failed cases and notes, and
    at the end the rules of the verdicts and the code versions.
    """
    b = first_screen(report, out)
    b += figure_blocks(out, video_paths)
    b.append(("h", 2, "Evidence per finding"))
    b += [evidence_blocks(i, f) for i, f in enumerate(report.findings)]
    b += protocol_blocks(report.groups, report.findings)
    b += r2_blocks(report.groups)
    b += case_blocks(report)
    b += rule_blocks(report, out)
    return b
