"""Reading a finished run output folder (doc/output_format.md) and writing results back.

A case folder ``OUT/<case_id>/`` holds ``walls.csv``, ``summary.json``,
``dump.lammpstrj`` when the scene asked for snapshots (the histograms), and
``video.lammpstrj`` when it chose the case for a video (read by
:mod:`analysis.video`). Nothing here runs LAMMPS.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import tempfile
import warnings
from pathlib import Path

from workflow.files import (  # noqa: F401 (the analysis writes through these)
    flatten, write_json_atomic, write_table_csv, write_text_atomic)

import numpy as np


class OutputFormatError(ValueError):
    """A file of a run output folder does not follow doc/output_format.md."""


#: walls in the paper's names, in the order of the contract's columns
WALLS_2D = ("A", "B", "C", "D")
WALLS_3D = ("A", "B", "C", "D", "E", "F")


def walls_of(dimension: int) -> tuple[str, ...]:
    """Wall names of a 2D or 3D box."""
    return WALLS_2D if int(dimension) == 2 else WALLS_3D


def required_wall_columns(dimension: int = 2) -> list[str]:
    """Columns of ``walls.csv`` the analysis needs whatever the walled faces.

    A face without a wall (periodic) has no ``I_W`` column; walls A and B are
    needed for P_B - P_A only.
    """
    cols = ["step", "time", "px", "py"] + (["pz"] if int(dimension) == 3 else [])
    return cols + ["ke", "pe", "etotal"]


def walls_in(table: dict, dimension: int = 2) -> tuple[str, ...]:
    """Walls of a ``walls.csv`` table: those with ``I_W`` and ``hits_W`` columns, in order."""
    return tuple(w for w in walls_of(dimension) if f"I_{w}" in table and f"hits_{w}" in table)


def read_walls(path: str | os.PathLike, dimension: int = 2) -> dict[str, np.ndarray]:
    """Read ``walls.csv`` into float arrays, one per column.

    Parameters
    ----------
    path : path
        The file.
    dimension : int
        2 or 3 (which wall and momentum columns must be there).

    Returns
    -------
    dict of str to ndarray
        Column name -> values (float64; empty cells, such as ``Pwin_W`` at
        t = 0, become nan). Units as in doc/output_format.md.

    Raises
    ------
    OutputFormatError
        Missing file, missing column, non-numeric cell, no rows, or time
        not increasing.
    """
    path = Path(path)
    if not path.is_file():
        raise OutputFormatError(f"{path}: missing (walls.csv of the case)")
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise OutputFormatError(f"{path}: empty file, expected a header line") from None
        rows = [row for row in reader if row]
    missing = [c for c in required_wall_columns(dimension) if c not in header]
    if missing:
        raise OutputFormatError(f"{path}: missing column(s) {', '.join(missing)}")
    if not rows:
        raise OutputFormatError(f"{path}: no data rows")
    if not any(h.startswith("I_") for h in header):
        raise OutputFormatError(f"{path}: no wall column I_W (W in {', '.join(walls_of(dimension))})")
    if any(len(r) != len(header) for r in rows):
        raise OutputFormatError(f"{path}: a row has not {len(header)} cells")
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        vals = np.empty(len(rows))
        for i, row in enumerate(rows):
            cell = row[j].strip() if j < len(row) else ""
            if cell == "":
                vals[i] = math.nan
                continue
            try:
                vals[i] = float(cell)
            except ValueError:
                raise OutputFormatError(
                    f"{path}: row {i + 2}, column {name}: {cell!r} is not a number") from None
        out[name] = vals
    t = out["time"]
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise OutputFormatError(f"{path}: column time must be finite and increasing")
    return out


def read_summary(path: str | os.PathLike) -> dict:
    """Read a case's ``summary.json`` (a dict); OutputFormatError if unreadable."""
    path = Path(path)
    try:
        with path.open() as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise OutputFormatError(f"{path}: missing") from None
    except json.JSONDecodeError as exc:
        raise OutputFormatError(f"{path}: not valid JSON ({exc.msg}, line {exc.lineno})") from None
    if not isinstance(data, dict):
        raise OutputFormatError(f"{path}: expected a JSON object")
    return data


def case_folders(out: str | os.PathLike) -> list[Path]:
    """Case folders of ``out``: its subfolders holding a ``summary.json``, sorted by name.

    Hidden folders (``.name``, e.g. a workflow's scratch space) are not cases.
    """
    out = Path(out)
    return sorted(p for p in out.iterdir() if p.is_dir() and not p.name.startswith(".")
                  and (p / "summary.json").is_file())


