"""Start LAMMPS from Python with the project's plugin available.

``import lammps`` alone is not enough in this venv: the wheel's liblammps.so
needs libmpi.so.12 from the ``mpich`` wheel, which is not on the loader's
search path of a running Python. :func:`preload_mpi` loads it first, with
RTLD_GLOBAL, so that creating a :class:`lammps.lammps` instance works. The
older wheels (29Aug2024, 2Aug2023) bundle their MPI library and need none.
"""

from __future__ import annotations

import ctypes
import importlib.util
import sys
from pathlib import Path

from .plugin import PLUGIN_FILE, PLUGIN_STYLE, missing_plugin_message

_MPI_LOADED = False


def mpi_library() -> Path:
    """Path of the mpich wheel's libmpi.so.12 in this Python's prefix."""
    return Path(sys.prefix) / "lib" / "libmpi.so.12"


def wheel_bundles_mpi() -> bool:
    """True if the lammps wheel brings its own MPI library (lammps.libs/libmpi*)."""
    spec = importlib.util.find_spec("lammps")
    if spec is None:
        return False
    return any((Path(spec.submodule_search_locations[0]).parent / "lammps.libs").glob("libmpi*"))


def preload_mpi() -> None:
    """Load libmpi.so.12 globally, once; a clear error if the wheel is missing."""
    global _MPI_LOADED
    if _MPI_LOADED or wheel_bundles_mpi():
        return
    path = mpi_library()
    if not path.exists():
        raise RuntimeError(f"libmpi.so.12 not found at {path}: run 'make setup' (mpich wheel)")
    ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
    _MPI_LOADED = True


def make_lammps(args: list[str] | None = None, *, quiet: bool = True):
    """Return a new :class:`lammps.lammps` instance with the plugin loaded.

    Parameters
    ----------
    args
        Extra LAMMPS command-line arguments.
    quiet
        Send the screen output nowhere (``-screen none``); the log still goes
        to ``log.lammps`` unless ``-log`` is among ``args``.
    """
    preload_mpi()
    import lammps  # noqa: PLC0415 (after libmpi is loaded)

    cmdargs = ["-nocite"]
    if quiet:
        cmdargs += ["-screen", "none"]
    cmdargs += list(args or [])
    lmp = lammps.lammps(cmdargs=cmdargs)
    if not lmp.has_style(*PLUGIN_STYLE):
        if PLUGIN_FILE.exists():
            # a failed load is only a line on the screen (none here): the check below says why
            lmp.command(f"plugin load {PLUGIN_FILE}")
        if not lmp.has_style(*PLUGIN_STYLE):
            lmp.close()
            raise RuntimeError(missing_plugin_message(PLUGIN_FILE))
    return lmp
