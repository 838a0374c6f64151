"""Reading a finished run output folder (doc/output_format.md) and writing results back.

A case folder ``OUT/<case_id>/`` holds ``walls.csv``, ``summary.json``,
``dump.lammpstrj`` when the scene asked for snapshots (the histograms), and
``video.lammpstrj`` when it chose the case for a video (read by
:mod:`report.video`). Nothing here runs LAMMPS.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np

from workflow.files import (  # noqa: F401 (the analysis writes and reads through these)
    OutputFormatError, flatten, read_table, write_json_atomic, write_table_csv,
    write_text_atomic)
from workflow.lammpstrj import DumpFrames, read_dump  # noqa: F401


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
    out = read_table(path)
    missing = [c for c in required_wall_columns(dimension) if c not in out]
    if missing:
        raise OutputFormatError(f"{path}: missing column(s) {', '.join(missing)}")
    if not len(out["time"]):
        raise OutputFormatError(f"{path}: no data rows")
    if not any(h.startswith("I_") for h in out):
        raise OutputFormatError(f"{path}: no wall column I_W (W in {', '.join(walls_of(dimension))})")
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
    """A case's ``dump.lammpstrj``: its frames as arrays, and as an MDAnalysis Universe on request.

    The file is read once, by :func:`read_dump` (:attr:`frames`); the
    analysis (:mod:`analysis.case`) works on those arrays. :attr:`universe`
    opens the same file with MDAnalysis for a user who wants its tools: as
    MDAnalysis 2.11's LAMMPS dump reader does not know the ``ITEM: TIME``
    block of ``dump_modify time yes`` (it fails on the first frame), it reads
    a copy without those blocks from a temporary folder, made on first use.
    Frame times are the written ones (:attr:`times`); without them, ``step * dt``
    (doc/output_format.md).

    Parameters
    ----------
    path : path
        The dump (``dump custom`` with ``id type x y z vx vy vz v_contacts``).
    dt : float
        The case's timestep (time), for frames without a written time.

    Attributes
    ----------
    frames : DumpFrames
        Every frame's columns (float64), atoms sorted by id.
    times : ndarray
        Simulated time of each frame (time).
    steps : ndarray
        LAMMPS timestep of each frame.
    has_written_time : bool
        True when the dump carries ``ITEM: TIME``.
    """

    def __init__(self, path: str | os.PathLike, dt: float):
        self.path = Path(path)
        self.dt = float(dt)
        self._tmpdir = None
        self._universe = None
        self.frames = read_dump(self.path, self.dt)
        self.steps = self.frames.steps
        self.times = self.frames.times
        self.has_written_time = self.frames.has_written_time

    @property
    def universe(self):
        """The dump as an ``MDAnalysis.Universe`` (opened on first use).

        Positions (length) and velocities (length/time) per frame, atoms
        sorted by id, the ``v_contacts`` column in ``ts.data``. MDAnalysis keeps
        positions and velocities as float32, and its positions start at the
        box's lower corner (z + 0.5 in the paper's box).
        """
        if self._universe is None:
            self._universe = self._open_universe()
        return self._universe

    def _open_universe(self):
        import MDAnalysis as mda  # noqa: PLC0415 (heavy; only when asked for)

        read_path = self.path
        if self.has_written_time:
            self._tmpdir = tempfile.mkdtemp(prefix="analysis-dump-")
            read_path = Path(self._tmpdir) / "dump.lammpstrj"
            self._copy_without_time(read_path)
        extra = [c for c in self.frames.columns if c.startswith(("v_", "c_", "f_"))]
        try:
            with warnings.catch_warnings():
                # masses come from summary.json, not from the dump
                warnings.filterwarnings("ignore", message="Guessed all Masses")
                u = mda.Universe(str(read_path), format="LAMMPSDUMP", atom_style="id type x y z",
                                 additional_columns=extra, dt=self.dt)
        except Exception as exc:
            self.close()
            raise OutputFormatError(f"{self.path}: MDAnalysis cannot read it ({exc})") from None
        if u.trajectory.n_frames != len(self.steps):
            u.trajectory.close()
            self.close()
            raise OutputFormatError(
                f"{self.path}: {len(self.steps)} frames found, MDAnalysis reads "
                f"{u.trajectory.n_frames}")
        return u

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
        """Close the MDAnalysis reader, if opened, and remove the temporary copy."""
        if self._universe is not None:
            self._universe.trajectory.close()
            self._universe = None
        if self._tmpdir is not None:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
            self._tmpdir = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
