"""Every number of two case folders' outputs compared: equal, or the first that differs.

    python tools/compare_case_outputs.py CASE_A CASE_B

walls_raw.csv and walls.csv (each cell as a double; lines that begin with # skipped; the
headers equal), dump.lammpstrj (every token of every line: a number as a double, any other
word as text), summary.json and analysis.json (every value, nested; code_version,
cache_key, wall_seconds, steps_per_second left out). Exit 0 and one line per file when all
are equal; exit 1 naming the first difference; exit 2 for a missing folder.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

#: what differs from run to run or with the code's hash, not with the numbers
IGNORED = {"code_version", "cache_key", "wall_seconds", "steps_per_second"}


class Differ(Exception):
    pass


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float)
                      and math.isnan(a) and math.isnan(b))


def _table(path: Path):
    lines = [ln for ln in path.read_text().splitlines() if ln and not ln.startswith("#")]
    return lines[0], [[float(x) if x else math.nan for x in ln.split(",")] for ln in lines[1:]]


def compare_tables(a: Path, b: Path) -> int:
    (head_a, rows_a), (head_b, rows_b) = _table(a), _table(b)
    if head_a != head_b:
        raise Differ(f"{a.name}: other columns: {head_a} / {head_b}")
    if len(rows_a) != len(rows_b):
        raise Differ(f"{a.name}: {len(rows_a)} / {len(rows_b)} rows")
    names = head_a.split(",")
    count = 0
    for i, (x, y) in enumerate(zip(rows_a, rows_b)):
        for j, (u, v) in enumerate(zip(x, y)):
            if not _same(u, v):
                raise Differ(f"{a.name}: row {i + 1}, column {names[j]}: {u!r} / {v!r}")
            count += 1
    return count


def compare_dumps(a: Path, b: Path) -> int:
    lines_a, lines_b = a.read_text().split("\n"), b.read_text().split("\n")
    if len(lines_a) != len(lines_b):
        raise Differ(f"{a.name}: {len(lines_a)} / {len(lines_b)} lines")
    count = 0
    for i, (x, y) in enumerate(zip(lines_a, lines_b)):
        words_a, words_b = x.split(), y.split()
        if len(words_a) != len(words_b):
            raise Differ(f"{a.name}: line {i + 1}: {x!r} / {y!r}")
        for u, v in zip(words_a, words_b):
            try:
                same, count = float(u) == float(v), count + 1
            except ValueError:
                same = u == v
            if not same:
                raise Differ(f"{a.name}: line {i + 1}: {u} / {v}")
    return count


def compare_values(x, y, where: str = "") -> int:
    if isinstance(x, dict) and isinstance(y, dict):
        keys = set(x) - IGNORED
        if keys != set(y) - IGNORED:
            raise Differ(f"{where or 'top'}: other keys {sorted(keys ^ (set(y) - IGNORED))}")
        return sum(compare_values(x[k], y[k], f"{where}.{k}") for k in sorted(keys))
    if isinstance(x, list) and isinstance(y, list):
        if len(x) != len(y):
            raise Differ(f"{where}: {len(x)} / {len(y)} items")
        return sum(compare_values(u, v, f"{where}[{i}]") for i, (u, v) in enumerate(zip(x, y)))
    if isinstance(x, float) or isinstance(y, float):
        if not (isinstance(x, (int, float)) and isinstance(y, (int, float))
                and _same(float(x), float(y))):
            raise Differ(f"{where}: {x!r} / {y!r}")
        return 1
    if x != y:
        raise Differ(f"{where}: {x!r} / {y!r}")
    return 1


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python tools/compare_case_outputs.py CASE_A CASE_B", file=sys.stderr)
        return 2
    a, b = Path(argv[0]), Path(argv[1])
    for folder in (a, b):
        if not folder.is_dir():
            print(f"error: {folder} is no case folder", file=sys.stderr)
            return 2
    try:
        for name in ("walls_raw.csv", "walls.csv", "dump.lammpstrj", "summary.json",
                     "analysis.json"):
            if not (a / name).exists() and not (b / name).exists():
                continue
            if not (a / name).exists() or not (b / name).exists():
                raise Differ(f"{name}: in only one of the folders")
            if name.endswith(".csv"):
                n = compare_tables(a / name, b / name)
            elif name.endswith(".lammpstrj"):
                n = compare_dumps(a / name, b / name)
            else:
                n = compare_values(json.loads((a / name).read_text()),
                                   json.loads((b / name).read_text()))
            print(f"{name}: {n:,} numbers and values equal")
    except Differ as diff:
        print(f"differ: {diff}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
