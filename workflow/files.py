"""The project's file writers, one per format: JSON, text, and CSV tables of flat rows; and the
one reader of its numeric CSV tables (``walls_raw.csv``, ``walls.csv``).

Every writer writes to a temporary name beside the target and renames it, so
a reader never sees half a file (doc/output_format.md). :mod:`workflow` and
:mod:`analysis` both write through these, and read their tables with :func:`read_table`
(:func:`analysis.io.read_walls` adds walls.csv's own rules). A leaf: it imports no other
module of the project.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


class OutputFormatError(ValueError):
    """A file of a run output folder does not follow doc/output_format.md."""


def read_table(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """A CSV with one header line -> column name -> float64 array (empty cells: nan).

    Cells are read as the doubles the text gives (correctly rounded, as Python's
    ``float``); blank lines and lines that begin with ``#`` (fix ave/time's comment line)
    are skipped, names and cells stripped of spaces.

    Raises
    ------
    OutputFormatError
        Missing or empty file, a row with another number of cells, or a cell that is not
        a number (the message names the row and the column).
    """
    path = Path(path)
    if not path.is_file():
        raise OutputFormatError(f"{path}: missing")
    with path.open(newline="") as fh:
        lines = [line for line in fh if not line.startswith("#")]
    try:
        header = [h.strip() for h in next(csv.reader(lines[:1]))]
    except StopIteration:
        raise OutputFormatError(f"{path}: empty file, expected a header line") from None
    data = _read_cells(lines[1:], len(header))
    if data is None:  # not plain numbers: the slow reader says what is wrong, or reads it
        data = _read_cells_checked(path, lines[1:], header)
    return {name: data[:, j] for j, name in enumerate(header)}


def _read_cells(lines: list[str], columns: int):
    """The rows of a table of plain numbers by NumPy's reader (a ``(rows, columns)``
    array), or None if it cannot read them as such (then the checked reader does)."""
    import numpy as np  # noqa: PLC0415 (the case runner writes JSON only: no NumPy there)

    text = "".join(line for line in lines if line.strip("\r\n"))
    if "\r" in text:
        text = text.replace("\r\n", "\n")
    if not text or any(c in text for c in '"_ \t\r'):
        return None
    # empty cells are nan (twice: the second pass takes the ones that shared a comma)
    text = "\n" + text
    for _ in range(2):
        text = text.replace(",,", ",nan,")
    text = text.replace("\n,", "\nnan,").replace(",\n", ",nan\n")
    if text.endswith(","):
        text += "nan"
    try:
        data = np.loadtxt(io.StringIO(text), delimiter=",", comments=None, dtype=float,
                          ndmin=2)
    except ValueError:
        return None
    return data if data.shape[1] == columns else None


def _read_cells_checked(path: Path, lines: list[str], header: list[str]):
    """The rows of a table cell by cell, with Python's ``float``; raises
    :class:`OutputFormatError` naming the first bad row and cell."""
    import numpy as np  # noqa: PLC0415

    rows = [row for row in csv.reader(lines) if row]
    if any(len(r) != len(header) for r in rows):
        raise OutputFormatError(f"{path}: a row has not {len(header)} cells")
    data = np.empty((len(rows), len(header)))
    for i, row in enumerate(rows):
        for j, cell in enumerate(row):
            cell = cell.strip()
            if cell == "":
                data[i, j] = math.nan
                continue
            try:
                data[i, j] = float(cell)
            except ValueError:
                raise OutputFormatError(f"{path}: row {i + 2}, column {header[j]}: {cell!r} "
                                        "is not a number") from None
    return data


def num(x) -> str:
    """A number as LAMMPS and humans read it: the shortest round-trip form, integral floats
    without ``.0``."""
    if isinstance(x, bool):
        raise TypeError(x)
    if isinstance(x, int):
        return str(x)
    if float(x).is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(float(x))


def _json_safe(obj):
    """NumPy scalars and arrays as plain Python; non-finite numbers as None (JSON null)."""
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    # a process that never imported NumPy holds none of its objects
    np = sys.modules.get("numpy")
    if np is None:
        return _finite_or_none(obj)
    if isinstance(obj, np.ndarray):
        return [_json_safe(v) for v in obj.tolist()]
    if isinstance(obj, np.floating):
        return _finite_or_none(float(obj))
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return _finite_or_none(obj)


def _finite_or_none(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj


def _atomic(path: str | os.PathLike, write) -> Path:
    # one writer at a time per file (a sweep holds OUT's lock), so the temporary
    # name can be fixed: <name>.tmp beside the target
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w", newline="") as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        if os.path.isfile(tmp):
            os.unlink(tmp)
        raise
    return path


def write_json_atomic(path: str | os.PathLike, data, indent: int = 1) -> Path:
    """``data`` as JSON (non-finite numbers as null), written atomically."""
    def write(fh):
        json.dump(_json_safe(data), fh, indent=indent, allow_nan=False)
        fh.write("\n")
    return _atomic(path, write)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Text, written atomically."""
    return _atomic(path, lambda fh: fh.write(text))


def flatten(data: dict, prefix: str = "") -> dict:
    """Scalar entries of a nested record, dict keys joined with ``_`` (``pressure_A``, ``mb_r2``).

    List elements that are scalars (``steady_window``) become ``key_0``,
    ``key_1``, ...; ``log_tail`` (many lines of log) is left out.
    """
    flat: dict = {}
    for key, value in data.items():
        if key == "log_tail":
            continue
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, f"{name}_"))
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                if not isinstance(v, (dict, list, tuple)):
                    flat[f"{name}_{i}"] = v
        else:
            flat[name] = value
    return flat


def write_columns_csv(path: str | os.PathLike, columns: dict, integer: Iterable[str] = ()
                      ) -> Path:
    """Equal-length numeric columns as a CSV table (``walls.csv``), written atomically.

    The header is the names in order; a cell is the shortest text that reads back as the
    same double (``repr``), the columns named in ``integer`` as integers, nan as empty.
    """
    import numpy as np  # noqa: PLC0415

    integer = set(integer)
    cells = []
    for name, col in columns.items():
        col = np.asarray(col, dtype=float)
        missing = np.isnan(col)
        if name in integer:
            text = [str(int(x)) for x in np.where(missing, 0.0, col).tolist()]
        else:
            text = list(map(repr, col.tolist()))
        for i in np.flatnonzero(missing).tolist():
            text[i] = ""
        cells.append(text)

    def write(fh):
        fh.write(",".join(columns) + "\n")
        for row in zip(*cells):
            fh.write(",".join(row) + "\n")
    return _atomic(path, write)


def write_table_csv(path: str | os.PathLike, rows: Iterable[dict]) -> Path:
    """Flat rows as CSV, columns in order of first appearance, written atomically.

    Missing cells, None and non-finite numbers are empty; numbers are written by :func:`num`.
    """
    rows = list(rows)
    columns: list[str] = []
    for row in rows:
        for key in row:
            if key not in columns:
                columns.append(key)

    def cell(v):
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            return ""
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return num(v)
        return v

    def write(fh):
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for row in rows:
            w.writerow([cell(row.get(c)) for c in columns])
    return _atomic(path, write)
