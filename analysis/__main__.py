"""Command line: ``python -m analysis report OUT [options]``, ``compare``, ``screenshot``.

Bad input ends with a one-line error naming the field and what is allowed,
exit status 2, no traceback.
"""

from __future__ import annotations

import argparse
import sys

from workflow.cli_base import IncreasingPair, OneLineParser, at_least


def _parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="python -m analysis", lead="analysis: ",
                      description="Analyse a finished run output folder (doc/output_format.md).")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("report", help="analyse OUT, write results, figures and report.md/html")
    r.add_argument("out", metavar="OUT", help="folder written by python -m workflow run")
    r.add_argument("--window", nargs=2, type=float, metavar=("T0", "T1"), action=IncreasingPair,
                   rule="need 0 <= T0 < T1",
                   help="time window of the velocity histograms (default: each case's own "
                        "dump window, outputs.dumps.window)")
    r.add_argument("--bins", type=at_least(5, "need at least 5"), default=41,
                   help="bins per velocity histogram (default 41)")
    r.add_argument("--null-draws", type=at_least(0, "need 0 or more"), default=200,
                   help="synthetic Maxwellian histograms for the R^2 band (default 200, 0: none)")
    v = r.add_mutually_exclusive_group()
    v.add_argument("--videos", dest="videos", action="store_true", default=None,
                   help="a video of every case with video.lammpstrj or dump.lammpstrj")
    v.add_argument("--no-videos", dest="videos", action="store_false",
                   help="no videos, even where the scene asks")
    r.add_argument("--jobs", type=at_least(1, "need at least 1"), default=None,
                   help="cases analysed at a time (default: one per core)")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    c = sub.add_parser("compare", help="two analysed OUT folders of the same settings, compared "
                                       "over seeds (Welch's t-test per quantity)")
    c.add_argument("out_a", metavar="OUT_A", help="analysed folder (python -m analysis report)")
    c.add_argument("out_b", metavar="OUT_B", help="analysed folder of the same settings")
    c.add_argument("--csv", metavar="FILE", help="also write the comparison as CSV")
    w = sub.add_parser("power", help="the interval each finding will have under each protocol, "
                                     "from a pilot (doc/protocol.md)")
    src = w.add_mutually_exclusive_group(required=True)
    src.add_argument("--out", metavar="OUT", help="an analysed folder with several seeds per "
                                                   "case: its scatter is the pilot")
    src.add_argument("--pilot", metavar="FILE", help="a pilot CSV (doc/protocol_pilot.csv)")
    w.add_argument("--write-pilot", metavar="FILE", help="with --out: also write its pilot CSV")
    s = sub.add_parser("screenshot", help="the first screen of a report.html, by headless "
                                          "chromium, as PNG")
    s.add_argument("page", metavar="REPORT", help="OUT/report.html")
    s.add_argument("png", metavar="PNG", help="the screenshot to write")
    s.add_argument("--width", type=at_least(200, "need at least 200"), default=1400,
                   help="window width in pixels (default 1400)")
    s.add_argument("--height", type=at_least(200, "need at least 200"), default=1000,
                   help="window height in pixels (default 1000)")
    s = sub.add_parser("r2-sensitivity",
                       help="R^2 of the v_x fit at C_I = 0.3 (0.5, 0.7) under readings of the "
                            "paper's method (doc/r2_sensitivity.md)")
    s.add_argument("out", metavar="OUT",
                   help="folder written by python -m workflow run, with dumps")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    e = sub.add_parser("eos", help="the excess pressure Z - 1 against C_I over one or more OUT "
                                   "folders (doc/eos.md)")
    e.add_argument("outs", metavar="OUT", nargs="+",
                   help="folders written by python -m workflow run")
    e.add_argument("--csv", metavar="FILE", help="also write one row per C_I as CSV")
    e.add_argument("--figure", metavar="FILE", help="also draw Z - 1 against C_I (FILE.png, .svg)")
    return p


def _power(args) -> int:
    from .compare import CompareError  # noqa: PLC0415
    from .power import pilot_of_out, protocols, read_pilot, table, write_pilot  # noqa: PLC0415

    try:
        pilot = pilot_of_out(args.out) if args.out else read_pilot(args.pilot)
    except CompareError as exc:
        print(f"analysis power: {exc}", file=sys.stderr)
        return 2
    except (OSError, KeyError, ValueError) as exc:
        print(f"analysis power: --pilot {args.pilot}: not a pilot CSV ({exc}); allowed the "
              "file --write-pilot writes", file=sys.stderr)
        return 2
    if any(r["seeds"] < 2 for r in pilot):
        print("analysis power: the pilot needs >= 2 seeds in every case (a scatter)",
              file=sys.stderr)
        return 2
    header, rows = table(pilot, protocols())
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    for line in [header, *rows]:
        print("  ".join(str(x).ljust(w) for x, w in zip(line, widths)).rstrip())
    if args.write_pilot:
        if not args.out:
            print("analysis power: --write-pilot needs --out", file=sys.stderr)
            return 2
        write_pilot(pilot, args.write_pilot)
        print(f"pilot: {args.write_pilot}")
    return 0


