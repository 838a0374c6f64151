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


class DumpFrames:
    """Every frame of a LAMMPS text dump, read at once into arrays (atoms sorted by id).

    Made by :func:`read_dump`. Values are the doubles the text gives (float64);
    :meth:`velocities` also gives them as MDAnalysis holds them (float32).

    Attributes
    ----------
    path : Path
        The dump.
    columns : tuple of str
        Names of the ``ITEM: ATOMS`` columns, in order (``id type x y z vx vy vz v_contacts``).
    values : ndarray, shape (frames, atoms, columns)
        The atom lines, float64, each frame's atoms sorted by id.
    steps : ndarray of int64
        LAMMPS timestep of each frame.
    times : ndarray
        Simulated time of each frame (time): the written ``ITEM: TIME``, or ``step * dt``.
    has_written_time : bool
        True when the frames carry ``ITEM: TIME``.
    box : ndarray, shape (frames, 3, 2)
        Box bounds ``[[xlo, xhi], [ylo, yhi], [zlo, zhi]]`` of each frame (length).
    """

    def __init__(self, path, columns, values, steps, times, has_written_time, box):
        self.path = Path(path)
        self.columns = tuple(columns)
        self.values = values
        self.steps = steps
        self.times = times
        self.has_written_time = bool(has_written_time)
        self.box = box

    @property
    def n_frames(self) -> int:
        return self.values.shape[0]

    @property
    def n_atoms(self) -> int:
        return self.values.shape[1]

    def column(self, name: str) -> np.ndarray:
        """Values of one column, shape (frames, atoms) (float64; a view)."""
        try:
            return self.values[:, :, self.columns.index(name)]
        except ValueError:
            raise OutputFormatError(f"{self.path}: no column {name} (columns: "
                                    f"{' '.join(self.columns)})") from None

    def velocities(self, dimension: int = 3) -> np.ndarray:
        """``vx vy (vz)`` of every frame, shape (frames, atoms, dimension), float32.

        float32 as MDAnalysis keeps them (LAMMPS's doubles rounded to float32),
        so that an analysis gives the same numbers from either reader.
        """
        names = ("vx", "vy", "vz")[: int(dimension)]
        return np.stack([self.column(c) for c in names], axis=2).astype(np.float32)


#: the labels of a frame's header lines, in order, after the optional ``ITEM: TIME`` pair
_HEADER = ("ITEM: TIMESTEP", None, "ITEM: NUMBER OF ATOMS", None, "ITEM: BOX BOUNDS",
           None, None, None, "ITEM: ATOMS")