def write_analysis_csv(out: str | os.PathLike, rows: list[dict]) -> Path:
    """``OUT/analysis.csv``: one row per analysed case, ``case_id`` then its analysis results
    flattened (the workflow's record is ``OUT/summary.csv``)."""
    rows = sorted(({"case_id": r.get("case_id"), **flatten({k: v for k, v in r.items()
                                                            if k != "case_id"})}
                   for r in rows), key=lambda r: str(r.get("case_id")))
    return write_table_csv(Path(out) / "analysis.csv", rows)


class CaseDump:
    """A case's ``dump.lammpstrj`` opened with MDAnalysis, frame times in simulated time.

    MDAnalysis 2.11's LAMMPS dump reader does not know the ``ITEM: TIME``
    block that ``dump_modify time yes`` adds (it fails on the first frame),
    so a copy without those blocks is read from a temporary folder; the
    times written in the frames are kept in :attr:`times`. Without them the
    time is ``step * dt`` (doc/output_format.md).

    Parameters
    ----------
    path : path
        The dump (``dump custom`` with ``id type x y z vx vy vz v_contacts``).
    dt : float
        The case's timestep (time), for frames without a written time.

    Attributes
    ----------
    universe : MDAnalysis.Universe
        Positions (length) and velocities (length/time) per frame, atoms
        sorted by id. MDAnalysis keeps them as float32.
    times : ndarray
        Simulated time of each frame (time).
    steps : ndarray
        LAMMPS timestep of each frame.
    has_written_time : bool
        True when the dump carries ``ITEM: TIME``.
    """

    def __init__(self, path: str | os.PathLike, dt: float):
        import MDAnalysis as mda  # noqa: PLC0415 (heavy; only when a dump is read)

        self.path = Path(path)
        if not self.path.is_file():
            raise OutputFormatError(f"{self.path}: missing (dump of the case)")
        self._tmpdir = None
        times, steps, needs_copy = self._scan()
        read_path = self.path
        if needs_copy:
            self._tmpdir = tempfile.mkdtemp(prefix="analysis-dump-")
            read_path = Path(self._tmpdir) / "dump.lammpstrj"
            self._copy_without_time(read_path)
        self.steps = np.asarray(steps, dtype=np.int64)
        self.has_written_time = needs_copy
        if needs_copy:
            self.times = np.asarray(times, dtype=float)
        else:
            self.times = self.steps * float(dt)
        try:
            with warnings.catch_warnings():
                # masses come from summary.json, not from the dump
                warnings.filterwarnings("ignore", message="Guessed all Masses")
                self.universe = mda.Universe(str(read_path), format="LAMMPSDUMP",
                                             atom_style="id type x y z",
                                             additional_columns=["v_contacts"], dt=float(dt))
        except Exception as exc:
            self.close()
            raise OutputFormatError(f"{self.path}: MDAnalysis cannot read it ({exc})") from None
        if self.universe.trajectory.n_frames != len(self.steps):
            self.close()
            raise OutputFormatError(
                f"{self.path}: {len(self.steps)} frames found, MDAnalysis reads "
                f"{self.universe.trajectory.n_frames}")

    def _scan(self):
        times, steps = [], []
        saw_time = False
        with self.path.open() as fh:
            for line in fh:
                if line.rstrip() == "ITEM: TIME":
                    saw_time = True
                    times.append(float(next(fh)))
                elif line.startswith("ITEM: TIMESTEP"):
                    steps.append(int(next(fh)))
        if not steps:
            raise OutputFormatError(f"{self.path}: no ITEM: TIMESTEP, not a LAMMPS dump")
        if saw_time and len(times) != len(steps):
            raise OutputFormatError(f"{self.path}: ITEM: TIME in some frames only")
        return times, steps, saw_time

    def _copy_without_time(self, dest: Path) -> None:
        with self.path.open() as src, dest.open("w") as dst:
            for line in src:
                if line.rstrip() == "ITEM: TIME":
                    next(src)
                    continue
                dst.write(line)

    def frames_in_window(self, t_start: float, t_end: float) -> np.ndarray:
        """Indices of the frames with ``t_start <= time <= t_end`` (times in time units)."""
        eps = 1e-9 * max(1.0, abs(t_end))
        return np.flatnonzero((self.times >= t_start - eps) & (self.times <= t_end + eps))

    def close(self) -> None:
        """Close the reader and remove the temporary copy."""
        u = getattr(self, "universe", None)
        if u is not None:
            u.trajectory.close()
        if self._tmpdir is not None:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
            self._tmpdir = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
