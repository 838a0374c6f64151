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
                    ["unknown key box.side", "allowed in box: L, dimension"]),
    "unknown section": ("[gravity]\nC_E = 0.1\n", [],
                        ["unknown key gravity", "allowed at the top of a scene:"]),
    "wrong type, string for a number": (
        "[effects.collisions]\nC_I = \"half\"\n", [],
        ["effects.collisions.C_I = 'half': must be a number", "allowed 0 <= C_I <= 1"]),
    "wrong type, number for a table": ("box = 5\n", [], ["box must be a table"]),
    "wrong type, float for an integer": (
        "[particles]\nseed = 1.5\n", [],
        ["particles.seed = 1.5: must be an integer", "allowed 1 <= seed <= 2147483647"]),
    "N <= 0 on the grid": ("[particles]\ngrid = [0, 20]\n", [],
                           ["particles.grid[0] = 0 is out of range", "allowed 1 <= grid <= 1000"]),
    "N too large": ("[box]\ndimension = 3\n[particles]\ngrid = [1000, 1000, 1000]\n"
                    "C_r = 0.0001\n", [],
                    ["N = 1000000000 particles", "allowed N <= 10000000"]),
    "C_I above 1": ("[effects.collisions]\nC_I = 1.01\n", [],
                    ["effects.collisions.C_I = 1.01 is out of range", "allowed 0 <= C_I <= 1"]),
    "C_E below 0": ("[effects.gravity]\nC_E = -0.01\n", [],
                    ["effects.gravity.C_E = -0.01 is out of range", "allowed 0 <= C_E <= 100"]),
    "dt below 0": ("[run]\ndt = -1e-4\n", [],
                   ["run.dt = -0.0001 is out of range", "allowed 0 < dt <= 1 (time)"]),
    "radius overlapping its neighbours on the grid": (
        "[particles]\nC_r = 0.03\n", [],
        ["particles.C_r = 0.03 with particles.grid = [20, 20]", "allowed C_r < 0.025"]),
    "unknown start": ("[particles]\nstart = \"random\"\n", [],
                      ["particles.start = 'random' is not allowed",
                       "allowed 'lattice', 'jittered', 'random_directions'"]),
    "unknown seeding": ("[particles]\nseeding = \"per_seed\"\n", [],
                        ["particles.seeding = 'per_seed' is not allowed",
                         "allowed 'shared', 'per_case'"]),
    "jitter of 0": ("[particles]\nstart = \"jittered\"\njitter = 0.0\n", [],
                    ["particles.jitter = 0.0 is out of range", "allowed 0 < jitter (length)"]),
    # spacing 1, r = 0.2, vicinity 2: neighbours 1 - 2 x 0.15 = 0.7 apart < 0.8
    "jitter that brings neighbours into the vicinity": (
        "[particles]\nstart = \"jittered\"\njitter = 0.15\n", [],
        ["particles.jitter = 0.15 could bring two neighbours (spacing 1) 0.7 apart, within "
         "the vicinity x 2 r = 0.8", "allowed 0 < particles.jitter < (spacing - 2 vicinity r) "
         "/ 2 = 0.1 (length), which also keeps every sphere off the walls"]),
    # spacing 1, r = 0.45: a jitter of 0.1 would put a centre 0.4 < r from wall A
    "jitter that would put a sphere through a wall": (
        "[particles]\nC_r = 0.0225\nstart = \"jittered\"\njitter = 0.06\n"
        "[effects.collisions]\nvicinity = 1.05\n", [],
        ["particles.jitter = 0.06 could bring two neighbours (spacing 1) 0.88 apart",
         "(spacing - 2 vicinity r) / 2 = 0.0275 (length), which also keeps every sphere off "
         "the walls"]),
    "jitter with the lattice start": (
        "[particles]\njitter = 0.05\n", [],
        ["particles.jitter = 0.05 with particles.start = 'lattice'", "allowed particles.jitter "
         "with particles.start = 'jittered', or no particles.jitter"]),
    "jittered start of a lattice that starts encounters": (
        "[particles]\ngrid = [40, 40]\nstart = \"jittered\"\n", [],
        ["particles.start = 'jittered' with grid spacing 0.5", "allowed a spacing above "
         "vicinity x 2 r"]),
    "dump window past the end of the run": (
        "[outputs.dumps]\nwindow = [0.5, 1.5]\n", [],
        ["outputs.dumps.window[1] = 1.5 is out of range", "allowed 0 <= window <= 1 "
         "(fraction of run.duration)"]),
    "dump window backwards": ("[outputs.dumps]\nwindow = [0.8, 0.2]\n", [],
                              ["outputs.dumps.window = [0.8, 0.2]: start must be below end"]),
    "sweep over an empty list": ("[sweep]\nC_I = []\n", [],
                                 ["sweep.C_I = []: must be a non-empty list of values"]),
    "sweep key given twice (short name and dotted path)": (
        "[sweep]\nC_I = [0.1, 0.5]\n\"effects.collisions.C_I\" = [0.3]\n", [],
        ["sweep.effects.collisions.C_I: the same key as sweep.C_I", "allowed once in a sweep"]),
    "protocol with an unknown key": ("[protocols.more]\nseeds = [1, 2]\n", [],
                                     ["protocols.more.seeds", "unknown"]),
    "protocol value not a list": ("[protocols.more]\nseed = 3\n", [],
                                  ["protocols.more.seed = 3: must be a non-empty list"]),
    "protocol extra sweep not an array of tables": (
        "[protocols.more]\nseed = [1]\nalso = 3\n", [],
        ["protocols.more.also must be an array of tables"]),
    "sweep with two equal cases": ("[sweep]\nC_I = [0.5, 0.5]\n", [],
                                   ["two cases have the same id CE0_CI0.5_seed1"]),
    "sweep value that is not a folder name": (
        "[sweep]\nname = [\"../up\"]\n", [],
        ["the case id 'CE0_CI0_seed1_name../up'", "is not a folder name: allowed"]),
    "more steps than LAMMPS runs": (
        "[run]\ndt = 1e-6\nduration = 1e4\n", [],
        ["run.duration / run.dt = 10000 / 1e-06 = 1e+10 steps", "allowed at most 2147483647"]),
    "video of an unknown case": (
        "[outputs.video]\ncases = [[0.04, 0.5]]\n[sweep]\nC_E = [0.0, 0.05]\nC_I = [0.5]\n", [],
        ["outputs.video.cases: [0.04, 0.5] is not a case of the scene: allowed [C_E, C_I] "
         "with C_E in 0, 0.05 and C_I in 0.5"]),
    "video case that is not a pair": (
        "[outputs.video]\ncases = [0.05, 0.5]\n", [],
        ["outputs.video.cases[0] = 0.05: must be a list of 2 numbers"]),
    "video of an unknown seed": (
        "[outputs.video]\ncases = [[0.0, 0.0]]\nseeds = [7]\n", [],
        ["outputs.video.seeds: 7 is not a seed of the scene: allowed 1"]),
    "video interval off the steps": (
        "[outputs.video]\n", ["--set", "outputs.video.interval=0.00015"],
        ["outputs.video.interval = 0.00015 must be a whole number of the case's timestep "
         "0.0001 (run.dt)"]),
    "video interval that does not end the run": (
        "[outputs.video]\n", ["--set", "outputs.video.interval=0.3"],
        ["run.duration = 0.5 must be a whole number of outputs.video.interval = 0.3"]),
    "video fps out of range": (
        "[outputs.video]\nfps = 0\n", [],
        ["outputs.video.fps = 0 is out of range: allowed 1 <= fps <= 120"]),
    "video neither a table nor true/false": (
        "[outputs]\nvideo = \"yes\"\n", [],
        ["outputs.video = 'yes': must be a table, true (every case, the table's defaults) "
         "or false"]),
    "video of a 3D box": (
        "[box]\ndimension = 3\n[particles]\ngrid = [4, 4, 4]\n[outputs]\nvideo = true\n", [],
        ["outputs.video with box.dimension = 3", "allowed box.dimension = 2"]),
    "video with an adaptive timestep": (
        "[outputs]\nvideo = true\n[run.adaptive]\ndt_max = 2e-4\n", [],
        ["outputs.video with a run.adaptive table", "allowed outputs.video without "
         "run.adaptive"]),
    "subcycle with an adaptive timestep": (
        "[run]\nintegrator = \"subcycle\"\n[run.adaptive]\ndt_max = 2e-4\n", [],
        ["run.integrator = 'subcycle' with a run.adaptive table",
         "allowed run.integrator = 'verlet' with run.adaptive, or no run.adaptive"]),
    "invalid TOML": ("[box\nL = 3\n", [], ["invalid TOML"]),
    "an integer of 5000 digits": ("[run]\ndt = 1" + "0" * 4999 + "\n", [], ["invalid TOML"]),
}

