"""Where the project's LAMMPS plugin lives, and why it does not load if it does not.

The LAMMPS wheel calls every function of the ``lammps.plugins`` entry-point
group when ``lammps`` is imported and adds the folders they return to
``LAMMPS_PLUGIN_PATH``; LAMMPS then loads every ``*plugin.so`` there when an
instance starts (``.venv/bin/lmp`` and the Python module alike). A plugin that
fails to load from there is skipped without a word, so :func:`load_error`
asks the dynamic loader itself (doc/plugin_in_your_lammps.md).

``RAREFIED_PLUGIN`` names another plugin file (one built against another
LAMMPS); the default is the CMake build folder's.
"""

import ctypes
import importlib.util
import os
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
BUILD_DIR = REPO_ROOT / "build"
PLUGIN_FILE = Path(os.environ.get("RAREFIED_PLUGIN") or BUILD_DIR / "rarefiedplugin.so")
#: the style whose presence shows that the plugin is loaded
PLUGIN_STYLE = ("pair", "harmonic/stochastic")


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


def plugin_dir() -> str:
    """Return the folder holding the plugin (the CMake build folder unless RAREFIED_PLUGIN)."""
    return str(PLUGIN_FILE.parent)


def load_error(path: Path = PLUGIN_FILE) -> str | None:
    """Why ``path`` does not load into the LAMMPS of this Python, in one line; None if it loads.

    The reason is the dynamic loader's (``dlopen``), e.g. the undefined symbol of a plugin
    built against another LAMMPS. Loading runs no plugin code but the C++ static initialisers.
    """
    spec = importlib.util.find_spec("lammps")
    if spec is None:
        return f"the lammps module is not installed in {sys.prefix}: run 'make setup'"
    if not path.exists():
        return f"{path} is missing: run 'make setup' to build the plugin"
    liblammps = Path(spec.submodule_search_locations[0]) / "liblammps.so"
    try:
        preload_mpi()
        # this Python's liblammps first: the plugin's own reference to liblammps.so.0 then
        # binds to it, whichever LAMMPS the plugin was built against
        ctypes.CDLL(str(liblammps), mode=ctypes.RTLD_GLOBAL)
        ctypes.CDLL(str(path))
    except (OSError, RuntimeError) as err:
        reason = " ".join(str(err).split())
        return (f"the plugin {path} does not load into the LAMMPS of {sys.prefix}: {reason}; "
                "build it against that LAMMPS (doc/plugin_in_your_lammps.md)")
    return None


def missing_plugin_message(path: Path = PLUGIN_FILE) -> str:
    """The one line that says why a LAMMPS instance has no ``pair harmonic/stochastic``."""
    return load_error(path) or (f"the plugin {path} loads but LAMMPS has no pair style "
                                f"{PLUGIN_STYLE[1]}: rebuild it (make setup)")
