"""Bad input is one line naming the field and what is allowed, exit 2, and no result.

Every case goes through the real CLI (``python -m workflow run ... --out OUT``,
a child process, as a user types it) and must end before LAMMPS starts: exit
status 2, stderr exactly one line ``error: ...`` with the offending field and
the allowed values, no traceback, and no ``summary.json`` or ``summary.csv``
anywhere under OUT. The fuzz tests feed random TOML-ish scenes and ``--set``
values to the schema loader (hypothesis, derandomized): any outcome but a
validated scene or a :class:`SceneError` is a crash.
"""

from __future__ import annotations

import json
import math
import resource
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workflow.render import derive, render_input
from workflow.schema import SHORT_NAMES, SceneError, iter_fields, load_scene, parse_sets

REPO = Path(__file__).resolve().parent.parent
PAPER = REPO / "scenes" / "paper.toml"


def workflow(*args, cwd=REPO, preexec_fn=None):
    return subprocess.run([sys.executable, "-m", "workflow", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120, preexec_fn=preexec_fn)


def assert_refused(result, out: Path, *expected: str) -> None:
    """Exit 2, one line on stderr holding every ``expected`` piece, nothing like a result."""
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1, result.stderr
    assert "Traceback" not in result.stderr
    for piece in expected:
        assert piece in result.stderr, (piece, result.stderr)
    assert result.stdout == ""
    if out.is_dir():
        assert not list(out.rglob("summary.json")) and not list(out.rglob("summary.csv"))
        assert not [p for p in out.iterdir() if not p.name.startswith(".")], list(out.iterdir())


# (scene text, extra CLI arguments, pieces the one-line message must hold:
#  the field and the allowed values)
SCENE_CASES = {
    "unknown key": ("[box]\nside = 20.0\n", [],
                    ["box.side", "unknown", "L, dimension"]),
    "unknown section": ("[gravity]\nC_E = 0.1\n", [],
                        ["gravity", "unknown", "effects"]),
    "wrong type, string for a number": (
        "[effects.collisions]\nC_I = \"half\"\n", [],
        ["effects.collisions.C_I", "'half'", "number", "0 <= C_I <= 1"]),
    "wrong type, number for a table": ("box = 5\n", [], ["box", "table"]),
    "wrong type, float for an integer": (
        "[particles]\nseed = 1.5\n", [],
        ["particles.seed", "1.5", "integer", "1 <= seed <= 2147483647"]),
    "N <= 0 on the grid": ("[particles]\ngrid = [0, 20]\n", [],
                           ["particles.grid[0]", "= 0", "1 <= grid <= 1000"]),
    "N too large": ("[box]\ndimension = 3\n[particles]\ngrid = [1000, 1000, 1000]\n"
                    "C_r = 0.0001\n", [],
                    ["N = 1000000000", "N <= 10000000"]),
    "C_I above 1": ("[effects.collisions]\nC_I = 1.01\n", [],
                    ["effects.collisions.C_I", "1.01", "0 <= C_I <= 1"]),
    "C_E below 0": ("[effects.gravity]\nC_E = -0.01\n", [],
                    ["effects.gravity.C_E", "-0.01", "0 <= C_E <= 100"]),
    "dt below 0": ("[run]\ndt = -1e-4\n", [],
                   ["run.dt", "-0.0001", "0 < dt <= 1"]),
    "radius overlapping its neighbours on the grid": (
        "[particles]\nC_r = 0.03\n", [],
        ["particles.C_r", "0.03", "particles.grid", "[20, 20]", "C_r < 0.025"]),
    "unknown start": ("[particles]\nstart = \"random\"\n", [],
                      ["particles.start", "'random'", "'lattice', 'jittered', 'random_directions'"]),
    "unknown seeding": ("[particles]\nseeding = \"per_seed\"\n", [],
                        ["particles.seeding", "'per_seed'", "'shared', 'per_case'"]),
    "jitter of 0": ("[particles]\nstart = \"jittered\"\njitter = 0.0\n", [],
                    ["particles.jitter", "0.0", "0 < jitter"]),
    # spacing 1, r = 0.2, vicinity 2: neighbours 1 - 2 x 0.15 = 0.7 apart < 0.8
    "jitter that brings neighbours into the vicinity": (
        "[particles]\nstart = \"jittered\"\njitter = 0.15\n", [],
        ["particles.jitter = 0.15", "0.7 apart", "= 0.8", "0 < particles.jitter <", "= 0.1"]),
    # spacing 1, r = 0.45: a jitter of 0.1 would put a centre 0.4 < r from wall A
    "jitter that would put a sphere through a wall": (
        "[particles]\nC_r = 0.0225\nstart = \"jittered\"\njitter = 0.06\n"
        "[effects.collisions]\nvicinity = 1.05\n", [],
        ["particles.jitter = 0.06", "0.88 apart", "= 0.0275", "walls"]),
    "jitter with the lattice start": (
        "[particles]\njitter = 0.05\n", [],
        ["particles.jitter", "0.05", "particles.start", "'lattice'", "'jittered'"]),
    "jittered start of a lattice that starts encounters": (
        "[particles]\ngrid = [40, 40]\nstart = \"jittered\"\n", [],
        ["particles.start", "'jittered'", "spacing 0.5", "vicinity x 2 r"]),
    "dump window past the end of the run": (
        "[outputs.dumps]\nwindow = [0.5, 1.5]\n", [],
        ["outputs.dumps.window[1]", "1.5", "0 <= window <= 1"]),
    "dump window backwards": ("[outputs.dumps]\nwindow = [0.8, 0.2]\n", [],
                              ["outputs.dumps.window", "[0.8, 0.2]", "below"]),
    "sweep over an empty list": ("[sweep]\nC_I = []\n", [],
                                 ["sweep.C_I", "[]", "non-empty list"]),
    "sweep key given twice (short name and dotted path)": (
        "[sweep]\nC_I = [0.1, 0.5]\n\"effects.collisions.C_I\" = [0.3]\n", [],
        ["sweep.effects.collisions.C_I", "sweep.C_I", "once"]),
    "protocol with an unknown key": ("[protocols.more]\nseeds = [1, 2]\n", [],
                                     ["protocols.more.seeds", "unknown"]),
    "protocol value not a list": ("[protocols.more]\nseed = 3\n", [],
                                  ["protocols.more.seed", "3", "non-empty list"]),
    "protocol extra sweep not an array of tables": (
        "[protocols.more]\nseed = [1]\nalso = 3\n", [],
        ["protocols.more.also", "array of tables"]),
    "sweep with two equal cases": ("[sweep]\nC_I = [0.5, 0.5]\n", [],
                                   ["CE0_CI0.5_seed1", "same id"]),
    "sweep value that is not a folder name": (
        "[sweep]\nname = [\"../up\"]\n", [],
        ["'CE0_CI0_seed1_name../up'", "folder name"]),
    "more steps than LAMMPS runs": (
        "[run]\ndt = 1e-6\nduration = 1e4\n", [],
        ["run.duration / run.dt", "1e+10 steps", "2147483647"]),
    "video of an unknown case": (
        "[outputs.video]\ncases = [[0.04, 0.5]]\n[sweep]\nC_E = [0.0, 0.05]\nC_I = [0.5]\n", [],
        ["outputs.video.cases", "[0.04, 0.5]", "C_E in 0, 0.05", "C_I in 0.5"]),
    "video case that is not a pair": (
        "[outputs.video]\ncases = [0.05, 0.5]\n", [],
        ["outputs.video.cases[0]", "0.05", "list of 2 numbers"]),
    "video of an unknown seed": (
        "[outputs.video]\ncases = [[0.0, 0.0]]\nseeds = [7]\n", [],
        ["outputs.video.seeds", "7", "allowed 1"]),
    "video interval off the steps": (
        "[outputs.video]\n", ["--set", "outputs.video.interval=0.00015"],
        ["outputs.video.interval", "0.00015", "0.0001", "run.dt"]),
    "video interval that does not end the run": (
        "[outputs.video]\n", ["--set", "outputs.video.interval=0.3"],
        ["run.duration", "0.5", "outputs.video.interval", "0.3"]),
    "video fps out of range": (
        "[outputs.video]\nfps = 0\n", [],
        ["outputs.video.fps", "= 0", "1 <= fps <= 120"]),
    "video neither a table nor true/false": (
        "[outputs]\nvideo = \"yes\"\n", [],
        ["outputs.video", "'yes'", "table", "true", "false"]),
    "video of a 3D box": (
        "[box]\ndimension = 3\n[particles]\ngrid = [4, 4, 4]\n[outputs]\nvideo = true\n", [],
        ["outputs.video", "box.dimension = 3", "box.dimension = 2"]),
    "video with an adaptive timestep": (
        "[outputs]\nvideo = true\n[run.adaptive]\ndt_max = 2e-4\n", [],
        ["outputs.video", "run.adaptive"]),
    "subcycle with an adaptive timestep": (
        "[run]\nintegrator = \"subcycle\"\n[run.adaptive]\ndt_max = 2e-4\n", [],
        ["run.integrator", "'subcycle'", "run.adaptive", "'verlet'"]),
    "invalid TOML": ("[box\nL = 3\n", [], ["invalid TOML"]),
    "an integer of 5000 digits": ("[run]\ndt = 1" + "0" * 4999 + "\n", [], ["invalid TOML"]),
}

# CLI arguments over scenes/paper.toml, smoke preset
CLI_CASES = {
    "duration below dt": (["--set", "duration=5e-5"],
                          ["run.duration", "5e-05", "run.dt", "0.0001", "run.duration >= run.dt"]),
    "dt = 0": (["--set", "dt=0"], ["run.dt", "= 0", "0 < dt <= 1"]),
    "C_I below 0": (["--set", "C_I=-0.5"],
                    ["effects.collisions.C_I", "-0.5", "0 <= C_I <= 1"]),
    "N = 0": (["--set", "N=0"], ["N = 0", "1 <= N <= 10000000"]),
    "N not a square": (["--set", "N=300"], ["N = 300", "perfect square"]),
    "N past a double": (["--set", "N=1" + "0" * 400], ["is out of range: allowed 1 <= N <="]),
    "unknown preset": (["--preset", "turbo"],
                       ["--preset", "'turbo'", "'paper'", "'smoke'"]),
    "--set of an unknown key": (["--set", "C_X=1"],
                                ["--set C_X", "unknown", "C_E, C_I, seed"]),
    "--set without a value": (["--set", "C_I"], ["--set", "'C_I'", "key=value"]),
    "--set of a table": (["--set", "box=1"], ["--set box", "table"]),
    "--set over an empty list": (["--set", "C_I=[]"],
                                 ["--set C_I", "empty list", "non-empty list"]),
    "--set of a subnormal dt": (["--set", "dt=5e-324"],
                                ["steps: allowed at most 2147483647"]),
    "unknown integrator": (["--set", "integrator=rk4"],
                           ["run.integrator", "'rk4'", "'verlet', 'subcycle'"]),
    "substeps below 20": (["--set", "integrator=subcycle", "--set", "run.substeps=10"],
                          ["run.substeps", "10", "20 <= substeps <= 5000"]),
    # exact preset at K = 1e6, r = 0.2, vicinity 2: the limit is min(2, 2) x 0.4 / 16 = 0.05
    "subcycle dt too long to see every encounter that reaches contact": (
        ["--preset", "exact", "--set", "C_I=0.5", "--set", "dt=0.1"],
        ["run.dt = 0.1", "run.integrator = 'subcycle'", "run.dt <= 0.05"]),
    "--jobs 0": (["--jobs", "0"], ["--jobs 0", ">= 1"]),
    "--jobs not a number": (["--jobs", "two"], ["--jobs", "'two'", "int"]),
    "--ranks 0": (["--ranks", "0"], ["--ranks 0", ">= 1"]),
}


@pytest.mark.parametrize("name", list(SCENE_CASES))
def test_bad_scene_is_refused_with_one_line(tmp_path, name):
    text, extra, expected = SCENE_CASES[name]
    scene = tmp_path / "bad.toml"
    scene.write_text(text)
    out = tmp_path / "OUT"
    result = workflow("run", scene, "--preset", "smoke", "--out", out, "--no-bars", *extra)
    assert_refused(result, out, *expected)
    assert not out.exists()  # refused before OUT is even created


@pytest.mark.parametrize("name", list(CLI_CASES))
def test_bad_arguments_are_refused_with_one_line(tmp_path, name):
    args, expected = CLI_CASES[name]
    preset = [] if "--preset" in args else ["--preset", "smoke"]
    out = tmp_path / "OUT"
    result = workflow("run", PAPER, *preset, "--out", out, "--no-bars", *args)
    assert_refused(result, out, *expected)
    assert not out.exists()


def test_missing_scene_file_and_a_folder_as_scene(tmp_path):
    out = tmp_path / "OUT"
    assert_refused(workflow("run", tmp_path / "nope.toml", "--out", out), out,
                   str(tmp_path / "nope.toml"), "not found")
    assert_refused(workflow("run", tmp_path, "--out", out), out,
                   str(tmp_path), "folder", "TOML file")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00[box]")
    assert_refused(workflow("run", binary, "--out", out), out,
                   str(binary), "UTF-8", "TOML file")
    assert not out.exists()


# one valid case of the paper's box, 5000 steps: refused before it starts
ONE_CASE = ["--preset", "smoke", "--set", "C_I=0", "--set", "C_E=0", "--no-bars"]


def test_unwritable_out_is_refused_before_any_case_starts(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("not a folder\n")
    # OUT below a regular file, and OUT that is a regular file: unwritable for root too
    below = a_file / "OUT"
    assert_refused(workflow("run", PAPER, *ONE_CASE, "--out", below), below,
                   f"--out {below}", "cannot write", "Not a directory")
    assert_refused(workflow("run", PAPER, *ONE_CASE, "--out", a_file), a_file,
                   f"--out {a_file}", "cannot write", "File exists")
    assert a_file.read_text() == "not a folder\n"
    # render --dir the same
    result = workflow("render", PAPER, *ONE_CASE[:-1], "--dir", below)
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert f"--dir {below}" in result.stderr and "cannot write" in result.stderr


def _no_file_may_grow():
    resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0))