def _screenshot(args) -> int:
    from .browser import BrowserError, describe, screenshot  # noqa: PLC0415

    try:
        state = screenshot(args.page, args.png, args.width, args.height)
    except BrowserError as exc:
        print(f"analysis screenshot: {exc}", file=sys.stderr)
        return 2
    print(f"screenshot: {args.png}: {describe(state)}")
    return 0


def _read_cases(outs, command: str, quiet: bool = True):
    """The completed cases of OUT folders, analysed without writing; None after a one-line error."""
    from pathlib import Path  # noqa: PLC0415

    for out in map(Path, outs):
        if not out.is_dir():
            what = "does not exist" if not out.exists() else "is not a folder"
            print(f"analysis {command}: OUT '{out}' {what} (give a folder written by python -m "
                  "workflow run)", file=sys.stderr)
            return None
    from .io import OutputFormatError, case_folders  # noqa: PLC0415 (keep --help fast)
    from .report import analyse_all, split_completed  # noqa: PLC0415

    def say(msg):
        if not quiet:
            print(msg, flush=True)

    try:
        completed, _ = split_completed([f for out in outs for f in case_folders(out)])
        return analyse_all(completed, dict(n_null=0, write=False), None, say)
    except OutputFormatError as exc:
        print(f"analysis {command}: {exc}", file=sys.stderr)
        return None


def _eos(args) -> int:
    cases = _read_cases(args.outs, "eos")
    if cases is None:
        return 2
    from .ensemble import make_groups  # noqa: PLC0415
    from .eos import (eos_csv_rows, eos_figure, eos_points,  # noqa: PLC0415
                      judge_excess_pressure, two_d)

    groups = two_d(make_groups(cases, n_null=0))
    if not groups:
        print(f"analysis eos: no completed 2D case in {', '.join(args.outs)}", file=sys.stderr)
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
            from workflow.files import write_table_csv  # noqa: PLC0415

            write_table_csv(args.csv, eos_csv_rows(points))
        if args.figure:
            eos_figure(points, args.figure)
    except OSError as exc:
        print(f"analysis eos: cannot write ({exc.strerror}: {exc.filename})", file=sys.stderr)
        return 2
    return 0


def _r2_sensitivity(args) -> int:
    cases = _read_cases([args.out], "r2-sensitivity", args.quiet)
    if cases is None:
        return 2
    from .ensemble import make_groups  # noqa: PLC0415
    from .r2_sensitivity import mid_groups, write_outputs  # noqa: PLC0415

    groups = make_groups(cases, n_null=0)
    if not mid_groups(groups):
        print(f"analysis r2-sensitivity: OUT '{args.out}' has no completed 2D case at C_I = 0.3, "
              "0.5 or 0.7 with a dump (run the scene with [outputs.dumps])", file=sys.stderr)
        return 2
    files = write_outputs(args.out, groups)
    print(f"r2-sensitivity: {', '.join(str(f) for f in files)}")
    return 0


def _compare(args) -> int:
    from .compare import CompareError, compare, family_agrees, table, write_csv  # noqa: PLC0415

    try:
        rows = compare(args.out_a, args.out_b)
    except CompareError as exc:
        print(f"analysis compare: {exc}", file=sys.stderr)
        return 2
    print(table(rows, args.out_a, args.out_b))
    if args.csv:
        try:
            write_csv(rows, args.csv)
        except OSError as exc:
            print(f"analysis compare: --csv {args.csv}: cannot write ({exc.strerror})",
                  file=sys.stderr)
            return 2
    return 0 if family_agrees(rows) else 1


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "compare":
        return _compare(args)
    if args.command == "power":
        return _power(args)
    if args.command == "screenshot":
        return _screenshot(args)
    if args.command == "r2-sensitivity":
        return _r2_sensitivity(args)
    if args.command == "eos":
        return _eos(args)
    from pathlib import Path  # noqa: PLC0415

    out = Path(args.out)
    # checked before the heavy imports (MDAnalysis, matplotlib) so that a
    # mistyped path fails at once
    if not out.is_dir():
        what = "does not exist" if not out.exists() else "is not a folder"
        print(f"analysis report: OUT '{out}' {what} (give a folder written by python -m "
              "workflow run)", file=sys.stderr)
        return 2
    from .io import OutputFormatError  # noqa: PLC0415 (keep --help fast)
    from .report import ReportError, make_report  # noqa: PLC0415

    def say(msg):
        # progress on stdout: stderr holds only the one-line error, if any
        if not args.quiet:
            print(msg, flush=True)

    try:
        report = make_report(args.out, window=args.window, bins=args.bins,
                             n_null=args.null_draws, videos=args.videos, progress=say,
                             jobs=args.jobs)
    except (ReportError, OutputFormatError) as exc:
        print(f"analysis report: {exc}", file=sys.stderr)
        return 2
    c = report.counts()
    print(f"report: {args.out}/report.md ({len(report.cases)} cases; findings "
          f"{c['reproduced']} reproduced, {c['not reproduced']} not reproduced, "
          f"{c['not resolved']} not resolved, {c['not applicable']} not applicable)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
