"""Rendered LAMMPS inputs against golden files, and what a scene derives (no LAMMPS).

The golden files in tests/golden/ are the inputs the templates must render for:
C_I = 0 (no pair style), C_E = 0 (no gravity fix), both on, and no dumps. After a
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

from workflow.render import derive, initial_state, prepare, render_data
from workflow.runner import piece_ends, split_final_run
from workflow.schema import load_scene

REPO = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).resolve().parent / "golden"
PAPER = REPO / "scenes" / "paper.toml"

GOLDEN_CASES = {
    # name: (scene, preset, --set values)
    "paper_CE0.03_CI0": (PAPER, "paper", [("C_E", 0.03), ("C_I", 0.0)]),
    "paper_CE0_CI0.5": (PAPER, "paper", [("C_E", 0.0), ("C_I", 0.5)]),
    "paper_CE0.05_CI0.5": (PAPER, "paper", [("C_E", 0.05), ("C_I", 0.5)]),
    "no_dumps_CE0.05_CI0.5": (GOLDEN / "no_dumps.toml", None, []),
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
    assert has("paper_CE0.05_CI0.5", "dump", "snapshots")
    for cmds in inputs.values():
        assert "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE" in \
            re.sub(r"\s+", " ", "\n".join(cmds))
        assert cmds[-1].split()[0] == "run"


def test_paper_scene_has_the_20_cases_of_figure_2_in_panel_order():
    cases = load_scene(PAPER, "paper").cases()
    assert len(cases) == 20
    pairs = [(c.scene.effects.gravity.C_E, c.scene.effects.collisions.C_I) for c in cases]
    # panels run down the columns: A-E are C_E = 0 with C_I rising (DESIGN.md 1)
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
    assert d.K == pytest.approx(1e6, rel=1e-12)  # DESIGN.md 1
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
