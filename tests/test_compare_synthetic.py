"""python -m analysis compare on synthetic analysed folders (no LAMMPS): Welch per quantity."""

from __future__ import annotations

import json

import numpy as np
import pytest

from analysis.__main__ import main
from analysis.compare import compare, family_agrees


def _fake_out(root, shift=0.0, seeds=5, rng_seed=0):
    """Case folders (summary.json, analysis.json) for two settings; P_B shifted by `shift`."""
    rng = np.random.default_rng(rng_seed)
    for ci in (0.3, 0.7):
        for seed in range(1, seeds + 1):
            pa = 1.1 + 0.01 * rng.standard_normal()
            pb = pa + 0.025 + shift + 0.01 * rng.standard_normal()
            record = {"status": "completed", "C_E": 0.05, "C_I": ci, "seed": seed,
                      "delta_p": pb - pa}
            s = {"pressure_steady": {"A": pa, "B": pb},
                 "mb": {"kT": 1.0 + 0.01 * rng.standard_normal(),
                        "r2": 0.997 + 0.001 * rng.standard_normal()},
                 "interacting_fraction": ci * ci + 0.002 * rng.standard_normal()}
            case = root / f"CE0.05_CI{ci:g}_seed{seed}"
            case.mkdir(parents=True)
            (case / "summary.json").write_text(json.dumps(record))
            (case / "analysis.json").write_text(json.dumps(s))
    return root


def test_synthetic_same_distribution_agrees(tmp_path):
    a = _fake_out(tmp_path / "a", rng_seed=1)
    b = _fake_out(tmp_path / "b", rng_seed=2)
    rows = compare(a, b)
    assert len(rows) == 12  # 6 quantities x 2 settings
    assert family_agrees(rows)
    assert main(["compare", str(a), str(b), "--csv", str(tmp_path / "c.csv")]) == 0
    assert len((tmp_path / "c.csv").read_text().splitlines()) == 13


def test_synthetic_shifted_pressure_is_found(tmp_path, capsys):
    a = _fake_out(tmp_path / "a", rng_seed=1)
    b = _fake_out(tmp_path / "b", shift=0.2, rng_seed=2)
    rows = compare(a, b)
    shifted = [r for r in rows if r.label in ("P_B", "P_B - P_A")]
    assert shifted and not any(r.agrees for r in shifted)
    assert all(r.diff == pytest.approx(-0.2, abs=0.03) for r in shifted)
    assert main(["compare", str(a), str(b)]) == 1
    assert "DIFFERENT" in capsys.readouterr().out


def test_synthetic_unanalysed_folder_is_one_line_error(tmp_path, capsys):
    a = _fake_out(tmp_path / "a")
    raw = tmp_path / "raw" / "case"
    raw.mkdir(parents=True)
    (raw / "summary.json").write_text(json.dumps({"status": "completed", "C_E": 0, "C_I": 0}))
    assert main(["compare", str(a), str(tmp_path / "raw")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("analysis compare:") and "not analysed" in err and "\n" not in err
