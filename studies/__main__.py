"""``python -m studies accuracy|bench|eos|r2-sensitivity|power``: the studies on top of the
workflow, the analysis and the report.

::

    python -m studies accuracy [SCENE] [--out DIR] [--quick | --full] [--subcycle-only] [--plan]
    python -m studies bench [--presets | --scaling] ...   (python -m studies bench --help)
    python -m studies eos OUT [OUT ...] [--csv FILE] [--figure FILE]
    python -m studies r2-sensitivity OUT [--quiet]
    python -m studies power (--out OUT | --pilot FILE) [--write-pilot FILE]

Bad input is one line on stderr and exit status 2, as in ``python -m workflow``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from workflow.cli_base import OneLineParser, at_least
from workflow.schema import SceneError


def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="studies", hint=" (see python -m studies --help)",
                           description="The studies beyond the paper's findings: what accuracy "
                                       "and speed cost (doc/accuracy.md), the equation of state "
                                       "(doc/eos.md), R^2's sensitivity to the method "
                                       "(doc/r2_sensitivity.md), the protocols' power "
                                       "(doc/protocol.md).")
    sub = parser.add_subparsers(dest="command", required=True)
    bench = sub.add_parser("bench", add_help=False,
                           help="steps/s of our styles against LAMMPS's own "
                                "(python -m studies bench --help)")
    bench.add_argument("bench_args", nargs=argparse.REMAINDER)
    acc = sub.add_parser("accuracy", help="what accuracy costs in time: dt x stiffness x "
                         "adaptive against the paper's setting (doc/accuracy.md)")
    acc.add_argument("scene", type=Path, nargs="?", default=None,
                     help="a scene whose cases to study (default: scenes/paper.toml at "
                     "C_E = 0.05, C_I = 0, 0.1, 0.7)")
    acc.add_argument("--out", type=Path, default=Path("OUT-accuracy"),
                     help="output folder (OUT-accuracy)")
    size = acc.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="a minute or two: a test")
    size.add_argument("--full", action="store_true",
                      help="every setting at the paper's 500 time units (hours)")
    acc.add_argument("--jobs", type=at_least(1), default=None,
                     help="cases at a time (default: cores)")
    acc.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                     help="as for python -m workflow run (the study sets dt, duration, seed "
                     "and the stiffness)")
    acc.add_argument("--subcycle-only", action="store_true",
                     help="only the reference and the fix nve/subcycle settings (their rows "
                     "in a shorter study; the cached runs of a whole study are reused)")
    acc.add_argument("--plan", action="store_true", help="say what would run, run nothing")
    acc.add_argument("--no-bars", action="store_true", help="one line per case, no bars")
    e = sub.add_parser("eos", help="the excess pressure Z - 1 against C_I over one or more OUT "
                                   "folders (doc/eos.md)")
    e.add_argument("outs", metavar="OUT", nargs="+",
                   help="folders written by python -m workflow run")
    e.add_argument("--csv", metavar="FILE", help="also write one row per C_I as CSV")
    e.add_argument("--figure", metavar="FILE", help="also draw Z - 1 against C_I (FILE.png, .svg)")
    s = sub.add_parser("r2-sensitivity",
                       help="R^2 of the v_x fit at C_I = 0.3 (0.5, 0.7) under readings of the "
                            "paper's method (doc/r2_sensitivity.md)")
    s.add_argument("out", metavar="OUT",
                   help="folder written by python -m workflow run, with dumps")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    w = sub.add_parser("power", help="the interval each finding will have under each protocol, "
                                     "from a pilot (doc/protocol.md)")
    src = w.add_mutually_exclusive_group(required=True)
    src.add_argument("--out", metavar="OUT", help="an analysed folder with several seeds per "
                                                   "case: its scatter is the pilot")
    src.add_argument("--pilot", metavar="FILE", help="a pilot CSV (analysis/protocol_pilot.csv)")
    w.add_argument("--write-pilot", metavar="FILE", help="with --out: also write its pilot CSV")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["bench"]:  # its own options, which argparse would not pass on
        from .bench import main as bench_main

        return bench_main(argv[1:])
    try:
        args = _parser().parse_args(argv)
        if args.command == "eos":
            from .eos import main as eos_main

            return eos_main(args)
        if args.command == "r2-sensitivity":
            from .r2_sensitivity import main as r2_main

            return r2_main(args)
        if args.command == "power":
            from .power import main as power_main

            return power_main(args)
        from .accuracy import main as accuracy_main

        return accuracy_main(args)
    except SceneError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
