"""Shared set-up of the plugin tests: the paper's box as a LAMMPS data file.

Every test builds its system from a data file written here, so that the
initial state is the same whichever style, rank count or restart path runs it.
Values are the paper's (doc/model.md section 1) unless a test says otherwise.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from workflow.lammpstrj import read_dump
from workflow.lmp import make_lammps

REPO = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.prefix) / "bin"
LMP = VENV_BIN / "lmp"
MPIEXEC = VENV_BIN / "mpiexec"

L = 20.0  # box side
NX = 20  # particles per side, N = NX**2
RADIUS = 0.2  # C_r L
MASS = 1.0
V0 = 1.0

# LAMMPS library constants
STYLE_GLOBAL = 0
TYPE_VECTOR = 1

# wall/impulse vector layout for "xlo EDGE xhi EDGE ylo EDGE yhi EDGE"
WALLS = ("A", "B", "C", "D")


def stiffness(mass: float = MASS, v0: float = V0, radius: float = RADIUS, delta_over_r: float = 0.01):
    """K from the allowed penetration at the largest approach speed (doc/model.md 1).

    Head-on, v_rel = 2 sqrt(2) v0, reduced mass m/2: K = m v_rel^2 / (2 delta_max^2).
    """
    v_rel = 2.0 * math.sqrt(2.0) * v0
    delta_max = delta_over_r * radius
    return mass * v_rel**2 / (2.0 * delta_max**2)


def contact_time(k: float, mass: float = MASS) -> float:
    """Half period of the harmonic contact with reduced mass m/2: pi sqrt(m / (2 k))."""
    return math.pi * math.sqrt(mass / (2.0 * k))


def paper_state(seed: int = 1, nx: int = NX, box: float = L, v0: float = V0):
    """Grid positions (spacing L/nx, offset half a spacing) and +-v0 velocities."""
    spacing = box / nx
    coords = (np.arange(nx) + 0.5) * spacing
    gx, gy = np.meshgrid(coords, coords, indexing="ij")
    x = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(nx * nx)])
    rng = np.random.default_rng(seed)
    v = np.zeros_like(x)
    v[:, :2] = rng.choice([-v0, v0], size=(nx * nx, 2))
    return x, v


def write_data(path: Path, x: np.ndarray, v: np.ndarray, radius=RADIUS, box=L, dimension=2):
    """Write a LAMMPS data file for atom_style sphere (mass is set afterwards)."""
    n = len(x)
    radius = np.broadcast_to(np.asarray(radius, dtype=float), (n,)).tolist()
    x = np.asarray(x, dtype=float).tolist()
    v = np.asarray(v, dtype=float).tolist()
    zlo, zhi = (-0.5, 0.5) if dimension == 2 else (0.0, box)
    lines = [
        "rarefied-gas test system",
        "",
        f"{n} atoms",
        "1 atom types",
        "",
        f"0.0 {box!r} xlo xhi",
        f"0.0 {box!r} ylo yhi",
        f"{zlo!r} {zhi!r} zlo zhi",
        "",
        "Atoms # sphere",
        "",
    ]
    for i in range(n):
        lines.append(f"{i + 1} 1 {2 * radius[i]!r} 1.0 {x[i][0]!r} {x[i][1]!r} {x[i][2]!r}")
    lines += ["", "Velocities", ""]
    for i in range(n):
        lines.append(f"{i + 1} {v[i][0]!r} {v[i][1]!r} {v[i][2]!r} 0.0 0.0 0.0")
    path.write_text("\n".join(lines) + "\n")
    return path


def box_commands(datafile: Path, dt: float, dimension: int = 2, skin: float = 0.3) -> list[str]:
    """The common head of every test input: box, atoms, masses, neighbours, timestep."""
    boundary = "f f p" if dimension == 2 else "f f f"
    return [
        "units lj",
        f"dimension {dimension}",
        "atom_style sphere",
        f"boundary {boundary}",
        "atom_modify map array",
        f"read_data {datafile}",
        f"set type 1 mass {MASS!r}",
        f"neighbor {skin} bin",
        "neigh_modify every 1 delay 0 check yes",
        f"timestep {dt!r}",
        "thermo_modify norm no",
    ]


def gravity_of(c_e: float, v0: float = V0, box: float = L) -> float:
    """g = C_E v0^2 / (2 L) (doc/model.md 1)."""
    return c_e * v0**2 / (2.0 * box)


@contextmanager
def lammps_instance(*args: str):
    """A LAMMPS instance with the plugin, closed however the test ends."""
    lmp = make_lammps(["-log", "none", *args])
    try:
        yield lmp
    finally:
        lmp.close()


def atoms_by_id(lmp, name: str) -> np.ndarray:
    """Per-atom array `name` (x, v, ...) of the local atoms, ordered by atom ID (1 rank)."""
    ids = np.asarray(lmp.numpy.extract_atom("id")).copy()
    values = np.asarray(lmp.numpy.extract_atom(name)).copy()
    return values[np.argsort(ids)]


def fix_vector(lmp, fix_id: str, n: int) -> np.ndarray:
    return np.array([lmp.extract_fix(fix_id, STYLE_GLOBAL, TYPE_VECTOR, i) for i in range(n)])


def wall_data(lmp, fix_id: str = "walls") -> dict[str, dict[str, float]]:
    """Impulse, hits and running pressure per wall A-D of a wall/impulse fix."""
    values = fix_vector(lmp, fix_id, 12)
    return {
        w: {"impulse": values[3 * k], "hits": values[3 * k + 1], "pressure": values[3 * k + 2]}
        for k, w in enumerate(WALLS)
    }


def encounter_counts(lmp) -> np.ndarray:
    """[begun, drawn to interact, begun overlapped], summed over ranks."""
    return fix_vector(lmp, "HARMONIC_STOCHASTIC_ENCOUNTERS", 3)


def run_lmp(input_text: str, cwd: Path, ranks: int = 1, extra_env: dict | None = None, unset=(), timeout=120):
    """Run `lmp -in` (under the venv's mpiexec when ranks > 1); return the completed process.

    `unset` names environment variables removed from the child's environment.
    """
    infile = cwd / "in.test"
    infile.write_text(input_text)
    cmd = [str(LMP), "-in", str(infile), "-log", str(cwd / "log.lammps"), "-nocite"]
    if ranks > 1:
        cmd = [str(MPIEXEC), "-n", str(ranks)] + cmd
    env = {k: v for k, v in os.environ.items() if k not in unset}
    env.update(extra_env or {})
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


def run_on_ranks(tmp_path: Path, ranks, lines_for, timeout=120, extra_env: dict | None = None) -> dict:
    """Run the input `lines_for(ranks)` (a list of commands) with `lmp -in` on each rank count
    of `ranks`, each in its own folder tmp_path/np<ranks>, and check that each ended without
    error; return ranks -> (folder, completed process)."""
    runs = {}
    for n in ranks:
        run_dir = tmp_path / f"np{n}"
        run_dir.mkdir()
        proc = run_lmp("\n".join(lines_for(n)), run_dir, ranks=n, timeout=timeout, extra_env=extra_env)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        runs[n] = (run_dir, proc)
    return runs


def thermo_table(stdout: str) -> list[dict[str, float]]:
    """The rows of the first thermo table a LAMMPS run printed (header ``Step Time ...``)."""
    lines = stdout.splitlines()
    header = next(i for i, s in enumerate(lines) if s.split()[:2] == ["Step", "Time"])
    names = lines[header].split()
    rows = []
    for line in lines[header + 1:]:
        fields = line.split()
        if len(fields) != len(names):
            break
        try:
            rows.append(dict(zip(names, map(float, fields))))
        except ValueError:
            break
    return rows


def read_sorted_dump(path: Path) -> np.ndarray:
    """Atom rows of a single-frame text dump (read_dump; atoms sorted by id)."""
    dump = read_dump(path, dt=1.0)
    assert dump.n_frames == 1, f"{path}: {dump.n_frames} frames, expected 1"
    return dump.values[0]


# --- a reference of the decision rule, in Python ---------------------------

_MASK64 = (1 << 64) - 1


def _mix64(x: int) -> int:
    """SplitMix64 finaliser, as in src_fix/pair_harmonic_stochastic.cpp."""
    x = (x + 0x9E3779B97F4A7C15) & _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    return x ^ (x >> 31)


def encounter_interacts(seed: int, a: int, b: int, begin: int, ci: float,
                        ordinal: int = 0) -> bool:
    """Decision of the encounter of atoms a and b begun at step `begin`: both dice below CI;
    ordinal k >= 1 for the k-th encounter that began and ended within that step."""
    lo, hi = min(a, b), max(a, b)
    h = _mix64(seed)
    h = _mix64(h ^ lo)
    h = _mix64(h ^ hi)
    h = _mix64(h ^ (begin & _MASK64))
    if ordinal:
        h = _mix64(h ^ ((1 << 63) | ordinal))
    u_first = (_mix64(h ^ 1) >> 11) * 2.0**-53
    u_second = (_mix64(h ^ 2) >> 11) * 2.0**-53
    return u_first < ci and u_second < ci
