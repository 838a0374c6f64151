"""The CLI's answer to bad input: one line naming the key and what is allowed, exit 2.

These run ``python -m workflow`` as a user would, but never reach LAMMPS: the
scene is rejected before anything is rendered or written.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PAPER = REPO / "scenes" / "paper.toml"


def workflow(*args, cwd=REPO):
    return subprocess.run([sys.executable, "-m", "workflow", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=60)


def _bad_scene(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, expected", [
    ("[effects.collisions]\nC_I = 1.5\n", ("effects.collisions.C_I", "1.5", "0 <= C_I <= 1")),
    ("[effects.collisions]\nCI = 0.5\n", ("effects.collisions.CI", "unknown",
                                          "C_I, K, delta_max_over_r, vicinity")),
    ("[box]\ndimension = 4\n", ("box.dimension", "4", "allowed 2, 3")),
    ("[run]\ndt = 0.0\n", ("run.dt", "0.0", "0 < dt <= 1")),
    ("[particles]\ngrid = [20, 20, 20]\n", ("particles.grid", "[20, 20, 20]", "2 elements",
                                           "box.dimension")),
    ("[effects.walls]\nfaces = [\"xlo\"]\n", ("xlo", "xhi")),
    ("[sweep]\nC_I = [0.5, 2.0]\n", ("effects.collisions.C_I", "2.0", "0 <= C_I <= 1",
                                     "C_I = 2.0")),
    ("[sweep]\nfoo = [1, 2]\n", ("sweep.foo", "unknown")),
    ("[box\nL = 3\n", ("invalid TOML",)),
])
def test_bad_scene_is_one_line_exit_2_and_writes_nothing(tmp_path, text, expected):
    scene = _bad_scene(tmp_path, text)
    out = tmp_path / "OUT"
    result = workflow("run", scene, "--out", out, "--preset", "smoke")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("error: ")
    assert all(piece in result.stderr for piece in expected), (expected, result.stderr)
    assert "Traceback" not in result.stderr
    assert not out.exists()


@pytest.mark.parametrize("args, expected", [
    (["--set", "C_I=-0.1"], ("effects.collisions.C_I", "-0.1", "0 <= C_I <= 1")),
    (["--set", "N=300"], ("N = 300", "perfect square")),
    (["--set", "nonsense=1"], ("--set nonsense", "unknown")),
    (["--set", "C_I"], ("'C_I'", "key=value")),
    (["--preset", "turbo"], ("--preset", "'turbo'", "invalid choice")),
    (["--set", "duration=0.555"], ("run.duration", "0.555", "outputs.wall_interval", "0.01")),
])
def test_bad_settings_are_one_line_exit_2(tmp_path, args, expected):
    args = ["--preset", "smoke", *args] if "--preset" not in args else args
    result = workflow("list", PAPER, *args)
    assert result.returncode == 2, result.stdout
    assert result.stderr.count("\n") == 1, result.stderr
    assert all(piece in result.stderr for piece in expected), (expected, result.stderr)
    assert result.stdout == ""


def test_render_with_open_sweep_names_the_open_keys():
    result = workflow("render", PAPER, "--preset", "smoke", "--set", "C_E=0.05")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1
    assert "the settings select 5" in result.stderr
    assert "C_I (5 values)" in result.stderr and "C_E" not in result.stderr.split("keys")[1]
    both = workflow("render", PAPER)
    assert "select 20" in both.stderr and "C_E (4 values), C_I (5 values)" in both.stderr


def test_list_shows_the_cases_and_set_fixes_or_sweeps_a_key():
    result = workflow("list", PAPER, "--preset", "fast", "--set", "C_I=0.5", "--set", "seed=1,2")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("scene paper (preset fast, protocol none): 8 cases, "
                               "C_E (4) x seed (2)")
    ids = [ln.split()[0] for ln in lines[1:]]
    assert ids[:2] == ["CE0_CI0.5_seed1", "CE0_CI0.5_seed2"] and len(ids) == 8
    assert all("steps=2500000" in ln for ln in lines[1:])  # fast: dt 2e-4, 500 time units


def test_protocols_of_the_paper_scene_sweep_the_seeds(tmp_path):
    """--protocol NAME puts the scene's [protocols.NAME] sweep over its own; a --set after it
    still fixes a key; an unknown name is one line naming the allowed ones."""
    decisive = workflow("list", PAPER, "--preset", "exact", "--protocol", "decisive")
    assert decisive.returncode == 0, decisive.stderr
    lines = decisive.stdout.splitlines()
    assert lines[0].startswith("scene paper (preset exact, protocol decisive): 510 cases, "
                               "C_E (4) x C_I (4) x seed (10) + C_I (1) x seed (5) + C_I (1) x "
                               "seed (10) + C_E (2) x C_I (1) x seed (110) + C_E (1) x C_I (1) x "
                               "seed (10) + C_E (1) x C_I (1) x run.duration (1) x "
                               "outputs.dumps.interval (1) x seed (10) + C_E (1) x C_I (1) x "
                               "run.duration (1) x outputs.dumps.interval (1) x seed (10) + "
                               "C_I (1) x particles.start (1) x seed (10)")
    cases = {(ln.split("C_E=")[1].split()[0], ln.split("C_I=")[1].split()[0],
              int(ln.split("seed=")[1].split()[0]), ln.split()[0].count("_") > 2)
             for ln in lines[1:]}
    lattice = {(e, c, s) for e, c, s, other in cases if not other}
    assert sorted({s for e, c, s in lattice if c not in ("0", "0.1", "1")}) == list(range(1, 11))
    assert sorted({s for e, c, s in lattice if c == "0"}) == list(range(1, 6))
    assert sorted({s for e, c, s in lattice if c == "0.1" and e in ("0", "0.05")}) == \
        list(range(1, 131))
    assert sorted({s for e, c, s in lattice if c == "0.1" and e == "0.03"}) == list(range(1, 21))
    assert {(e, s) for e, c, s in lattice if c == "1"} == {("0", s) for s in range(1, 11)}
    ids = [ln.split()[0] for ln in lines[1:]]
    long = [i for i in ids if "duration2500" in i]
    assert long == [f"CE{e}_CI{c}_seed{s}_duration2500_interval10"
                    for e, c in (("0", "0.1"), ("0.05", "0.3")) for s in range(1, 11)]
    starts = [i for i in ids if i.endswith("_startrandom_directions")]
    assert len(starts) == 40 and {i.split("_")[1] for i in starts} == {"CI0.1"}
    # a --set narrows the extra sweeps (C_I = 0.1 only) or drops them; a video case of an
    # extra sweep (C_I = 0) stays a case of the scene
    at_05 = workflow("list", PAPER, "--protocol", "decisive", "--set", "C_I=0.5")
    assert at_05.returncode == 0, at_05.stderr
    assert at_05.stdout.splitlines()[0].split(": ")[1].startswith("40 cases")
    at_01 = workflow("list", PAPER, "--protocol", "decisive", "--set", "C_I=0.1,0.3",
                     "--set", "C_E=0")
    assert at_01.stdout.splitlines()[0].split(": ")[1].startswith("160 cases")
    paper = workflow("list", PAPER, "--protocol", "paper")
    assert paper.stdout.splitlines()[0].startswith("scene paper (preset none, protocol paper): "
                                                   "20 cases")
    bad = workflow("list", PAPER, "--protocol", "nope")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1
    assert all(w in bad.stderr for w in ("--protocol nope", "paper, decisive")), bad.stderr
    # a case run under one protocol and found cached under another says the newer one
    out = tmp_path / "OUT"
    one = ("--preset", "smoke", "--set", "C_E=0", "--set", "C_I=0.5", "--set", "seed=1",
           "--no-bars", "--out", str(out))
    first = workflow("run", PAPER, "--protocol", "paper", *one)
    assert first.returncode == 0, first.stderr
    summary = out / "CE0_CI0.5_seed1" / "summary.json"
    assert '"protocol": "paper"' in summary.read_text()
    again = workflow("run", PAPER, "--protocol", "decisive", *one)
    assert again.returncode == 0 and "1 cached, 0 to run" in again.stdout + again.stderr
    assert '"protocol": "decisive"' in summary.read_text()


def test_list_into_a_closed_pipe_prints_nothing_on_stderr():
    """`python -m workflow list ... | head -1`: the reader closes the pipe early."""
    proc = subprocess.run(
        f"'{sys.executable}' -m workflow list scenes/paper.toml --set seed=1,2,3,4,5,6,7,8 | head -1",
        shell=True, cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.stdout.startswith("scene paper")
    assert len(proc.stdout.splitlines()) == 1
    assert proc.stderr == ""


def test_interrupt_while_loading_a_scene_is_one_line(monkeypatch, capsys):
    """Ctrl-C while the scene loads (simulated: load_scene raises KeyboardInterrupt)."""
    import workflow.cli as cli

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "load_scene", interrupted)
    assert cli.main(["list", "scenes/paper.toml"]) == 130
    err = capsys.readouterr().err
    assert err == "interrupted\n"


def test_seed_offset_shifts_every_seed_of_the_protocol(tmp_path):
    """--seed-offset K: the same protocol on the block of seeds K + 1, K + 2, ...; case ids,
    the seeds the cases run and the video case follow; a bad K is one line."""
    base = workflow("list", PAPER, "--preset", "exact", "--protocol", "decisive")
    shifted = workflow("list", PAPER, "--preset", "exact", "--protocol", "decisive",
                       "--seed-offset", "1000")
    assert shifted.returncode == 0, shifted.stderr

    def seeds(run):
        return [int(ln.split("seed=")[1].split()[0]) for ln in run.stdout.splitlines()[1:]]
    assert len(seeds(base)) == len(seeds(shifted)) == 510
    assert seeds(shifted) == [s + 1000 for s in seeds(base)]
    ids = [ln.split()[0] for ln in shifted.stdout.splitlines()[1:]]
    assert ids[0] == "CE0_CI0.1_seed1001" and {"CE0_CI0_seed1001", "CE0.05_CI0.1_seed1130"} <= set(ids)
    # the rendered case runs the shifted seed: its data file's signs and the decision hash
    one = workflow("render", PAPER, "--preset", "exact", "--set", "C_E=0", "--set", "C_I=0.5",
                   "--set", "seed=3", "--seed-offset", "1000")
    assert one.returncode == 0, one.stderr
    same = workflow("render", PAPER, "--preset", "exact", "--set", "C_E=0", "--set", "C_I=0.5",
                    "--set", "seed=1003")
    assert one.stdout == same.stdout and "Case CE0_CI0.5_seed1003 " in one.stdout
    assert one.stdout != workflow("render", PAPER, "--preset", "exact", "--set", "C_E=0",
                                  "--set", "C_I=0.5", "--set", "seed=3").stdout
    for bad, say in (("-1", ("--seed-offset -1", ">= 0")),
                     ("x", ("--seed-offset", "'x'", "int")),
                     ("2000000000", ("--seed-offset 2000000000", "0 <= K <= 1000000000"))):
        run = workflow("list", PAPER, "--seed-offset", bad)
        assert run.returncode == 2 and run.stderr.count("\n") == 1, run.stderr
        assert all(w in run.stderr for w in say), run.stderr
