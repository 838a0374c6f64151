"""CMakeLists.txt's refusals: a LAMMPS too old, a LAMMPS_DIR or build folder that holds no LAMMPS.

The real cmake configures the project against folders made here: a source tree's src/ of
two files (version.h, lammps.h) and a build folder with a CMakeCache.txt. They are not a
LAMMPS, so no plugin is built; what is checked is the line cmake stops with. Building
against a source-built LAMMPS itself is not tested (doc/plugin_in_your_lammps.md).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from plugin_support import REPO


def configure(tmp_path: Path, *options: str) -> subprocess.CompletedProcess:
    proc = subprocess.run(["cmake", "-S", str(REPO), "-B", str(tmp_path / "build"), *options],
                          capture_output=True, text=True, timeout=120)
    return proc


def source_tree(tmp_path: Path, version: str) -> tuple[Path, Path]:
    """A src/ with version.h and lammps.h, and an empty CMake build folder of LAMMPS."""
    src = tmp_path / "lammps" / "src"
    src.mkdir(parents=True)
    (src / "version.h").write_text(f'#define LAMMPS_VERSION "{version}"\n#define LAMMPS_UPDATE "Update 1"\n')
    (src / "lammps.h").write_text("// not a LAMMPS\n")
    binary = tmp_path / "lammps" / "build"
    binary.mkdir()
    (binary / "CMakeCache.txt").write_text("LAMMPS_SIZES:STRING=smallbig\nBUILD_MPI:BOOL=OFF\n")
    return src, binary


def error_line(proc: subprocess.CompletedProcess) -> str:
    """The message of cmake's CMake Error, joined into one line."""
    text = proc.stderr
    assert "CMake Error" in text, proc.stdout[-2000:] + text[-2000:]
    body = text[text.index("CMake Error"):].split("\n", 1)[1]
    return " ".join(body.split("Call Stack")[0].split("-- Configuring incomplete")[0].split())


def test_a_lammps_older_than_2aug2023_is_refused_naming_the_version_needed(tmp_path):
    src, binary = source_tree(tmp_path, "23 Jun 2022")
    proc = configure(tmp_path, f"-DLAMMPS_SOURCE_DIR={src}", f"-DLAMMPS_BINARY_DIR={binary}")
    assert proc.returncode != 0
    assert error_line(proc) == ("LAMMPS 20220623 is too old: the plugin needs LAMMPS 2 Aug 2023 "
                                "(20230802) or newer")


@pytest.mark.parametrize("version", ["2 Aug 2023", "29 Aug 2024", "22 Jul 2025"])
def test_a_supported_version_passes_to_the_library_search(tmp_path, version):
    """version.h read and accepted: cmake goes on and looks for the library of the build."""
    src, binary = source_tree(tmp_path, version)
    proc = configure(tmp_path, f"-DLAMMPS_SOURCE_DIR={src}", f"-DLAMMPS_BINARY_DIR={binary}")
    assert proc.returncode != 0
    assert error_line(proc).startswith(f"No liblammps.so or lmp in LAMMPS_BINARY_DIR={binary}")


def test_a_build_folder_needs_both_folders(tmp_path):
    src, _ = source_tree(tmp_path, "2 Aug 2023")
    proc = configure(tmp_path, f"-DLAMMPS_SOURCE_DIR={src}")
    assert proc.returncode != 0
    assert error_line(proc).startswith("A LAMMPS build folder needs both -DLAMMPS_SOURCE_DIR")


def test_a_lammps_dir_without_lammps_config_is_refused(tmp_path):
    fake = tmp_path / "prefix" / "lib" / "cmake" / "LAMMPS"
    fake.mkdir(parents=True)
    proc = configure(tmp_path, f"-DLAMMPS_DIR={fake}")
    assert proc.returncode != 0
    assert error_line(proc).startswith(f"No LAMMPSConfig.cmake in LAMMPS_DIR={fake}")


def test_no_lammps_given_names_the_three_ways(tmp_path):
    proc = configure(tmp_path)
    assert proc.returncode != 0
    line = error_line(proc)
    assert line.startswith("Give the LAMMPS to build against:")
    for option in ("-DPython_EXECUTABLE=", "-DLAMMPS_DIR=", "-DLAMMPS_SOURCE_DIR="):
        assert option in line
