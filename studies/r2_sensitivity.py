"""``python -m studies r2-sensitivity OUT``: R^2 of the v_x fit at C_I = 0.3 (0.5, 0.7) under
readings of the paper's method, over every seed of OUT (doc/r2_sensitivity.md).

The computation is :mod:`analysis.r2_sensitivity`'s (the report shows the same section
over its first seeds); this writes ``OUT/r2_sensitivity.csv`` and ``OUT/r2_sensitivity.md``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from analysis.ensemble import Group, make_groups
from analysis.io import OutputFormatError
from analysis.out import read_cases
from analysis.r2_sensitivity import csv_rows, mid_groups, r2_section, sensitivity
from report.document import to_markdown
from workflow.files import write_table_csv, write_text_atomic


def write_outputs(out: Path, groups: list[Group]) -> list[Path]:
    """``OUT/r2_sensitivity.csv`` and ``OUT/r2_sensitivity.md`` for the groups of a run."""
    sel = mid_groups(groups)
    rows = sensitivity(sel) if sel else []
    out = Path(out)
    files = [write_table_csv(out / "r2_sensitivity.csv", csv_rows(rows))]
    files.append(write_text_atomic(out / "r2_sensitivity.md",
                                   to_markdown(r2_section(groups, rows), out)))
    return files


def main(args) -> int:
    """``python -m studies r2-sensitivity OUT [--quiet]``."""
    say = None if args.quiet else (lambda msg: print(msg, flush=True))
    try:
        cases = read_cases([args.out], say)
    except OutputFormatError as exc:
        print(f"studies r2-sensitivity: {exc}", file=sys.stderr)
        return 2
    groups = make_groups(cases, n_null=0)
    if not mid_groups(groups):
        print(f"studies r2-sensitivity: OUT '{args.out}' has no completed 2D case at C_I = "
              "0.3, 0.5 or 0.7 with a dump (run the scene with [outputs.dumps])",
              file=sys.stderr)
        return 2
    files = write_outputs(args.out, groups)
    print(f"r2-sensitivity: {', '.join(str(f) for f in files)}")
    return 0