def test_out_that_takes_no_byte_is_refused_before_any_case_starts(tmp_path):
    """A file size limit of 0 (setrlimit in the child): the first write in OUT fails."""
    out = tmp_path / "OUT"
    result = workflow("run", PAPER, *ONE_CASE, "--out", out, preexec_fn=_no_file_may_grow)
    assert_refused(result, out, f"--out {out}", "cannot write", "File too large")
    assert out.is_dir() and list(out.iterdir()) == []  # the probe file was removed


def test_sweep_larger_than_the_free_space_is_refused_before_any_case_starts(tmp_path):
    """10^4 particles dumped at each of 2e9 steps: at least 3.6e14 bytes, more than any /tmp."""
    out = tmp_path / "OUT"
    result = workflow("run", PAPER, "--preset", "smoke", "--set", "C_I=0", "--set", "C_E=0",
                      "--set", "N=10000", "--set", "particles.C_r=0.001",
                      "--set", "duration=200000", "--set", "outputs.wall_interval=1000",
                      "--set", "outputs.dumps.interval=1e-4", "--set",
                      "outputs.dumps.window=[0, 1]", "--out", out, "--no-bars")
    assert_refused(result, out, f"--out {out}", "1 cases", "at least", "MB free")
    need_mb = float(result.stderr.split("at least ")[1].split(" MB")[0])
    # 2e9 + 1 frames x 1e4 atoms x 18 bytes, the lower bound of workflow.execute.min_bytes
    assert need_mb == pytest.approx((2e9 + 1) * 1e4 * 18 / 1e6, rel=1e-2)


