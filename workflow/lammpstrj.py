"""The LAMMPS text dump (lammpstrj) of doc/output_format.md: the one reader of the format.

A leaf of the project (it imports only numpy and :mod:`workflow.files`): :mod:`workflow.results` checks a finished
run's dump with :func:`count_frames`, the analysis (:class:`analysis.io.CaseDump`), the
report's videos and the tests read it with :func:`read_dump`.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .files import OutputFormatError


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


def count_frames(path: str | os.PathLike, n_atoms: int) -> tuple[int, int, bool]:
    """``(whole, begun, ends_whole)`` of a dump of ``n_atoms`` atoms, by its header lines alone.

    ``begun``: the frames with an ``ITEM: TIMESTEP``; ``whole``: those whose ``ITEM: ATOMS``
    is followed by ``n_atoms`` complete lines; ``ends_whole``: the file ends with an end of
    line. What a write cut short leaves, without parsing a number (cheap enough to check
    every case as it finishes; :func:`read_dump` checks the rest).
    """
    data = Path(path).read_bytes()
    # where each frame begins: an ITEM: TIMESTEP at the start of a line
    starts = [0] if data.startswith(b"ITEM: TIMESTEP") else []
    at = data.find(b"\nITEM: TIMESTEP")
    while at >= 0:
        starts.append(at + 1)
        at = data.find(b"\nITEM: TIMESTEP", at + 1)
    whole = 0
    for begin, end in zip(starts, starts[1:] + [len(data)]):
        atoms = data.find(b"\nITEM: ATOMS", begin, end)
        if atoms < 0:
            continue
        after = data.find(b"\n", atoms + 1, end)
        # the next frame begins with its ITEM: TIME pair, if the dump writes one
        time_item = data.rfind(b"\nITEM: TIME\n", after, end)
        if time_item >= 0 and data.count(b"\n", time_item + 1, end) == 2:
            end = time_item + 1
        # whole lines after ITEM: ATOMS, up to the next frame (a line cut short is no atom)
        if after >= 0 and data.count(b"\n", after + 1, end) >= n_atoms:
            whole += 1
    return whole, len(starts), data.endswith(b"\n") or not data
