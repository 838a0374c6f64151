"""Where the project's LAMMPS plugin lives, for the ``lammps.plugins`` entry point.

The LAMMPS wheel calls every function of the ``lammps.plugins`` entry-point
group when ``lammps`` is imported and adds the folders they return to
``LAMMPS_PLUGIN_PATH``; LAMMPS then loads every ``*plugin.so`` there when an
instance starts (``.venv/bin/lmp`` and the Python module alike).
"""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
BUILD_DIR = REPO_ROOT / "build"
PLUGIN_FILE = BUILD_DIR / "rarefiedplugin.so"


def plugin_dir() -> str:
    """Return the folder holding ``rarefiedplugin.so`` (the CMake build folder)."""
    return str(BUILD_DIR)
