"""The plugin in the stable LAMMPS releases its users have: 2Aug2023 and 29Aug2024.

For each release: a Python environment of its own with that release's wheel and the mpich
wheel (for mpi.h and mpiexec), and the plugin built into a folder of its own, with the
commands that doc/plugin_in_your_lammps.md shows (read from the page, "Build against a
LAMMPS wheel"). Then the plugin's core tests run in that environment against that build:
the collisions, the walls, the binary collision of fix nve/subcycle and the one- and
two-rank and restart tests, through that release's ``lmp``, ``mpiexec`` and Python module,
with the plugin found through ``LAMMPS_PLUGIN_PATH`` (and ``RAREFIED_PLUGIN`` for the
workflow's ``make_lammps``). The 22Jul2025 wheel is the project's own venv: the normal suite.

The environments and builds are kept in .venv-releases/VERSION/ (env/, build/): a second run
installs nothing and rebuilds only what changed.
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

from plugin_support import REPO, thermo_table

# a release's first test waits for its environment and build (2-3 minutes on a loaded machine)
pytestmark = [pytest.mark.releases, pytest.mark.lammps, pytest.mark.mpi, pytest.mark.timeout(1500)]

PAGE = REPO / "doc" / "plugin_in_your_lammps.md"
CACHE = REPO / ".venv-releases"
#: release name -> (wheel version, LAMMPS's version line)
RELEASES = {
    "2Aug2023": ("2023.8.2.3.1", "LAMMPS (2 Aug 2023"),
    "29Aug2024": ("2024.8.29.3.0", "LAMMPS (29 Aug 2024"),
}
#: what the core tests need besides LAMMPS (pinned by requirements.lock)
TEST_REQUIREMENTS = ["numpy", "scipy", "pytest", "pytest-timeout"]
CORE_TESTS = [
    "tests/test_plugin_collisions.py",
    "tests/test_plugin_walls.py",
    "tests/test_subcycle.py::test_binary_collision_equals_the_rk4_reference",
    "tests/test_plugin_parallel_restart.py",
]


def page_commands(marker: str) -> list[str]:
    """The lines of the ```sh block right after ``<!-- test_releases: MARKER -->``."""
    lines = PAGE.read_text().splitlines()
    start = lines.index(f"<!-- test_releases: {marker} -->")
    assert lines[start + 1] == "```sh", f"{PAGE.name}: no ```sh block after the {marker} marker"
    end = lines.index("```", start + 2)
    return lines[start + 2:end]


