"""Command line: ``python -m analysis compare OUT_A OUT_B [--csv FILE]``.

Two analysed run folders of the same settings (``python -m report OUT`` first), compared
over seeds by Welch's t-test per quantity; exit status 1 when the family disagrees.
The report itself is ``python -m report OUT``; the studies beyond the paper are
``python -m studies ...``.

Bad input ends with a one-line error naming the field and what is allowed,
exit status 2, no traceback.
"""

from __future__ import annotations

import argparse
import sys

from workflow.cli_base import OneLineParser


def _parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="python -m analysis", lead="analysis: ",
                      description="Compare two analysed run output folders "
                                  "(doc/output_format.md).")
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("compare", help="two analysed OUT folders of the same settings, compared "
                                       "over seeds (Welch's t-test per quantity)")
    c.add_argument("out_a", metavar="OUT_A", help="analysed folder (python -m report OUT)")
    c.add_argument("out_b", metavar="OUT_B", help="analysed folder of the same settings")
    c.add_argument("--csv", metavar="FILE", help="also write the comparison as CSV")
    return p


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
    return _compare(args)


if __name__ == "__main__":
    sys.exit(main())