# CLI arguments over scenes/paper.toml, smoke preset
CLI_CASES = {
    "duration below dt": (["--set", "duration=5e-5"],
                          ["run.duration = 5e-05 is shorter than run.dt = 0.0001",
                           "allowed run.duration >= run.dt"]),
    "dt = 0": (["--set", "dt=0"], ["run.dt = 0 is out of range", "allowed 0 < dt <= 1"]),
    "C_I below 0": (["--set", "C_I=-0.5"],
                    ["effects.collisions.C_I = -0.5 is out of range", "allowed 0 <= C_I <= 1"]),
    "N = 0": (["--set", "N=0"], ["N = 0 must be a positive integer",
                                 "allowed 1 <= N <= 10000000"]),
    "N not a square": (["--set", "N=300"], ["N = 300 must be a perfect square in 2D"]),
    "N past a double": (["--set", "N=1" + "0" * 400], ["is out of range: allowed 1 <= N <="]),
    "unknown preset": (["--preset", "turbo"],
                       ["argument --preset: invalid choice: 'turbo'", "'paper'", "'smoke'"]),
    "--set of an unknown key": (["--set", "C_X=1"],
                                ["--set C_X: unknown key C_X", "short names: C_E, C_I, seed"]),
    "--set without a value": (["--set", "C_I"], ["--set 'C_I': expected key=value"]),
    "--set of a table": (["--set", "box=1"], ["--set box: box is a table, not a value"]),
    "--set over an empty list": (["--set", "C_I=[]"],
                                 ["--set C_I: empty list: allowed a value or a non-empty list"]),
    "--set of a subnormal dt": (["--set", "dt=5e-324"],
                                ["steps: allowed at most 2147483647"]),
    "unknown integrator": (["--set", "integrator=rk4"],
                           ["run.integrator = 'rk4' is not allowed",
                            "allowed 'verlet', 'subcycle'"]),
    "substeps below 20": (["--set", "integrator=subcycle", "--set", "run.substeps=10"],
                          ["run.substeps = 10 is out of range",
                           "allowed 20 <= substeps <= 5000"]),
    # exact preset at K = 1e6, r = 0.2, vicinity 2: the limit is min(2, 2) x 0.4 / 16 = 0.05
    "subcycle dt too long to see every encounter that reaches contact": (
        ["--preset", "exact", "--set", "C_I=0.5", "--set", "dt=0.1"],
        ["run.dt = 0.1 is too long for run.integrator = 'subcycle' to see every encounter",
         "allowed run.dt <= 0.05 = min(vicinity, 2 (vicinity - 1)) 2 r / (2 x 8 v0)",
         "8 v0 a generous speed cap"]),
    "--jobs 0": (["--jobs", "0"], ["--jobs 0: allowed >= 1"]),
    "--jobs not a number": (["--jobs", "two"], ["argument --jobs: invalid int value: 'two'"]),
    "--ranks 0": (["--ranks", "0"], ["--ranks 0: allowed >= 1"]),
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
                   f"scene file not found: {tmp_path / 'nope.toml'}")
    assert_refused(workflow("run", tmp_path, "--out", out), out,
                   f"scene file {tmp_path} is a folder: allowed a TOML file")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00[box]")
    assert_refused(workflow("run", binary, "--out", out), out,
                   "is not UTF-8 text: allowed a TOML file")
    assert not out.exists()


