"""The report's section 'What belongs to the start' on synthetic groups (no LAMMPS): two starts
at C_I = 0.1, one whose R^2 differs and whose pressure range does not."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from analysis.case import CaseResult
from analysis.ensemble import Group, group_key
from report.start_effect import start_blocks


def case(C_E, C_I, seed, start, r2, rng):
    summary = {"case_id": f"CE{C_E:g}_CI{C_I:g}_seed{seed}_{start}", "seed": seed, "C_E": C_E,
               "C_I": C_I, "start": start, "scene": "paper", "preset": "exact", "N": 400,
               "L": 20.0, "r": 0.2, "m": 1.0, "v0": 1.0, "dt": 0.05, "duration": 500.0,
               "K": 1e6, "dimension": 2,
               "mb": {"r2": r2 + 0.002 * rng.standard_normal()},
               "running_range": 0.025 + 0.002 * rng.standard_normal()}
    return CaseResult(Path(summary["case_id"]), summary, SimpleNamespace(), SimpleNamespace(),
                      (250.0, 500.0))


def groups(cases):
    """The cases grouped as the analysis groups them (its group keys, which hold the start)."""
    by = {}
    for c in cases:
        by.setdefault(group_key(c), []).append(c)
    return [Group(m[0].C_E, m[0].C_I, m) for m in by.values()]


def test_start_section_says_which_effect_belongs_to_the_start_synthetic():
    rng = np.random.default_rng(3)
    cases = []
    for ce in (0.0, 0.05):
        for seed in range(1, 21):
            cases.append(case(ce, 0.1, seed, "lattice", 0.965 + 0.1 * ce, rng))
            cases.append(case(ce, 0.1, seed, "random_directions", 0.98, rng))
            cases.append(case(ce, 0.7, seed, "lattice", 0.999, rng))
    blocks = start_blocks(groups(cases))
    assert blocks[0] == ("h", 2, "What belongs to the start (C_I = 0.1)")
    table = next(b for b in blocks if b[0] == "table")
    assert [r[0] for r in table[2]] == ["lattice"] * 2 + ["random_directions"] * 2
    lines = next(b for b in blocks if b[0] == "list")[1]
    # the lattice's R^2 rises by 0.005 over C_E 0-0.05, the other start's not at all
    assert lines[0].startswith("lattice start: R^2 change over C_E 0-0.05 = 0.005")
    r2 = next(ln for ln in lines if ln.startswith("the R^2 of v_x"))
    assert "excluding 0 at 2 of them: the start makes it" in r2, r2
    rng_line = next(ln for ln in lines if ln.startswith("the running-pressure range"))
    assert "excluding 0 at 0 of them: it belongs to the gas" in rng_line, rng_line
    # one start only: no section
    assert start_blocks(groups([c for c in cases if c.summary["start"] == "lattice"])) == []
