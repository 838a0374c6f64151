"""Bad input to the styles, and how the plugin gets loaded.

Each bad argument is a LAMMPS ERROR naming it. Loading: the
plugin comes up by itself in the venv's lmp and in the project's Python, and by
`plugin load` in a LAMMPS that was not told about it.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from plugin_support import (REPO, box_commands, lammps_instance, paper_state, run_lmp, thermo_table,
                            write_data)

pytestmark = pytest.mark.lammps

PLUGIN = REPO / "build" / "rarefiedplugin.so"


def has_styles(info_output: str) -> tuple[bool, bool]:
    """Whether `info styles` listed pair harmonic/stochastic and fix wall/impulse."""
    return tuple(
        re.search(rf"(^|\s){re.escape(name)}(\s|$)", info_output, re.M) is not None
        for name in ("harmonic/stochastic", "wall/impulse")
    )


@pytest.fixture
def box_data(tmp_path):
    x, v = paper_state(seed=1, nx=4)
    return write_data(tmp_path / "small.data", x, v)


def error_of(commands: list[str]) -> str:
    with lammps_instance() as lmp:
        with pytest.raises(Exception) as caught:
            lmp.commands_list(commands)
        return str(caught.value)


@pytest.mark.parametrize(
    "line, message",
    [
        ("pair_style harmonic/stochastic 1.5 7", ("CI", "[0, 1]", "1.5")),
        ("pair_style harmonic/stochastic -0.1 7", ("CI", "[0, 1]", "-0.1")),
        ("pair_style harmonic/stochastic 0.5", ("CI", "SEED")),
        ("pair_style harmonic/stochastic 0.5 0", ("SEED", "positive integer")),
        ("pair_style harmonic/stochastic 0.5 7 vicinity 0.9", ("vicinity", "> 1", "0.9")),
        ("pair_style harmonic/stochastic 0.5 7 vicinity", ("vicinity", "value")),
        ("pair_style harmonic/stochastic 0.5 7 nearby 2", ("keyword", "nearby")),
    ],
)
def test_pair_style_arguments_are_checked(box_data, line, message):
    text = error_of([*box_commands(box_data, 1e-4), line])
    assert text.startswith("ERROR")
    assert line.split()[1] in text or "harmonic/stochastic" in text
    # the argument and the value given, and what is allowed
    assert all(piece in text for piece in message), (message, text)


@pytest.mark.parametrize("k", ["0", "-3"])
def test_pair_coeff_k_must_be_positive(box_data, k):
    text = error_of([*box_commands(box_data, 1e-4), "pair_style harmonic/stochastic 0.5 7", f"pair_coeff * * {k}"])
    assert all(w in text for w in ("K", "harmonic/stochastic", "> 0", f"got {k}")), text


@pytest.mark.parametrize(
    "line, message",
    [
        ("fix w all wall/impulse xlo EDGE top 3", ("face", "top", "xlo xhi ylo yhi zlo zhi")),
        ("fix w all wall/impulse xlo", ("xlo", "coordinate or EDGE")),
        ("fix w all wall/impulse", ("wall/impulse", "one face")),
        ("fix w all wall/impulse zlo EDGE", ("zlo", "2d")),
        ("fix w all wall/impulse xlo EDGE xlo 1.0", ("xlo", "twice")),
        ("fix w all wall/impulse xlo low", ("floating point", "'low'")),
    ],
)
def test_wall_faces_are_checked(box_data, line, message):
    text = error_of([*box_commands(box_data, 1e-4), line])
    assert all(piece in text for piece in message), (message, text)


def test_wall_on_a_periodic_dimension_is_refused(box_data):
    commands = [c if not c.startswith("boundary") else "boundary f p p" for c in box_commands(box_data, 1e-4)]
    text = error_of([*commands, "fix w all wall/impulse ylo EDGE"])
    assert all(w in text for w in ("wall/impulse", "periodic", "dimension y")), text


def test_pair_style_needs_per_atom_radius(tmp_path):
    text = error_of(
        [
            "units lj",
            "dimension 2",
            "atom_style atomic",
            "region box block 0 10 0 10 -0.5 0.5",
            "create_box 1 box",
            "create_atoms 1 single 5 5 0",
            "mass 1 1.0",
            "pair_style harmonic/stochastic 0.5 7",
            "pair_coeff * * 100",
            "run 0",
        ]
    )
    assert all(w in text for w in ("radius", "rmass", "atom_style sphere")), text


def test_plugin_loads_by_itself_in_venv_lmp_and_python(tmp_path):
    # the venv's lmp: the entry point puts build/ on LAMMPS_PLUGIN_PATH, even if
    # the caller's environment has none
    proc = run_lmp("info styles pair\ninfo styles fix\n", tmp_path, unset=("LAMMPS_PLUGIN_PATH",))
    assert proc.returncode == 0, proc.stderr
    assert has_styles(proc.stdout) == (True, True)
    with lammps_instance() as lmp:
        assert lmp.has_style("pair", "harmonic/stochastic")
        assert lmp.has_style("fix", "wall/impulse")
        assert ["pair", "harmonic/stochastic"] in lmp.available_plugins()


def test_plugin_load_command_in_a_plain_lammps(tmp_path):
    """The wheel's bare lmp binary knows nothing of the project until `plugin load`."""
    import lammps

    binary = Path(lammps.__file__).parent / "lmp"
    env = {k: v for k, v in os.environ.items() if k != "LAMMPS_PLUGIN_PATH"}
    env["LD_LIBRARY_PATH"] = str(Path(sys.prefix) / "lib")
    styles = "info styles pair\ninfo styles fix\n"
    for name, text in [("plain", styles), ("loaded", f"plugin load {PLUGIN}\n{styles}")]:
        (tmp_path / f"in.{name}").write_text(text)
    outputs = {}
    for name in ("plain", "loaded"):
        proc = subprocess.run(
            [str(binary), "-in", f"in.{name}", "-log", "none"], capture_output=True, text=True, env=env, cwd=tmp_path
        )
        assert proc.returncode == 0, proc.stdout[-1000:]
        outputs[name] = proc.stdout
    assert has_styles(outputs["plain"]) == (False, False)
    assert has_styles(outputs["loaded"]) == (True, True)


def test_example_input_runs_with_both_styles(tmp_path):
    """examples/in.paper_box, shortened, through the venv's lmp."""
    text = (REPO / "examples" / "in.paper_box").read_text().replace("run             50000", "run 31000")
    text = text.replace("thermo          10000", "thermo          31000")
    proc = run_lmp(text, tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert "ERROR" not in proc.stdout and "WARNING" not in proc.stdout
    last = thermo_table(proc.stdout)[1]
    assert last["Step"] == 31000
    assert last["c_enc[1]"] > 0 and last["c_enc[2]"] > 0
    assert last["f_walls[2]"] + last["f_walls[5]"] + last["f_walls[8]"] + last["f_walls[11]"] > 0
    assert np.isfinite(last["TotEng"])