# one valid case of the paper's box, 5000 steps: refused before it starts
ONE_CASE = ["--preset", "smoke", "--set", "C_I=0", "--set", "C_E=0", "--no-bars"]


def test_unwritable_out_is_refused_before_any_case_starts(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("not a folder\n")
    # OUT below a regular file, and OUT that is a regular file: unwritable for root too
    below = a_file / "OUT"
    assert_refused(workflow("run", PAPER, *ONE_CASE, "--out", below), below,
                   f"--out {below}: cannot write there (Not a directory)",
                   "allowed a folder this user can write")
    assert_refused(workflow("run", PAPER, *ONE_CASE, "--out", a_file), a_file,
                   f"--out {a_file}: cannot write there (File exists)")
    assert a_file.read_text() == "not a folder\n"
    # render --dir the same
    result = workflow("render", PAPER, *ONE_CASE[:-1], "--dir", below)
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert f"--dir {below}: cannot write there" in result.stderr


def _no_file_may_grow():
    resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0))


def test_out_that_takes_no_byte_is_refused_before_any_case_starts(tmp_path):
    """A file size limit of 0 (setrlimit in the child): the first write in OUT fails."""
    out = tmp_path / "OUT"
    result = workflow("run", PAPER, *ONE_CASE, "--out", out, preexec_fn=_no_file_may_grow)
    assert_refused(result, out, f"--out {out}: cannot write there (File too large)")
    assert out.is_dir() and list(out.iterdir()) == []  # the probe file was removed


def test_sweep_larger_than_the_free_space_is_refused_before_any_case_starts(tmp_path):
    """10^4 particles dumped at each of 2e9 steps: at least 3.6e14 bytes, more than any /tmp."""
    out = tmp_path / "OUT"
    result = workflow("run", PAPER, "--preset", "smoke", "--set", "C_I=0", "--set", "C_E=0",
                      "--set", "N=10000", "--set", "particles.C_r=0.001",
                      "--set", "duration=200000", "--set", "outputs.wall_interval=1000",
                      "--set", "outputs.dumps.interval=1e-4", "--set",
                      "outputs.dumps.window=[0, 1]", "--out", out, "--no-bars")
    assert_refused(result, out, f"--out {out}: the 1 cases to run write at least",
                   "MB free: allowed a folder with the space")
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