def read_dump(path: str | os.PathLike, dt: float | None = None) -> DumpFrames:
    """Read a LAMMPS text dump (``dump custom``) at once.

    The format of doc/output_format.md: frames of ``ITEM: TIME`` (optional, in
    every frame or none), ``ITEM: TIMESTEP``, ``ITEM: NUMBER OF ATOMS``,
    ``ITEM: BOX BOUNDS`` (orthogonal) and ``ITEM: ATOMS`` with one line per atom,
    the same number of atoms and the same columns in every frame, an ``id``
    column. As the number of atoms is fixed, every frame has the same number of
    lines; the file is split at those and its atom lines are parsed by numpy in
    one call, exactly as Python's ``float`` reads them.

    Parameters
    ----------
    path : path
        The dump.
    dt : float, optional
        Timestep (time), for the times of frames without ``ITEM: TIME``.

    Returns
    -------
    DumpFrames

    Raises
    ------
    OutputFormatError
        Missing or empty file, a header line not where the format has it, a
        frame with another number of atoms or other columns, a line cut short
        or not a number, duplicate ids, the file not ending with a whole line,
        or a dump without ``ITEM: TIME`` and no ``dt``.
    """
    path = Path(path)
    if not path.is_file():
        raise OutputFormatError(f"{path}: missing (dump of the case)")
    data = path.read_bytes()
    if not data:
        raise OutputFormatError(f"{path}: empty file, not a LAMMPS dump")
    if not data.endswith(b"\n"):
        raise OutputFormatError(f"{path}: cut short, the last line has no end of line")
    lines = data.split(b"\n")
    lines.pop()  # after the last end of line
    timed = lines[0] == b"ITEM: TIME"
    labels = (("ITEM: TIME", None) if timed else ()) + _HEADER
    head = len(labels)

    def bad(line_no: int, what: str):
        frame = line_no // frame_len if frame_len else 0
        return OutputFormatError(f"{path}: line {line_no + 1} (frame {frame + 1}): {what}")

    frame_len = 0
    if lines[0] not in (b"ITEM: TIME", b"ITEM: TIMESTEP"):
        raise OutputFormatError(f"{path}: does not begin with 'ITEM: TIME' or "
                                "'ITEM: TIMESTEP', not a LAMMPS dump")
    if len(lines) < head:
        raise OutputFormatError(f"{path}: cut short in the header of frame 1 "
                                f"({len(lines)} lines, a header has {head})")
    for j, label in enumerate(labels):
        if label is not None and not lines[j].startswith(label.encode()):
            raise bad(j, f"expected {label!r}, found "
                         f"{lines[j][:60].decode(errors='replace')!r}")
    try:
        n_atoms = int(lines[head - 6])
    except ValueError:
        raise bad(head - 6, f"number of atoms {lines[head - 6].decode(errors='replace')!r} "
                            "is not an integer") from None
    if n_atoms <= 0:
        raise bad(head - 6, f"number of atoms {n_atoms}, expected at least 1")
    frame_len = head + n_atoms
    n_frames, extra = divmod(len(lines), frame_len)
    if extra:
        raise OutputFormatError(
            f"{path}: cut short or a frame of another length: {len(lines)} lines, "
            f"{n_frames} whole frame(s) of {frame_len} lines ({n_atoms} atoms) then {extra}")
    for j, label in enumerate(labels):
        if label is None:
            continue
        found = lines[j::frame_len]
        want = label.encode()
        ok = [x == want for x in found] if label not in ("ITEM: BOX BOUNDS", "ITEM: ATOMS") \
            else [x.startswith(want) for x in found]
        if not all(ok):
            k = ok.index(False)
            raise bad(k * frame_len + j, f"expected {label!r}, found "
                                         f"{found[k][:60].decode(errors='replace')!r}")
    atoms_line = lines[head - 1]
    if any(x != atoms_line for x in lines[head - 1::frame_len]):
        k = [x == atoms_line for x in lines[head - 1::frame_len]].index(False)
        raise bad(k * frame_len + head - 1, "other columns than in frame 1 "
                                            f"({atoms_line.decode(errors='replace')})")
    columns = tuple(atoms_line.decode(errors="replace").split()[2:])
    if "id" not in columns:
        raise bad(head - 1, f"no id column (columns: {' '.join(columns)})")
    if len(set(columns)) != len(columns):
        raise bad(head - 1, f"a column named twice ({' '.join(columns)})")
    box_line = lines[head - 5].split()
    if len(box_line) != 6 and len(box_line) != 3:
        raise bad(head - 5, "a triclinic box (xy xz yz), expected an orthogonal one")

    def numbers(j: int, kind, count: int = 1) -> np.ndarray:
        out = []
        for k, x in enumerate(lines[j::frame_len]):
            parts = x.split()
            try:
                if len(parts) != count:
                    raise ValueError
                out.append([kind(p) for p in parts])
            except ValueError:
                raise bad(k * frame_len + j, f"expected {count} number(s) "
                          f"({kind.__name__}), found {x[:60].decode(errors='replace')!r}") \
                    from None
        return np.array(out, dtype=kind)

    steps = numbers(head - 8, int)[:, 0].astype(np.int64)
    n_per_frame = numbers(head - 6, int)[:, 0]
    if np.any(n_per_frame != n_atoms):
        k = int(np.flatnonzero(n_per_frame != n_atoms)[0])
        raise bad(k * frame_len + head - 6, f"{n_per_frame[k]} atoms, frame 1 has {n_atoms} "
                                            "(the number of atoms must not change)")
    box = np.stack([numbers(head - 4 + a, float, 2) for a in range(3)], axis=1)
    if timed:
        times = numbers(1, float)[:, 0]
    elif dt is None:
        raise OutputFormatError(f"{path}: no ITEM: TIME, and no timestep given for the times")
    else:
        times = steps * float(dt)

    atom_lines = [x for k in range(n_frames)
                  for x in lines[k * frame_len + head:(k + 1) * frame_len]]
    ncol = len(columns)
    try:
        values = np.loadtxt(atom_lines, dtype=np.float64, comments=None, ndmin=2)
        if values.shape != (n_frames * n_atoms, ncol):
            raise ValueError
    except ValueError:
        raise _bad_atom_line(atom_lines, ncol, n_atoms, frame_len, head, bad) from None
    values = values.reshape(n_frames, n_atoms, ncol)
    ids = values[:, :, columns.index("id")]
    if not np.all(np.diff(ids, axis=1) > 0):  # not sorted by id: sort, as MDAnalysis does
        order = np.argsort(ids, axis=1, kind="stable")
        values = np.take_along_axis(values, order[:, :, None], axis=1)
        ids = values[:, :, columns.index("id")]
        dup = np.flatnonzero(np.any(np.diff(ids, axis=1) == 0, axis=1))
        if dup.size:
            raise bad(int(dup[0]) * frame_len + head, "an atom id written twice in the frame")
    if n_frames > 1 and np.any(ids != ids[0]):
        k = int(np.flatnonzero(np.any(ids != ids[0], axis=1))[0])
        raise bad(k * frame_len + head, "other atom ids than in frame 1")
    return DumpFrames(path, columns, values, steps, np.asarray(times, dtype=float), timed, box)


def _bad_atom_line(atom_lines, ncol, n_atoms, frame_len, head, bad) -> OutputFormatError:
    """The error naming the first atom line numpy could not read (its file line and frame)."""
    for i, x in enumerate(atom_lines):
        parts = x.split()
        line_no = (i // n_atoms) * frame_len + head + i % n_atoms
        if len(parts) != ncol:
            return bad(line_no, f"{len(parts)} values on an atom line, expected {ncol}")
        for p in parts:
            try:
                float(p)
            except ValueError:
                return bad(line_no, f"{p.decode(errors='replace')!r} is not a number")
    return bad(head, "atom lines numpy cannot read")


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
