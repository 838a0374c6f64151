"""Command line: ``python -m report OUT [options]``: the report on a finished run.

Analyses every completed case of OUT (``analysis.json`` beside its ``summary.json``),
writes ``OUT/analysis.csv``, ``OUT/findings.csv``, the figures, the videos asked for,
``report.md`` and ``report.html``. ``python -m report.browser REPORT PNG`` screenshots the
HTML report in headless Chromium.

Bad input ends with a one-line error naming the field and what is allowed,
exit status 2, no traceback.
"""

from __future__ import annotations

import argparse
import sys

from workflow.cli_base import IncreasingPair, OneLineParser, at_least


def _parser() -> argparse.ArgumentParser:
    r = OneLineParser(prog="python -m report", lead="report: ",
                      description="Analyse a finished run output folder (doc/output_format.md) "
                                  "and write its report.")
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
    return r


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from pathlib import Path  # noqa: PLC0415

    from analysis.out import out_problem  # noqa: PLC0415

    # checked before the heavy imports (SciPy, matplotlib) so that a mistyped path fails at once
    what = out_problem(Path(args.out))
    if what:
        print(f"report: OUT '{args.out}' {what} (give a folder written by python -m "
              "workflow run)", file=sys.stderr)
        return 2
    from analysis.io import OutputFormatError  # noqa: PLC0415 (keep --help fast)

    from .build import ReportError, make_report  # noqa: PLC0415

    def say(msg):
        # progress on stdout: stderr holds only the one-line error, if any
        if not args.quiet:
            print(msg, flush=True)

    try:
        report = make_report(args.out, window=args.window, bins=args.bins,
                             n_null=args.null_draws, videos=args.videos, progress=say,
                             jobs=args.jobs)
    except (ReportError, OutputFormatError) as exc:
        print(f"report: {exc}", file=sys.stderr)
        return 2
    c = report.counts()
    print(f"report: {args.out}/report.md ({len(report.cases)} cases; findings "
          f"{c['reproduced']} reproduced, {c['not reproduced']} not reproduced, "
          f"{c['not resolved']} not resolved, {c['not applicable']} not applicable)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
