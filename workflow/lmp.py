"""Start LAMMPS from Python with the project's plugin available.

``import lammps`` alone is not enough in this venv: the wheel's liblammps.so
needs libmpi.so.12 from the ``mpich`` wheel, which is not on the loader's
search path of a running Python. :func:`preload_mpi` loads it first, with
RTLD_GLOBAL, so that creating a :class:`lammps.lammps` instance works (it lives in
:mod:`workflow.plugin`, which asks the loader why a plugin does not load). The
older wheels (29Aug2024, 2Aug2023) bundle their MPI library and need none.
"""

from __future__ import annotations

from .plugin import (PLUGIN_FILE, PLUGIN_STYLE, missing_plugin_message,  # noqa: F401
                     mpi_library, preload_mpi, wheel_bundles_mpi)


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