# ---------------------------------------------------------------------------
# fuzz: random scenes into the loader


LEAVES = [dotted for dotted, _, _ in iter_fields()]
KEYS = st.sampled_from(LEAVES + ["sweep.C_I", "sweep.seed", "sweep.N", "sweep.nonsense",
                                 "box", "sweep", "particles.grid.0", "bogus.key"])
SCALARS = st.one_of(
    st.integers(min_value=-3, max_value=30),
    st.integers(),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, 1e-4, 0.01, 0.5, 1.0, 2.0, 20.0, 5e-324, 1e308]),
    st.booleans(),
    st.text(max_size=6),
    st.sampled_from(["xlo", "xhi", "ylo", "yhi", "zlo", "zhi"]),
)
# values a scene could well hold: the fuzz should get past the first check too
PLAUSIBLE = st.sampled_from([20.0, 3, 2, [20, 20], [4, 4], [3, 3, 3], 0.01, 0.05, 1.0, 1, 0.3,
                             ["xlo", "xhi"], ["xlo", "xhi", "ylo", "yhi"], 0.1, [0.5, 1.0],
                             [0.0, 0.8], True, 1e-4, 0.5, [0.0, 0.5], [1, 2], "subcycle",
                             "verlet", 200, 0.01])
VALUES = st.one_of(PLAUSIBLE, SCALARS, st.lists(SCALARS, max_size=4),
                   st.dictionaries(st.text(max_size=4), SCALARS, max_size=2))


