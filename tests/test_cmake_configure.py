"""CMakeLists.txt against a LAMMPS that is not a wheel: an installed one, and its refusals.

An installed LAMMPS (-DLAMMPS_DIR=<prefix>/lib/cmake/LAMMPS) is the project's own
22Jul2025 wheel laid out as an install prefix: links to its files, and its
LAMMPSConfig.cmake (written by LAMMPS's CMake) in lib/cmake/LAMMPS, where its prefix
comes out right (in the wheel it comes out one folder too high). The plugin is built
through find_package(LAMMPS) and loaded with plugin load into the wheel's bare lmp.

A LAMMPS build folder (-DLAMMPS_SOURCE_DIR=<lammps>/src, -DLAMMPS_BINARY_DIR=<build>) is
made of the same wheel: its headers linked into a src/ with the version.h a source tree
has, its liblammps.so linked into a build folder with the CMakeCache.txt entries that
CMake reads (LAMMPS_SIZES, BUILD_MPI). The plugin is built and loaded as above.

The refusals: the real cmake configures the project against folders made here, a source
tree's src/ of two files (version.h, lammps.h) and a build folder with a CMakeCache.txt.
They are not a LAMMPS; what is checked is the line cmake stops with. No LAMMPS is built
from source here (longer than the suite may take; doc/plugin_in_your_lammps.md).
"""

from __future__ import annotations

import os
import subprocess
import sys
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


@pytest.mark.lammps
def test_an_installed_lammps_through_lammps_dir_builds_a_plugin_that_loads(tmp_path):
    import lammps

    wheel = Path(lammps.__file__).parent
    prefix = tmp_path / "prefix"
    (prefix / "lib" / "cmake").mkdir(parents=True)
    for entry in wheel.iterdir():
        if entry.name != "cmake":
            (prefix / entry.name).symlink_to(entry)
    config = prefix / "lib" / "cmake" / "LAMMPS"
    config.mkdir()
    for part in (wheel / "cmake" / "LAMMPS").iterdir():
        (config / part.name).write_bytes(part.read_bytes())
    assert_builds_and_loads(tmp_path, wheel, prefix, [f"-DLAMMPS_DIR={config}"],
                            f"-- LAMMPS 20250722 (installed LAMMPS {config}); _GLIBCXX_USE_CXX11_ABI=1")


@pytest.mark.lammps
def test_a_lammps_build_folder_builds_a_plugin_that_loads(tmp_path):
    import lammps

    wheel = Path(lammps.__file__).parent
    src = tmp_path / "lammps" / "src"
    src.mkdir(parents=True)
    for header in (wheel / "include" / "lammps").iterdir():
        (src / header.name).symlink_to(header)
    (src / "version.h").write_text('#define LAMMPS_VERSION "22 Jul 2025"\n#define LAMMPS_UPDATE "Update 4"\n')
    binary = tmp_path / "lammps" / "build"
    binary.mkdir()
    (binary / "liblammps.so").symlink_to(wheel / "liblammps.so")
    (binary / "CMakeCache.txt").write_text("LAMMPS_SIZES:STRING=smallbig\nBUILD_MPI:BOOL=ON\n"
                                           "BUILD_SHARED_LIBS:BOOL=ON\n")
    assert_builds_and_loads(tmp_path, wheel, src.parent, [f"-DLAMMPS_SOURCE_DIR={src}",
                                                          f"-DLAMMPS_BINARY_DIR={binary}"],
                            f"-- LAMMPS 20250722 (LAMMPS build {binary}); _GLIBCXX_USE_CXX11_ABI=1; "
                            "LAMMPS_SMALLBIG")


def assert_builds_and_loads(tmp_path: Path, wheel: Path, lammps_root: Path, options: list[str], status: str):
    """Configure (checking cmake's LAMMPS line), build, and plugin load into the wheel's bare lmp."""
    # LAMMPSConfig.cmake and the build-folder mode find MPI (FindMPI) through the mpicxx on the PATH
    env = dict(os.environ, PATH=f"{Path(sys.prefix) / 'bin'}:{os.environ['PATH']}")
    build = tmp_path / "build"
    proc = subprocess.run(["cmake", "-S", str(REPO), "-B", str(build), *options],
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert status in proc.stdout, proc.stdout[-2000:]
    proc = subprocess.run(["cmake", "--build", str(build), "-j", "2"], capture_output=True, text=True,
                          timeout=900, env=env)
    assert proc.returncode == 0, proc.stdout[-3000:]
    flags = (build / "CMakeFiles" / "rarefiedplugin.dir" / "flags.make").read_text()
    assert str(lammps_root) in flags and "-DLAMMPS_SMALLBIG" in flags
    (tmp_path / "in.load").write_text(f"plugin load {build / 'rarefiedplugin.so'}\ninfo styles pair\n")
    run_env = {k: v for k, v in os.environ.items() if k != "LAMMPS_PLUGIN_PATH"}
    run_env["LD_LIBRARY_PATH"] = str(Path(sys.prefix) / "lib")  # the bare binary's libmpi.so.12
    proc = subprocess.run([str(wheel / "lmp"), "-in", "in.load", "-log", "none"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60, env=run_env)
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert "Loading plugin: harmonic/stochastic: " in proc.stdout
    assert "harmonic/stochastic" in proc.stdout.split("Pair styles:")[1].split()
