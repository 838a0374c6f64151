"""Rendered LAMMPS inputs against golden files, and what a scene derives (no LAMMPS).

The golden files in tests/golden/ are the inputs the templates must render for:
C_I = 0 (no pair style), C_E = 0 (no gravity fix), both on, no dumps, the
``exact`` preset (fix nve/subcycle instead of fix nve), shared seeds (the
``_shared`` files: the paper scene's inputs before it took seeds per case, which
a scene that keeps the default start and seeding still renders byte for byte)
and a jittered start. After a
deliberate change of the templates, regenerate them with
``WORKFLOW_UPDATE_GOLDEN=1 .venv/bin/python -m pytest tests/test_workflow_render.py``
and review the diff.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import pytest

from workflow.render import MOMENT_COLUMNS, SUBCYCLE_COLUMNS, derive, initial_state, prepare, render_data, \
    wall_columns
from workflow.runner import piece_ends, split_final_run
from workflow.schema import PRESETS, SceneError, describe_schema, load_scene, parse_sets

REPO = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).resolve().parent / "golden"
PAPER = REPO / "scenes" / "paper.toml"

GOLDEN_CASES = {
    # name: (scene, preset, --set values)
    "paper_CE0.03_CI0": (PAPER, "paper", [("C_E", 0.03), ("C_I", 0.0)]),
    "paper_CE0_CI0.5": (PAPER, "paper", [("C_E", 0.0), ("C_I", 0.5)]),
    "paper_CE0.05_CI0.5": (PAPER, "paper", [("C_E", 0.05), ("C_I", 0.5)]),
    "no_dumps_CE0.05_CI0.5": (GOLDEN / "no_dumps.toml", None, []),
    "paper_CE0.05_CI0.5_exact": (PAPER, "exact", [("C_E", 0.05), ("C_I", 0.5)]),
    # shared seeds and the lattice start: the inputs the paper scene rendered before it
    # took seeds per case, byte for byte
    "paper_CE0.05_CI0.5_shared": (PAPER, "paper", [("C_E", 0.05), ("C_I", 0.5),
                                                   ("particles.seeding", "shared")]),
    "paper_CE0.05_CI0.5_exact_shared": (PAPER, "exact", [("C_E", 0.05), ("C_I", 0.5),
                                                         ("particles.seeding", "shared")]),
    "paper_CE0.05_CI0.1_jittered_exact": (PAPER, "exact", [("C_E", 0.05), ("C_I", 0.1),
                                                           ("particles.start", "jittered")]),
}


def _one_case(scene, preset, sets):
    cases = load_scene(scene, preset, sets).cases()
    assert len(cases) == 1
    return cases[0]


@pytest.mark.parametrize("name", sorted(GOLDEN_CASES))
def test_rendered_input_matches_golden_file(name):
    case = _one_case(*GOLDEN_CASES[name])
    text = prepare(case).input_text
    path = GOLDEN / f"{name}.in.lammps"
    if os.environ.get("WORKFLOW_UPDATE_GOLDEN"):
        path.write_text(text)
    assert path.exists(), f"missing golden file {path}: run with WORKFLOW_UPDATE_GOLDEN=1"
    assert text == path.read_text(), f"rendered input differs from {path}"


def _commands(text: str) -> list[str]:
    return [ln.split("#", 1)[0].strip() for ln in text.splitlines()
            if ln.split("#", 1)[0].strip()]


def test_effects_that_are_off_leave_no_command():
    inputs = {name: _commands(prepare(_one_case(*args)).input_text)
              for name, args in GOLDEN_CASES.items()}
    styles = {name: [c.split()[0:4] for c in cmds] for name, cmds in inputs.items()}

    def has(name, *words):
        return any(s[: len(words)] == list(words) for s in styles[name])

    # C_I = 0: no pair computation at all; C_E = 0: no gravity; no dumps unless asked
    assert not any(c.startswith("pair_") for c in inputs["paper_CE0.03_CI0"])
    assert has("paper_CE0.03_CI0", "fix", "gravity", "all", "gravity")
    assert has("paper_CE0_CI0.5", "pair_style", "harmonic/stochastic")
    assert not any("gravity" in c for c in inputs["paper_CE0_CI0.5"])
    assert has("paper_CE0.05_CI0.5", "pair_style", "harmonic/stochastic")
    assert has("paper_CE0.05_CI0.5", "fix", "gravity", "all", "gravity")
    assert not any(c.startswith("dump") for c in inputs["no_dumps_CE0.05_CI0.5"])
    assert has("paper_CE0.05_CI0.5", "dump", "snapshots", "all", "custom")
    for cmds in inputs.values():
        assert "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE" in \
            re.sub(r"\s+", " ", "\n".join(cmds))
        assert cmds[-1].split()[0] == "run"


def test_paper_scene_has_the_20_cases_of_figure_2_in_panel_order():
    cases = load_scene(PAPER, "paper").cases()
    assert len(cases) == 20
    pairs = [(c.scene.effects.gravity.C_E, c.scene.effects.collisions.C_I) for c in cases]
    # panels run down the columns: A-E are C_E = 0 with C_I rising (doc/model.md 1)
    assert pairs[:5] == [(0.0, ci) for ci in (0.0, 0.1, 0.3, 0.5, 0.7)]
    assert pairs == [(ce, ci) for ce in (0.0, 0.01, 0.03, 0.05) for ci in (0.0, 0.1, 0.3, 0.5, 0.7)]
    assert cases[18].case_id == "CE0.05_CI0.5_seed1"
    assert len({c.case_id for c in cases}) == 20


def test_derived_values_are_the_papers():
    case = _one_case(PAPER, "paper", [("C_E", 0.05), ("C_I", 0.5)])
    d = derive(case.scene)
    assert d.N == 400
    assert d.r == 0.2
    assert d.g == pytest.approx(0.05 / 40, rel=1e-15)  # g = C_E v0^2 / (2 L)
    assert d.K == pytest.approx(1e6, rel=1e-12)  # doc/model.md 1
    assert d.delta_max == pytest.approx(0.002, rel=1e-12)
    assert d.steps == 50_000_000
    assert d.wall_every == 10_000
    assert (d.dump_first, d.dump_last, d.dump_every) == (25_000_000, 50_000_000, 100_000)
    # a given K instead of delta_max/r gives back delta_max from the same formula
    case_k = _one_case(GOLDEN / "no_dumps.toml", None,
                       [("effects.collisions.K", 4e6)])
    assert derive(case_k.scene).delta_max == pytest.approx(0.001, rel=1e-12)


def test_initial_state_is_the_grid_with_signed_v0_from_the_seed():
    case = _one_case(PAPER, "paper", [("C_E", 0.0), ("C_I", 0.0)])
    x, v = initial_state(case.scene)
    assert x.shape == (400, 3)
    spacing = np.diff(np.unique(x[:, 0]))
    assert np.allclose(spacing, 1.0) and x[:, 0].min() == 0.5 and x[:, 1].max() == 19.5
    assert len({tuple(p) for p in x[:, :2]}) == 400
    assert np.array_equal(np.abs(v[:, :2]), np.ones((400, 2))) and not v[:, 2].any()
    # random signs: about half positive, and the seed decides them
    assert 150 < (v[:, 0] > 0).sum() < 250
    other = _one_case(PAPER, "paper", [("C_E", 0.0), ("C_I", 0.0), ("seed", 2)])
    x2, v2 = initial_state(other.scene)
    assert np.array_equal(x, x2) and not np.array_equal(v, v2)
    assert np.array_equal(v, initial_state(case.scene)[1])


def test_data_file_mass_is_m_with_lammps_sphere_volume():
    case = _one_case(PAPER, "paper", [("C_E", 0.0), ("C_I", 0.0)])
    text = render_data(case)
    atoms = text.split("Atoms # sphere")[1].split("Velocities")[0].split()
    rows = np.array(atoms, dtype=float).reshape(-1, 7)
    assert rows.shape[0] == 400 and np.array_equal(rows[:, 0], np.arange(1, 401))
    diameter, density = rows[0, 2], rows[0, 3]
    mass = density * 4.0 / 3.0 * math.pi * (diameter / 2) ** 3
    assert mass == pytest.approx(1.0, rel=1e-14)


def test_run_is_split_into_pieces_that_end_at_the_run_end():
    text = prepare(_one_case(*GOLDEN_CASES["paper_CE0.05_CI0.5"])).input_text
    setup, steps = split_final_run(text)
    assert steps == 50_000_000 and "run" not in _commands(setup)[-1]
    ends = piece_ends(steps)
    assert ends[-1] == steps and len(ends) == 200 and ends == sorted(set(ends))
    assert piece_ends(5000) == list(range(500, 5001, 500))
    with pytest.raises(ValueError, match="not 'run N'"):
        split_final_run(text + "print done\n")


# ---------------------------------------------------------------------------
# run.integrator = "subcycle" (fix nve/subcycle)


def _words(text: str) -> list[str]:
    """The commands of an input, each with single spaces between its words."""
    return [" ".join(c.split()) for c in _commands(text)]


def test_exact_preset_is_the_papers_springs_and_time_in_steps_of_0_05():
    case = _one_case(*GOLDEN_CASES["paper_CE0.05_CI0.5_exact"])
    s, d = case.scene, derive(case.scene)
    assert (s.run.integrator, s.run.substeps, s.run.dt) == ("subcycle", 200, 0.05)
    assert d.K == pytest.approx(1e6, rel=1e-12) and d.delta_max == pytest.approx(0.002)
    assert d.subcycle and not d.adaptive
    # 500 time units in 10000 steps; rows every 0.1 and snapshots every 1.0 are whole steps
    assert (d.steps, d.wall_every) == (10_000, 2)
    assert (d.dump_first, d.dump_last, d.dump_every) == (5_000, 10_000, 20)
    assert d.wall_every * s.run.dt == pytest.approx(s.outputs.wall_interval, rel=1e-12)
    assert d.dump_every * s.run.dt == pytest.approx(s.outputs.dumps.interval, rel=1e-12)
    # a contact lasts t_c = pi sqrt(m / (2 K)) = 2.22e-3, a 22nd of a step: the Verlet
    # contact guard would refuse this dt; the encounter guard allows up to 0.05
    assert d.contact_time / s.run.dt == pytest.approx(0.04443, rel=1e-3)
    assert "run.integrator = subcycle" in describe_schema()
    assert "exact: run.integrator = subcycle, run.substeps = 200, run.dt = 0.05" in \
        describe_schema()


def test_subcycle_changes_only_the_integrator_and_adds_its_counts_to_the_rows():
    """The exact input against the same case under fix nve: the same commands but for
    the integrate block (its reason and the step-safety variable), the skin and five
    columns."""
    exact = prepare(_one_case(*GOLDEN_CASES["paper_CE0.05_CI0.5_exact"])).input_text
    verlet = prepare(_one_case(PAPER, "exact", [
        ("C_E", 0.05), ("C_I", 0.5), ("integrator", "verlet"),
        ("run.accept_coarse_contacts", True)])).input_text
    sub, ver = _words(exact), _words(verlet)
    assert "fix integrate all nve/subcycle substeps 200" in sub
    assert "fix integrate all nve" in ver and "fix integrate all nve" not in sub
    assert not any("nve/subcycle" in c for c in ver)
    extra_cols = ",".join(SUBCYCLE_COLUMNS)
    extra_row = " ".join(f"f_integrate[{k}]" for k in (1, 2, 5, 9, 10))

    def as_verlet(cmd: str) -> str:
        if cmd.startswith("fix wall_data"):
            return cmd.replace(" " + extra_row, "").replace("," + extra_cols, "")
        if cmd == "neighbor 1.4 bin":  # 7 r instead of 1.5 r (doc/fix_nve_subcycle.md)
            return "neighbor 0.3 bin"
        return cmd.replace("nve/subcycle substeps 200", "nve")

    expected = [c for c in ver]
    got = [as_verlet(c) for c in sub if not c.startswith("variable max_step_safety")]
    assert got == expected
    # the pair style takes its pairs from a cell list: no bins of a neighbor list
    assert not any(c.startswith("neigh_modify binsize") for c in sub)
    assert "variable max_step_safety equal f_integrate[8]" in sub
    # the block stands where fix nve stood: after the force fixes, before enforce2d
    i = sub.index("fix integrate all nve/subcycle substeps 200")
    assert sub[i - 1].startswith("fix_modify gravity") and sub[i + 2] == "fix flat all enforce2d"
    # the block says why, with the encounter-detection limit of this case
    assert "only keep every\n# encounter that reaches contact in the vicinity at a step end: " \
        "dt = 0.05 is at most\n# min(vicinity, 2 (vicinity - 1)) 2 r / (2 x 8 v0) = 0.05" in exact


def test_subcycle_wall_columns_only_when_it_integrates():
    walls = {"A": "xlo", "B": "xhi", "C": "ylo", "D": "yhi"}
    plain = wall_columns(walls, 2)
    # walls.csv of Verlet cases: the gas's columns, then the velocity moments
    assert plain[-10:] == ["encounters", "interacting", *MOMENT_COLUMNS]
    assert wall_columns(walls, 2, subcycle=True) == plain + [
        "contacts_resolved", "rk4_substeps", "wall_hits_resolved", "exact_contacts",
        "contacts_drawn_ahead"]
    exact = prepare(_one_case(*GOLDEN_CASES["paper_CE0.05_CI0.5_exact"])).input_text
    header = re.search(r'title2 "([^"]+)"', exact).group(1).split(",")
    assert header == wall_columns(walls, 2, subcycle=True)
    # fix ave/time writes the step by itself, then one column per value
    row = re.search(r'fix +wall_data all ave/time 1 1 \d+ (.+) file walls_raw.csv', exact)
    assert len(row.group(1).split()) == len(header) - 1


def test_subcycle_without_collisions_has_no_pair_style_and_no_dt_limit():
    # C_I = 0: no contact, so no encounter-detection limit (dt = 0.1 is twice it); the
    # step is run.free_flight_dt (the exact preset: 0.1, one row of walls.csv a step)
    case = _one_case(PAPER, "exact", [("C_E", 0.05), ("C_I", 0.0), ("dt", 0.1)])
    cmds = _words(prepare(case).input_text)
    assert not any(c.startswith("pair_") for c in cmds)
    assert "fix integrate all nve/subcycle substeps 200" in cmds
    assert case.scene.run.dt == 0.1 and derive(case.scene).steps == 5_000
    case = _one_case(PAPER, "exact", [("C_E", 0.05), ("C_I", 0.0), ("run.free_flight_dt", 0.05)])
    assert derive(case.scene).steps == 10_000
    # with collisions run.dt stands
    assert _one_case(PAPER, "exact", [("C_E", 0.05), ("C_I", 0.1)]).scene.run.dt == 0.05
    with pytest.raises(SceneError) as refused:
        _one_case(PAPER, "exact", [("C_E", 0.05), ("C_I", 0.1), ("dt", 0.1)])
    assert all(w in str(refused.value) for w in ("run.dt = 0.1", "run.dt <= 0.05")), refused.value
    # the limit follows vicinity, r and v0: min(3, 2 (3 - 1)) 2 (0.2) / (2 x 8 x 2) = 0.0375,
    # and min(1.5, 2 (1.5 - 1)) 2 (0.2) / (2 x 8 x 1) = 0.025
    wider = [("C_E", 0.0), ("C_I", 0.1), ("effects.collisions.vicinity", 3.0),
             ("particles.v0", 2.0)]
    assert _one_case(PAPER, "exact", wider + [("dt", 0.025)]).scene.run.dt == 0.025
    with pytest.raises(SceneError) as refused:
        _one_case(PAPER, "exact", wider + [("dt", 0.04)])
    assert all(w in str(refused.value) for w in ("run.dt <= 0.0375", "vicinity 3", "r = 0.2",
                                                 "v0 = 2")), refused.value
    narrow = [("C_E", 0.0), ("C_I", 0.1), ("effects.collisions.vicinity", 1.5)]
    assert _one_case(PAPER, "exact", narrow + [("dt", 0.025)]).scene.run.dt == 0.025
    with pytest.raises(SceneError) as refused:
        _one_case(PAPER, "exact", narrow + [("dt", 0.04)])
    assert all(w in str(refused.value) for w in ("run.dt <= 0.025", "vicinity 1.5")), refused.value


def test_subcycle_substeps_and_a_sweep_over_the_integrator():
    case = _one_case(PAPER, "exact", [("C_E", 0.0), ("C_I", 0.7), ("run.substeps", 400)])
    assert "fix integrate all nve/subcycle substeps 400" in _words(prepare(case).input_text)
    # --set integrator=verlet,subcycle sweeps; the case id ends in the integrator
    sweep = load_scene(PAPER, "paper", [("C_E", 0.05), ("C_I", 0.5)]
                       + parse_sets(["integrator=verlet,subcycle"])).cases()
    assert [c.case_id for c in sweep] == ["CE0.05_CI0.5_seed1_verlet",
                                          "CE0.05_CI0.5_seed1_subcycle"]
    assert [c.scene.run.integrator for c in sweep] == ["verlet", "subcycle"]
    # the paper's dt under subcycle: 1e-5 is far below the detection limit
    assert "nve/subcycle" in prepare(sweep[1]).input_text
    assert "nve/subcycle" not in prepare(sweep[0]).input_text


def test_subcycle_penetration_comes_from_the_fix_not_from_step_ends():
    case = _one_case(PAPER, "exact", [("C_E", 0.0), ("C_I", 0.5), ("outputs.penetration", True)])
    cmds = _words(prepare(case).input_text)
    assert "variable max_penetration equal f_integrate[7]" in cmds
    assert not any("pe/atom" in c for c in cmds)
    verlet = _one_case(PAPER, "paper", [("C_E", 0.0), ("C_I", 0.5), ("outputs.penetration", True)])
    assert any("pe/atom" in c for c in _words(prepare(verlet).input_text))


def test_the_verlet_contact_guard_does_not_apply_to_subcycle():
    # dt = 0.01 at K = 1e6 is 0.22 steps per contact: refused under Verlet
    with pytest.raises(SceneError, match="steps per contact"):
        _one_case(PAPER, "exact", [("C_E", 0.0), ("C_I", 0.5), ("integrator", "verlet")])
    case = _one_case(PAPER, "exact", [("C_E", 0.0), ("C_I", 0.5)])
    assert case.scene.run.integrator == "subcycle"
    assert PRESETS["exact"]["run.integrator"] == "subcycle"


def test_subcycle_counts_reach_walls_csv_and_summary_synthetic(tmp_path):
    """walls_raw.csv as the exact input would write it (synthetic numbers, no LAMMPS):
    walls.csv keeps the five counts as integers, summary.json their final values."""
    from workflow.files import read_table
    from workflow.results import summarize

    case = _one_case(GOLDEN / "no_dumps.toml", "exact", [("duration", 0.2)])
    rendered = prepare(case)
    d = rendered.derived
    assert d.subcycle and d.steps == 4 and d.wall_every == 2
    cols = wall_columns(d.walls, 2, subcycle=True)
    rows = []
    for k, step in enumerate((0, 2, 4)):
        values = {c: 0.0 for c in cols}
        values.update(step=step, time=step * 0.05, ke=400.0, etotal=400.0, encounters=3 * k,
                      interacting=k, contacts_resolved=k, rk4_substeps=200 * k,
                      wall_hits_resolved=7 * k, exact_contacts=k, contacts_drawn_ahead=0,
                      I_A=2.0 * k, hits_A=k)
        rows.append(",".join(repr(float(values[c])) for c in cols))
    (tmp_path / "walls_raw.csv").write_text(",".join(cols) + "\n" + "\n".join(rows) + "\n")
    summary = summarize(tmp_path, rendered, {"wall_seconds": 1.0, "max_step_safety": 0.31})
    header = (tmp_path / "walls.csv").read_text().splitlines()[0].split(",")
    assert header[-5:] == ["contacts_resolved", "rk4_substeps", "wall_hits_resolved",
                           "exact_contacts", "contacts_drawn_ahead"]
    last = (tmp_path / "walls.csv").read_text().splitlines()[-1].split(",")
    assert last[-5:] == ["2", "400", "14", "2", "0"]
    assert read_table(tmp_path / "walls.csv")["rk4_substeps"].tolist() == [0, 200, 400]
    assert summary["subcycle"] == {"contacts_resolved": 2, "rk4_substeps": 400,
                                   "wall_hits_resolved": 14, "exact_contacts": 2,
                                   "contacts_drawn_ahead": 0, "max_step_safety": 0.31}
    assert (summary["integrator"], summary["substeps"], summary["steps_per_contact"]) == \
        ("subcycle", 200, 200)


# ---------------------------------------------------------------------------
# particles.start and particles.seeding (doc/model.md 1)

NO_DUMPS = GOLDEN / "no_dumps.toml"  # a scene with neither key: lattice, shared seeds
CUBE = GOLDEN / "cube.toml"


def _pair_seed(text: str) -> int:
    (line,) = [c for c in _words(text) if c.startswith("pair_style")]
    return int(line.split()[3])


def _documented_case_seed(seed: int, C_E: float, C_I: float) -> int:
    """doc/model.md 1, written out again: 1 + (first 8 bytes of SHA-256("seed C_E C_I")
    mod 2^31 - 1)."""
    import hashlib
    digest = hashlib.sha256(f"{seed} {C_E!r} {C_I!r}".encode()).digest()
    return 1 + int.from_bytes(digest[:8], "big") % (2**31 - 1)


def test_shared_seeds_give_every_case_the_same_start_and_the_seed_itself():
    cases = load_scene(NO_DUMPS, None, [("C_E", [0.0, 0.05]), ("C_I", [0.1, 0.5]),
                                        ("seed", 3)]).cases()
    assert len(cases) == 4 and {c.scene.particles.seeding for c in cases} == {"shared"}
    rendered = [prepare(c) for c in cases]
    # one initial state for every case (the first line names the case)
    assert len({r.data_text.split("\n", 1)[1] for r in rendered}) == 1
    assert {_pair_seed(r.input_text) for r in rendered} == {3}
    assert "default_rng(3)" in rendered[0].data_text.splitlines()[0]
    # the default start and seeding add nothing to the input
    assert "#   start  " not in rendered[0].input_text and "per case" not in rendered[0].input_text


def test_per_case_seeds_differ_between_cases_and_follow_the_documented_hash():
    sets = [("C_E", [0.0, 0.01, 0.03, 0.05]), ("C_I", [0.0, 0.1, 0.3, 0.5, 0.7]), ("seed", 1)]
    cases = load_scene(PAPER, "exact", sets).cases()
    assert {c.scene.particles.seeding for c in cases} == {"per_case"}  # the paper scene's
    seeds = {}
    for c in cases:
        ce, ci = c.scene.effects.gravity.C_E, c.scene.effects.collisions.C_I
        r = prepare(c)
        seeds[(ce, ci)] = _documented_case_seed(1, ce, ci)
        assert f"default_rng({seeds[(ce, ci)]})" in r.data_text.splitlines()[0]
        if ci > 0:
            assert _pair_seed(r.input_text) == seeds[(ce, ci)]
        assert f"seed 1 -> {seeds[(ce, ci)]} here" in r.input_text
    assert len(set(seeds.values())) == 20 and 1 not in seeds.values()
    assert all(1 <= s <= 2**31 - 1 for s in seeds.values())
    # 20 cases, 20 initial states
    states = {initial_state(c.scene)[1].tobytes() for c in cases}
    assert len(states) == 20
    # an integer C_E is the float it parses to: the same case, the same seed
    case = _one_case(PAPER, "exact", [("C_E", 0), ("C_I", 0.1), ("seed", 1)])
    assert _pair_seed(prepare(case).input_text) == seeds[(0.0, 0.1)]


def test_per_case_seed_ignores_dt_stiffness_integrator_and_preset():
    """What the accuracy study varies at one (seed, C_E, C_I) keeps its initial state and
    draws (the pairing of its comparisons)."""
    base = [("C_E", 0.05), ("C_I", 0.7), ("seed", 4)]
    variants = [("paper", []), ("exact", []), ("fast", []),
                ("paper", [("dt", 2e-5)]),
                ("paper", [("effects.collisions.delta_max_over_r", 0.05)]),
                ("exact", [("run.substeps", 50)]),
                ("paper", [("run.integrator", "subcycle"), ("dt", 0.01)])]
    rendered = [prepare(_one_case(PAPER, preset, base + extra)) for preset, extra in variants]
    assert len({r.data_text.split("\n", 1)[1] for r in rendered}) == 1
    assert {_pair_seed(r.input_text) for r in rendered} == {_documented_case_seed(4, 0.05, 0.7)}
    assert len({r.input_text for r in rendered}) == len(variants)  # the settings do differ
    # the seed itself does enter: seed 5 is another state
    other = prepare(_one_case(PAPER, "paper", [("C_E", 0.05), ("C_I", 0.7), ("seed", 5)]))
    assert other.data_text.split("\n", 1)[1] != rendered[0].data_text.split("\n", 1)[1]


def _min_pair_distance(x: np.ndarray) -> float:
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    return float(d.min())


def test_jittered_start_is_the_lattice_displaced_inside_the_walls_and_the_vicinity():
    sets = [("C_E", 0.0), ("C_I", 0.1), ("particles.start", "jittered"),
            ("particles.jitter", 0.0999)]
    case = _one_case(PAPER, "exact", sets)
    x, v = initial_state(case.scene)
    lattice = _one_case(PAPER, "exact", sets[:2])
    x0, v0 = initial_state(lattice.scene)
    # the lattice's velocities (the same draws of the signs), positions displaced
    assert np.array_equal(v, v0)
    disp = x - x0
    assert not disp[:, 2].any()
    rho = np.linalg.norm(disp[:, :2], axis=1)
    assert 0 < rho.min() and rho.max() <= 0.0999
    # uniform in the disc: rho^2 / j^2 is uniform on [0, 1], mean 1/2 with sd of the
    # mean sqrt(1/12 / 400) = 0.014; 5 sd margin
    assert abs(np.mean((rho / 0.0999) ** 2) - 0.5) < 0.072
    # isotropic: the mean direction is near 0 (sd of each component sqrt(1/2 / 400))
    unit = disp[:, :2] / rho[:, None]
    assert np.all(np.abs(unit.mean(axis=0)) < 5 * math.sqrt(0.5 / 400))
    # no pair within the vicinity 2 (r_i + r_j) = 0.8, no sphere within r = 0.2 of a wall
    assert 0.8 < _min_pair_distance(x[:, :2]) < 1.0
    assert x[:, :2].min() > 0.2 and x[:, :2].max() < 19.8
    # deterministic: the same case renders the same data file; another seed another one
    assert render_data(case) == render_data(_one_case(PAPER, "exact", sets))
    x2, _ = initial_state(_one_case(PAPER, "exact", sets + [("seed", 2)]).scene)
    assert not np.array_equal(x, x2)
    # the default jitter is 0.01 of the spacing, and the data file says so
    default = _one_case(PAPER, "exact", sets[:3])
    xd, _ = initial_state(default.scene)
    assert 0 < np.linalg.norm(xd - x0, axis=1).max() <= 0.01
    assert "jittered by up to 0.01" in render_data(default).splitlines()[0]
    assert "disc of radius 0.01" in prepare(default).input_text


def test_random_directions_keep_the_lattice_speed_and_energy():
    sets = [("C_E", 0.05), ("C_I", 0.1), ("particles.start", "random_directions")]
    case = _one_case(PAPER, "exact", sets)
    x, v = initial_state(case.scene)
    x0, v0 = initial_state(_one_case(PAPER, "exact", sets[:2]).scene)
    assert np.array_equal(x, x0) and not v[:, 2].any()
    speed = np.linalg.norm(v[:, :2], axis=1)
    assert np.allclose(speed, math.sqrt(2), rtol=1e-14, atol=0)
    # the kinetic energy is the lattice's, N d m v0^2 / 2 = 400, to round-off
    assert 0.5 * np.sum(v**2) == pytest.approx(0.5 * np.sum(v0**2), rel=1e-13)
    assert 0.5 * np.sum(v0**2) == 400.0
    # directions uniform on the circle: v_x^2 / |v|^2 = cos^2 has mean 1/2 and sd
    # 1 / sqrt(8) per particle; not the lattice's +-1 components
    cos2 = v[:, 0] ** 2 / speed**2
    assert abs(cos2.mean() - 0.5) < 5 / math.sqrt(8 * 400)
    assert np.sum(np.isclose(np.abs(v[:, 0]), 1.0, atol=1e-3)) < 20
    assert render_data(case) == render_data(_one_case(PAPER, "exact", sets))
    assert "velocity directions from numpy" in render_data(case).splitlines()[0]
    # in 3D the speed is sqrt(3) v0
    (cube,) = load_scene(CUBE, None, [("particles.start", "random_directions")]).cases()
    _, v3 = initial_state(cube.scene)
    assert np.allclose(np.linalg.norm(v3, axis=1), math.sqrt(3), rtol=1e-14, atol=0)


def test_jittered_start_in_3d_stays_in_its_ball():
    (cube,) = load_scene(CUBE, None, [("particles.start", "jittered"),
                                      ("particles.jitter", 0.5)]).cases()
    (lattice,) = load_scene(CUBE, None, []).cases()
    x, _ = initial_state(cube.scene)
    x0, _ = initial_state(lattice.scene)
    rho = np.linalg.norm(x - x0, axis=1)
    assert rho.max() <= 0.5 and np.all(np.abs(x - x0).max(axis=0) > 0.2)  # all three axes
    # spacing 2, vicinity 2 x 0.4: neighbours stay beyond 0.8, spheres off the walls
    assert _min_pair_distance(x) > 0.8 and x.min() > 0.2 and x.max() < 9.8
    assert "ball of radius 0.5" in prepare(cube).input_text


def test_summary_parameters_record_the_start_and_the_seed_used():
    from workflow.results import parameters
    case = _one_case(PAPER, "exact", [("C_E", 0.03), ("C_I", 0.3), ("seed", 7),
                                      ("particles.start", "jittered")])
    p = parameters(case, prepare(case))
    assert (p["seed"], p["start"], p["jitter"], p["seeding"]) == (7, "jittered", 0.01,
                                                                  "per_case")
    assert p["case_seed"] == _documented_case_seed(7, 0.03, 0.3)
    shared = _one_case(NO_DUMPS, None, [("seed", 7)])
    q = parameters(shared, prepare(shared))
    assert (q["start"], q["jitter"], q["seeding"], q["case_seed"]) == ("lattice", None,
                                                                       "shared", 7)