def children_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_shell(lines: list[str], env: dict, timeout: float) -> str:
    """Run the lines with bash -e from the project folder; return the wall and CPU time taken."""
    began, cpu = time.monotonic(), children_cpu()
    proc = subprocess.run(["bash", "-e", "-c", "\n".join(lines)], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, "\n".join(lines) + "\n" + proc.stdout[-3000:] + proc.stderr[-3000:]
    return f"{time.monotonic() - began:.0f} s ({children_cpu() - cpu:.0f} s CPU)"


@pytest.fixture(scope="module", params=list(RELEASES), ids=list(RELEASES))
def release(request):
    """(name, env folder, build folder) of a release set up and built (the times are printed)."""
    name = request.param
    version, _ = RELEASES[name]
    folder = CACHE / version
    env_dir, build_dir = folder / "env", folder / "build"
    env = dict(os.environ, ENV=str(env_dir), BUILD=str(build_dir), VERSION=version)
    env.pop("LAMMPS_PLUGIN_PATH", None)
    commands = page_commands("build")
    setup = [c for c in commands if not c.startswith("cmake ")]
    build = [c for c in commands if c.startswith("cmake ")]
    assert setup and build, commands
    # the stamp holds what was installed: a changed page or list installs anew
    stamp = folder / "installed"
    wanted = "\n".join(setup + TEST_REQUIREMENTS) + "\n"
    setup_seconds = "0 s (cached)"
    if not stamp.exists() or stamp.read_text() != wanted:
        folder.mkdir(parents=True, exist_ok=True)
        pip = f'"$ENV/bin/pip" install --quiet --disable-pip-version-check -c "{REPO}/requirements.lock"'
        setup_seconds = run_shell([f"rm -rf {env_dir}"] + setup + [f"{pip} {' '.join(TEST_REQUIREMENTS)}"],
                                  env, timeout=900)
        stamp.write_text(wanted)
    build_seconds = run_shell(build, env, timeout=900)
    print(f"{name}: environment {setup_seconds}, build {build_seconds}")
    return name, env_dir, build_dir


def test_cmake_found_the_release_and_its_string_abi(release):
    name, _, build_dir = release
    version, _ = RELEASES[name]
    cache = (build_dir / "CMakeCache.txt").read_text()
    assert f"{version}/env/bin/python" in cache
    flags = (build_dir / "CMakeFiles" / "rarefiedplugin.dir" / "flags.make").read_text()
    # both stable wheels were built on an old manylinux image: the pre-C++11 std::string
    assert "-D_GLIBCXX_USE_CXX11_ABI=0" in flags
    number = version.split(".")
    assert f"-DLAMMPS_VERSION_NUMBER={int(number[0]) * 10000 + int(number[1]) * 100 + int(number[2])}" in flags


def test_the_release_loads_the_plugin(release, tmp_path):
    name, env_dir, build_dir = release
    (tmp_path / "in.styles").write_text("info styles pair\ninfo styles fix\n")
    env = dict(os.environ, LAMMPS_PLUGIN_PATH=str(build_dir))
    proc = subprocess.run([str(env_dir / "bin" / "lmp"), "-in", "in.styles", "-log", "none"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert RELEASES[name][1] in proc.stdout
    assert f"Loaded 1 plugins from {build_dir}" in proc.stdout
    pair_styles, fix_styles = proc.stdout.split("Pair styles:")[1].split("Fix styles:")
    assert "harmonic/stochastic" in pair_styles.split()
    assert {"wall/impulse", "nve/subcycle"} <= set(fix_styles.split())


def test_the_release_loads_the_plugin_with_plugin_load(release, tmp_path):
    name, env_dir, build_dir = release
    (tmp_path / "in.load").write_text(f"plugin load {build_dir / 'rarefiedplugin.so'}\ninfo styles pair\n")
    env = {k: v for k, v in os.environ.items() if k != "LAMMPS_PLUGIN_PATH"}
    proc = subprocess.run([str(env_dir / "bin" / "lmp"), "-in", "in.load", "-log", "none"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert RELEASES[name][1] in proc.stdout and "Loaded 1 plugins" not in proc.stdout
    assert "Loading plugin: harmonic/stochastic: " in proc.stdout
    assert "harmonic/stochastic" in proc.stdout.split("Pair styles:")[1].split()


def test_the_page_run_commands_run_the_example_on_one_and_two_ranks(release, tmp_path):
    """The page's two run lines with examples/in.paper_box cut to 31000 steps as in.yours (the
    first encounters and wall hits come after 0.3 time units, 30000 steps)."""
    name, env_dir, build_dir = release
    text = (REPO / "examples" / "in.paper_box").read_text()
    text = re.sub(r"^run\s+\d+", "run 31000", text, flags=re.MULTILINE)
    text = re.sub(r"^thermo\s+\d+", "thermo 31000", text, flags=re.MULTILINE)
    (tmp_path / "in.yours").write_text(text)
    env = dict(os.environ, ENV=str(env_dir), BUILD=str(build_dir))
    env.pop("LAMMPS_PLUGIN_PATH", None)
    lines = page_commands("run")
    assert len(lines) == 2 and "mpiexec\" -n 2" in lines[1], lines
    for ranks, line in zip((1, 2), lines):
        proc = subprocess.run(["bash", "-e", "-c", line], cwd=tmp_path, env=env, capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0, line + "\n" + proc.stdout[-2000:] + proc.stderr[-2000:]
        assert RELEASES[name][1] in proc.stdout
        assert f"{ranks} by 1 by 1 MPI processor grid" in proc.stdout
        assert "ERROR" not in proc.stdout and "WARNING" not in proc.stdout
        rows = thermo_table(proc.stdout)
        assert rows[-1]["Step"] == 31000
        # encounters begun and drawn to interact, and wall hits: the plugin's styles worked
        assert rows[-1]["c_enc[1]"] > 0 and rows[-1]["c_enc[2]"] > 0
        assert sum(rows[-1][f"f_walls[{k}]"] for k in (2, 5, 8, 11)) > 0


def test_core_plugin_tests_pass_in_the_release(release):
    name, env_dir, build_dir = release
    env = dict(os.environ, LAMMPS_PLUGIN_PATH=str(build_dir),
               RAREFIED_PLUGIN=str(build_dir / "rarefiedplugin.so"))
    began, cpu = time.monotonic(), children_cpu()
    proc = subprocess.run([str(env_dir / "bin" / "python"), "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           *CORE_TESTS], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=1200)
    print(f"{name}: core tests {time.monotonic() - began:.0f} s ({children_cpu() - cpu:.0f} s CPU)")
    tail = proc.stdout[-4000:]
    assert proc.returncode == 0, tail + proc.stderr[-2000:]
    summary = proc.stdout.strip().splitlines()[-1]
    passed = int(re.search(r"(\d+) passed", summary).group(1))
    # every core test ran and passed: as many as this venv (22Jul2025) collects, none skipped
    assert passed == len(core_test_ids()), summary
    assert "skipped" not in summary and "deselected" not in summary, summary


def core_test_ids() -> list[str]:
    """The core tests as the project's venv collects them."""
    proc = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                           *CORE_TESTS], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:]
    return [line for line in proc.stdout.splitlines() if "::" in line]


def test_a_plugin_built_for_the_release_is_refused_by_the_project_lammps_in_one_line(release, tmp_path):
    """The release's plugin in the project's venv (22Jul2025, the C++11 string ABI): the
    workflow stops before any case with the loader's reason, and make_lammps says the same."""
    _, _, build_dir = release
    plugin = build_dir / "rarefiedplugin.so"
    env = dict(os.environ, RAREFIED_PLUGIN=str(plugin))
    env.pop("LAMMPS_PLUGIN_PATH", None)
    proc = subprocess.run([sys.executable, "-m", "workflow", "run", "scenes/paper.toml", "--preset", "smoke",
                           "--set", "C_E=0.05", "--set", "C_I=0.5", "--set", "seed=1",
                           "--out", str(tmp_path / "OUT")], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"error: the plugin {plugin} does not load into the LAMMPS of {sys.prefix}: ")
    # the undefined symbol: a LAMMPS function taking a pre-C++11 std::string (Ss)
    assert re.search(r"undefined symbol: _ZN9LAMMPS_NS\S*Ss", lines[0]), lines[0]
    assert not (tmp_path / "OUT").exists() or not any((tmp_path / "OUT").glob("*/summary.json"))
    # a LAMMPS instance of the workflow (what every case's runner starts) says the same line
    probe = ("from workflow.lmp import make_lammps\n"
             "try:\n    make_lammps([\"-log\", \"none\"])\nexcept RuntimeError as err:\n    print(err)\n")
    proc = subprocess.run([sys.executable, "-c", probe], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == lines[0].removeprefix("error: ")