def _toml_string(text: str) -> str:
    """A TOML basic string: JSON's escapes, but no surrogate pairs, and DEL escaped."""
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _toml_key(key: str) -> str:
    return ".".join(_toml_string(part) for part in key.split("."))


def _toml_value(value) -> str:
    """TOML text of a value (JSON strings are TOML basic strings; floats by repr)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{_toml_string(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"


def _accepts_or_refuses_cleanly(path: Path, preset, sets) -> str:
    """Load, expand and render every case; a SceneError is fine, anything else is a crash."""
    try:
        scene = load_scene(path, preset, parse_sets(sets))
        cases = scene.cases()
    except SceneError as err:
        message = str(err)
        assert message and "\n" not in message
        return "refused"
    for case in cases[:3]:
        d = derive(case.scene)
        assert d.steps >= 1 and d.N == case.scene.N >= 1
        assert render_input(case).rstrip().splitlines()[-1].startswith("run ")
    return "accepted"


FUZZ = settings(max_examples=60, derandomize=True, database=None, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


@FUZZ
@given(entries=st.lists(st.tuples(KEYS, VALUES), max_size=6),
       preset=st.sampled_from([None, "smoke", "fast", "paper", "exact"]))
def test_fuzz_random_scenes_load_or_give_a_scene_error(tmp_path, entries, preset):
    # dotted keys at the top of a TOML file, none the prefix of another (TOML's own error)
    kept: dict[str, object] = {}
    for key, value in entries:
        if not any(k == key or k.startswith(key + ".") or key.startswith(k + ".") for k in kept):
            kept[key] = value
    text = "\n".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in kept.items()) + "\n"
    path = tmp_path / "fuzz.toml"
    path.write_text(text, encoding="utf-8")
    _accepts_or_refuses_cleanly(path, preset, [])


SET_KEYS = st.sampled_from(list(SHORT_NAMES) + LEAVES + ["", "C_X", "box", "run..dt"])
SET_TEXT = st.one_of(st.text(max_size=8),
                     st.sampled_from(["0.5", "0,0.3", "[]", "[1, 2]", "1e-4", "nan", "-1",
                                      "true", "[0, 1]", "400", "1" + "0" * 5000,
                                      "subcycle", "verlet,subcycle", "a,true"]))


@settings(max_examples=40, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(sets=st.lists(st.builds(lambda k, v: f"{k}={v}", SET_KEYS, SET_TEXT), max_size=3))
def test_fuzz_random_set_values_load_or_give_a_scene_error(sets):
    _accepts_or_refuses_cleanly(PAPER, "smoke", sets)


def test_fuzz_finds_both_outcomes():
    """The fuzz is not vacuous: valid and invalid inputs both reach the loader."""
    outcomes = {_accepts_or_refuses_cleanly(PAPER, "smoke", sets)
                for sets in (["C_I=0.5"], ["C_I=2"], ["seed=1,2", "C_E=0"], ["N=0"])}
    assert outcomes == {"accepted", "refused"}
