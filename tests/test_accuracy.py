"""The contact guard (at least 10 steps per contact), adaptive stepping, and ``python -m studies accuracy --quick``.

The guard and the schema are checked through the CLI (no LAMMPS until a case
runs); adaptive stepping and the study run the real LAMMPS and plugin. The
recommendation rule has a unit test on synthetic rows (named so).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from studies.accuracy import (COLUMNS, PLANS, REFERENCE, Setting, _scene_file, _whole_multiple,
                              cases_for, long_settings, per_setting, recommend, tier_cases)
from workflow.render import prepare
from workflow.lammpstrj import read_dump
from workflow.files import read_table
from workflow.schema import load_scene

REPO = Path(__file__).resolve().parent.parent
TWO_CASES = REPO / "tests" / "golden" / "two_cases.toml"
NO_DUMPS = REPO / "tests" / "golden" / "no_dumps.toml"
# t_c = pi sqrt(m / (2 K)) at the paper's K = 1e6, m = 1 (doc/model.md 1)
T_C = math.pi * math.sqrt(1.0 / 2e6)


def workflow(*args, timeout=240):
    return subprocess.run([sys.executable, "-m", "workflow", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def study(*args, timeout=240):
    return subprocess.run([sys.executable, "-m", "studies", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


COARSE = ["--set", "dt=5e-4", "--set", "duration=0.5", "--set", "outputs.wall_interval=0.05",
          "--set", "outputs.dumps.interval=0.05", "--set", "C_I=0.5"]


def test_guard_refuses_a_dt_of_fewer_than_10_steps_per_contact():
    result = workflow("list", TWO_CASES, *COARSE)
    assert result.returncode == 2, result.stdout
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    # dt = 5e-4 at K = 1e6: t_c = 2.2214e-3, 4.44 steps per contact
    assert "run.dt = 0.0005 gives 4.44 steps per contact" in result.stderr
    assert f"t_c = pi sqrt(m / (2 K)) = {T_C:.4g} at K = 1e+06" in result.stderr
    assert f"allowed run.dt <= {T_C / 10:.3g}" in result.stderr
    assert "run.accept_coarse_contacts = true" in result.stderr
    assert result.stdout == ""
    # without collisions there is no contact to resolve
    no_contacts = workflow("list", TWO_CASES, *COARSE[:-2], "--set", "C_I=0")
    assert no_contacts.returncode == 0, no_contacts.stderr
    # an adaptive run can begin a contact on its longest step: the guard counts that one
    adaptive = workflow("list", TWO_CASES, "--set", "C_I=0.5", "--set", "dt=1e-5",
                        "--set", "run.adaptive.dt_max=5e-4")
    assert adaptive.returncode == 2
    assert all(w in adaptive.stderr for w in ("run.adaptive.dt_max", "0.0005", "4.44 steps")), \
        adaptive.stderr


@pytest.mark.lammps
def test_guard_accepts_the_coarse_dt_with_the_flag_and_the_case_runs(tmp_path):
    out = tmp_path / "OUT"
    result = workflow("run", TWO_CASES, *COARSE, "--set", "run.accept_coarse_contacts=true",
                      "--out", out, "--no-bars")
    assert result.returncode == 0, result.stdout + result.stderr
    data = json.loads((out / "CE0.05_CI0.5_seed1" / "summary.json").read_text())
    assert data["status"] == "completed" and data["steps"] == 1000
    assert data["contact_time"] == pytest.approx(T_C, rel=1e-12)
    assert data["steps_per_contact"] == pytest.approx(T_C / 5e-4, rel=1e-12)
    assert data["momentum_residual"] <= 1e-9 and sum(data["hits"].values()) > 0
    # contacts happened, each resolved by about 4 steps
    assert data["interacting_encounters"] > 10


def test_adaptive_block_is_rendered_only_when_asked():
    plain = prepare(load_scene(NO_DUMPS).cases()[0]).input_text
    assert "dt/reset" not in plain and "halt" not in plain and "every/time" not in plain
    scene = load_scene(TWO_CASES, "smoke", [("C_I", 0.5), ("dt", 1e-6),
                                            ("run.adaptive.dt_max", 2e-4),
                                            ("run.adaptive.emax", 0.05)])
    text = prepare(scene.cases()[0]).input_text
    assert "fix             adapt all dt/reset 1 1e-06 0.0002 0.0002 emax 0.05 units box" in text
    assert "fix             end_of_run all halt 50 v_time_left <= 0.0" in text
    assert "every/time 0.05 skip v_dump_skip" in text and "every v_dump_next" not in text
    # the run command is an upper bound: duration / dt_min and one row
    assert text.rstrip().splitlines()[-1].split() == ["run", str(500_000 + 50)]


@pytest.fixture(scope="module")
def adaptive_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("adaptive") / "OUT"
    # C_I = 1: every encounter interacts; the energy bound emax shortens the
    # steps in contacts, dt_max = t_c / 10 bounds those of free flight
    result = workflow("run", TWO_CASES, "--preset", "smoke", "--set", "C_I=1",
                      "--set", "C_E=0,0.05", "--set", "dt=1e-6", "--set", "duration=1",
                      "--set", "run.adaptive.dt_max=2.2e-4", "--set", "run.adaptive.xmax=2e-3",
                      "--set", "run.adaptive.emax=0.05", "--set", "outputs.dumps.interval=0.05",
                      "--out", out, "--no-bars", "--jobs", "2")
    assert result.returncode == 0, result.stdout + result.stderr
    return out


@pytest.mark.lammps
def test_adaptive_steps_are_shorter_in_contacts_than_in_free_flight(adaptive_out):
    case = adaptive_out / "CE0_CI1_seed1"
    walls = read_table(case / "walls.csv")
    # without gravity pe is the springs' energy only: pe > 0 means a contact is on
    contact = walls["pe"] > 0
    free = ~contact
    assert contact.sum() >= 10 and free.sum() >= 10
    dt_contact, dt_free = np.median(walls["dt"][contact]), np.median(walls["dt"][free])
    # free flight: the longest step, dt_max (xmax / v is longer at speeds below 9)
    assert dt_free == pytest.approx(2.2e-4, rel=1e-12)
    assert dt_contact < 0.5 * dt_free
    assert walls["dt"].min() >= 1e-6 and walls["dt"].max() <= 2.2e-4 * (1 + 1e-12)
    data = json.loads((case / "summary.json").read_text())
    assert data["interacting_encounters"] == data["encounters"] > 100
    # the run took more steps than free flight alone would (duration / dt_max)
    assert data["steps"] > 1.0 / 2.2e-4 and data["end_time"] == walls["time"][-1] >= 1.0


@pytest.mark.lammps
def test_adaptive_walls_times_are_lammps_times_and_agree_with_the_dump(adaptive_out):
    case = adaptive_out / "CE0.05_CI1_seed1"
    walls = read_table(case / "walls.csv")
    raw = read_table(case / "walls_raw.csv")
    t, steps = walls["time"], walls["step"]
    assert np.array_equal(t, raw["time"]) and not np.allclose(t, steps * 1e-6)
    # rows every round(0.01 / dt_max) = 45 steps; the last at or after the duration
    assert np.all(np.diff(steps) == 45) and 1.0 <= t[-1] < 1.0 + 45 * 2.2e-4
    # the time between rows is the sum of the steps: between 45 dt_min and 45 dt_max
    assert np.all(np.diff(t) <= 45 * 2.2e-4 * (1 + 1e-12)) and np.all(np.diff(t) > 0)
    # the momentum identity of doc/model.md 2 weighs gravity's impulse N m g t with these
    # times: a wrong time would break it
    data = json.loads((case / "summary.json").read_text())
    assert data["momentum_residual"] <= 1e-9 and walls["hits_A"][-1] > 0
    lhs = walls["I_B"] - walls["I_A"]
    rhs = 400 * data["g"] * t - (walls["px"] - walls["px"][0])
    assert np.max(np.abs(lhs - rhs)) <= 1e-9 * np.max(walls["I_A"] + walls["I_B"])
    # snapshots on the first step at or after each multiple of 0.05 in [0.5, 1]
    dump = read_dump(case / "dump.lammpstrj")
    assert dump.has_written_time
    frame_t, frame_s = dump.times, dump.steps
    targets = 0.5 + 0.05 * np.arange(11)
    assert len(frame_t) == 11
    assert np.all(frame_t >= targets - 1e-9) and np.all(frame_t - targets < 2.2e-4)
    # a frame lies between the rows around its step, in step and in time
    for s, ft in zip(frame_s, frame_t):
        i = np.searchsorted(steps, s, side="right") - 1
        assert steps[i] <= s and t[i] <= ft
        if steps[i] == s:
            assert ft == pytest.approx(t[i], rel=1e-14)
        elif i + 1 < len(t):
            assert ft < t[i + 1]
            assert (s - steps[i]) * 1e-6 <= ft - t[i] <= (s - steps[i]) * 2.2e-4 * (1 + 1e-9)


def test_recommendation_rule_on_synthetic_rows():
    def row(label, steps, energy, r2_ok=True, dp_ok=True, delta=0.01, tested=True):
        return {"setting": label, "adaptive": False, "dt": 1.0 / steps, "dt_max": 1.0 / steps,
                "delta_max_over_r": delta, "K": 1.0, "steps_per_contact": 10.0,
                "steps_per_time": steps, "wall_seconds_per_time": steps * 1e-5,
                "energy_rel_error": energy, "max_penetration_over_r": 0.01,
                "energy_ok": energy <= 1e-4, "r2_ok": r2_ok if tested else None,
                "delta_p_ok": dp_ok if tested else None, "r2_diff": 0.0}
    rows = [row("ref", 1e5, 1e-6), row("cheap_bad_energy", 1e3, 1e-3),
            row("cheap_bad_r2", 2e3, 1e-5, r2_ok=False), row("untested", 3e3, 1e-5, tested=False),
            row("soft", 5e3, 1e-5, delta=0.1), row("stiff", 5e3, 1e-5, delta=0.01),
            row("dearer", 1e4, 1e-5)]
    summary = per_setting(rows)
    assert [s["setting"] for s in summary][:3] == ["cheap_bad_energy", "cheap_bad_r2", "untested"]
    # equal cost: the stiffer spring (the paper's contact) first
    assert recommend(summary)["setting"] == "stiff"
    assert not any(s["passes"] for s in summary[:3])


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("accuracy") / "acc"
    result = study("accuracy", "--quick", "--out", out, "--no-bars", timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr[-3000:]
    with (out / "accuracy.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return out, rows, result.stdout


@pytest.mark.lammps
def test_accuracy_quick_writes_the_table_the_plot_and_a_recommendation(quick):
    out, rows, stdout = quick
    assert list(rows[0]) == COLUMNS
    # 3 dt x 2 stiffnesses + 2 adaptive + 1 fix nve/subcycle, each for C_I = 0, 0.1, 0.7
    # at C_E = 0.05
    assert len(rows) == 9 * 3
    assert {(r["C_E"], r["C_I"]) for r in rows} == {("0.05", "0"), ("0.05", "0.1"), ("0.05", "0.7")}
    for name in ("accuracy.png", "accuracy.svg", "accuracy.md", "accuracy.json"):
        assert (out / name).stat().st_size > 1000
    data = json.loads((out / "accuracy.json").read_text())
    assert data["ran"]["short"]["failed"] == [] and data["ran"]["long"]["failed"] == []
    chosen = data["chosen"]
    assert chosen is not None and chosen["passes"] and f"recommended: {chosen['setting']}" in stdout
    # the rule: no Verlet setting with fewer steps per time unit passes (fix
    # nve/subcycle's settings are measured beside it: test_..._subcycle_rows_...)
    cheaper = [s for s in data["settings"] if s["steps_per_time"] < chosen["steps_per_time"]
               and s["integrator"] == "verlet"]
    assert not any(s["passes"] for s in cheaper)
    assert "| dt1e-05_d0.01 | 0.7 |" in (out / "accuracy.md").read_text()


@pytest.mark.lammps
def test_accuracy_quick_numbers_are_sane(quick):
    _, rows, _ = quick
    rows = [dict(r) for r in rows]  # the fixture's rows stay strings for the other tests
    for r in rows:
        for k, v in r.items():
            if k not in ("setting", "adaptive", "energy_ok", "r2_ok", "delta_p_ok", "integrator"):
                r[k] = float(v) if v != "" else math.nan
    by = {(r["setting"], r["C_I"]): r for r in rows}
    for r in rows:
        # K from delta_max = (delta_max / r) r, r = 0.2, v_rel = 2 sqrt(2) (doc/model.md 1)
        K = 8.0 / (2 * (r["delta_max_over_r"] * 0.2) ** 2)
        assert r["K"] == pytest.approx(K, rel=1e-5)
        t_c = math.pi * math.sqrt(1.0 / (2 * K))
        assert r["contact_time"] == pytest.approx(t_c, rel=1e-5)
        assert r["momentum_residual"] <= 1e-9
        if r["integrator"] == "subcycle":
            # a contact is resolved in the sub-steps; measured: sub-steps per contact
            assert r["steps_per_contact"] == r["substeps"] == 200
            assert r["steps_per_time"] == pytest.approx(1.0 / r["dt"], rel=1e-9)
            assert r["max_step_safety"] < 1
            if r["C_I"] == 0.7:  # (at C_I = 0.1 no contact in half a time unit)
                # RK4 sub-steps over all contacts: a contact solved exactly takes none, one
                # sub-stepped about 200 (up to 1.5 x 200 with its entry and exit located)
                assert 0.05 * 200 <= r["steps_per_contact_mean"] <= 1.5 * 200
                assert 0 < r["max_step_safety"] and r["rk4_substeps_per_time"] > 0
            continue
        assert r["integrator"] == "verlet" and math.isnan(r["substeps"])
        assert r["steps_per_contact"] == pytest.approx(t_c / r["dt_max"], rel=1e-5)
        if r["adaptive"] == "false":
            assert r["steps_per_time"] == pytest.approx(1.0 / r["dt"], rel=1e-9)
            assert r["steps_per_contact_mean"] == pytest.approx(r["steps_per_contact"], rel=1e-9)
        else:
            # some steps are shorter than the longest
            assert r["steps_per_time"] >= 1.0 / r["dt_max"] * (1 - 1e-9)
        if r["C_I"] == 0.7:
            # an encounter interacts with probability C_I^2 = 0.49 (4 sigma binomial bound)
            n = r["encounters"]
            assert n > 200 and abs(r["interacting_fraction"] - 0.49) <= 4 * math.sqrt(0.25 / n)
            # head-on contacts at the initial speeds reach delta_max; coarse steps overshoot
            assert 0.5 <= r["max_penetration_over_delta_max"] <= 1.5
    # the energy error grows with dt at each stiffness (Verlet: about dt^2)
    for delta in ("0.01", "0.1"):
        errors = [by[(f"dt{dt}_d{delta}", 0.7)]["energy_rel_error"] for dt in ("1e-05", "0.0001", "0.0005")]
        assert errors[0] < errors[1] < errors[2], (delta, errors)
        assert errors[2] / errors[1] > 5  # 25 for dt^2
    # the same dt resolves a softer contact better: t_c grows as 1 / sqrt(K)
    assert by[("dt0.0001_d0.1", 0.7)]["energy_rel_error"] < \
        by[("dt0.0001_d0.01", 0.7)]["energy_rel_error"] / 10
    ref = by[("dt1e-05_d0.01", 0.7)]
    assert ref["r2_diff"] == 0 and ref["kT_rel_diff"] == 0 and ref["energy_ok"] == "true"
    assert ref["long_seeds"] == 2 and np.isfinite(ref["r2"]) and np.isfinite(ref["kT"])
    assert ref["delta_p_ci_lo"] <= ref["delta_p"] <= ref["delta_p_ci_hi"]


@pytest.mark.lammps
def test_accuracy_quick_subcycle_rows_beside_the_verlet_ones(quick):
    out, rows, stdout = quick
    sub = [r for r in rows if r["integrator"] == "subcycle"]
    assert [r["setting"] for r in sub] == ["subcycle200-dt0.01_d0.01"] * 3
    assert {r["C_I"] for r in sub} == {"0", "0.1", "0.7"}
    for r in sub:
        # the paper's springs with contacts resolved inside the step: the energy is kept
        # to round-off over the run, and each subcycle setting has a long run
        assert float(r["energy_rel_error"]) < 1e-8 and float(r["energy_rel_error_long"]) < 1e-8
        assert r["K"] == "1e+06" and r["long_seeds"] == "2" and r["r2_diff"] != ""
    top = next(r for r in sub if r["C_I"] == "0.7")
    n = float(top["encounters"])
    assert abs(float(top["interacting_fraction"]) - 0.49) <= 4 * math.sqrt(0.25 / n)
    assert 0.5 <= float(top["max_penetration_over_delta_max"]) <= 1.5
    # the recommendation (the fast preset) is a Verlet setting, and the same as the
    # study's Verlet rows alone give
    data = json.loads((out / "accuracy.json").read_text())
    assert data["chosen"]["integrator"] == "verlet"
    verlet = [s for s in data["settings"] if s["integrator"] == "verlet"]
    assert recommend(verlet)["setting"] == data["chosen"]["setting"]
    assert "fix nve/subcycle (beside the recommendation, not in it): 1 settings" in stdout
    assert "| subcycle200-dt0.01_d0.01 | 0.7 |" in (out / "accuracy.md").read_text()


def test_subcycle_cases_of_the_study():
    scene_file = _scene_file(None, [])
    plan = PLANS["default"]
    for dt, rows_every in ((0.005, 0.05), (0.01, 0.05), (0.02, 0.1)):
        setting = Setting(dt, 0.01, substeps=400)
        assert setting.label == f"subcycle400-dt{dt:g}_d0.01" and not setting.is_reference
        for tier in (plan.short, plan.long):
            cases = cases_for(scene_file, setting, tier)
            assert len(cases) == 3 * len(tier.seeds)
            for c in cases:
                run = c.scene.run
                assert (run.integrator, run.substeps, run.dt) == ("subcycle", 400, dt)
                assert c.scene.effects.collisions.delta_max_over_r == 0.01
                assert c.case_id.startswith(setting.label + "_")
        # rows on steps: 0.05 is 2.5 steps of 0.02, so every 0.1 there
        short = cases_for(scene_file, setting, plan.short)[0].scene
        assert short.outputs.wall_interval == rows_every
        assert cases_for(scene_file, setting, plan.long)[0].scene.outputs.dumps.interval == 0.5
    assert _whole_multiple(0.05, 0.02, 5.0) == 0.1 and _whole_multiple(0.01, 0.01, 0.5) == 0.01
    assert _whole_multiple(0.05, 0.02, 40.0) == 0.08 and _whole_multiple(0.5, 0.02, 20.0) == 0.5
    # the Verlet settings render as before: no integrator key, fix nve
    verlet = cases_for(scene_file, REFERENCE, plan.short)[0].scene.run
    assert (verlet.integrator, verlet.dt) == ("verlet", 1e-5)
    # at C_I = 0 the sub-step count plays no part: one run per dt
    settings = [Setting(0.01, 0.01, substeps=n) for n in (50, 100, 200, 400)]
    to_run, table = tier_cases(scene_file, settings, plan.short)
    assert len(table) == 4 * 3 * 2 and len(to_run) == 4 * 2 * 2 + 2
    assert {c.case_id for c in to_run if c.scene.effects.collisions.C_I == 0} == \
        {"subcycle200-dt0.01_d0.01_CE0.05_CI0_seed1", "subcycle200-dt0.01_d0.01_CE0.05_CI0_seed2"}


def test_study_settings_share_the_initial_state_and_draws_at_one_seed_and_case():
    """The paper scene seeds each (C_E, C_I) apart (particles.seeding = per_case); the
    settings the study compares (dt, stiffness, integrator, adaptive) stay paired: at one
    seed and case, the same data file and the same pair-style seed."""
    scene_file = _scene_file(None, [])
    plan = PLANS["default"]
    settings = [REFERENCE, Setting(2e-4, 0.1), Setting(0.01, 0.01, substeps=400)]
    by_case: dict = {}
    for setting in settings:
        for c in cases_for(scene_file, setting, plan.short):
            assert c.scene.particles.seeding == "per_case"
            r = prepare(c)
            pair = [ln.split()[2] for ln in r.input_text.splitlines()
                    if ln.startswith("pair_style")]
            key = (c.scene.effects.gravity.C_E, c.scene.effects.collisions.C_I,
                   c.scene.particles.seed)
            by_case.setdefault(key, []).append((r.data_text.split("\n", 1)[1], pair))
    assert len(by_case) == 3 * len(plan.short.seeds)
    for key, runs in by_case.items():
        assert len(runs) == len(settings)
        assert all(run == runs[0] for run in runs), key  # state and draws paired
    # and the cases of one seed differ between C_I (their own initial state)
    states = {k: v[0][0] for k, v in by_case.items()}
    seed = plan.short.seeds[0]
    assert len({states[(0.05, ci, seed)] for ci in (0.0, 0.1, 0.7)}) == 3


def test_subcycle_settings_leave_the_verlet_long_tier_and_recommendation_alone():
    def row(setting, steps, energy, integrator="verlet"):
        return {"setting": setting.label, "adaptive": False, "dt": setting.dt,
                "dt_max": setting.dt, "delta_max_over_r": setting.delta_max_over_r, "K": 1.0,
                "steps_per_contact": 10.0, "steps_per_time": steps,
                "wall_seconds_per_time": steps * 1e-5, "energy_rel_error": energy,
                "max_penetration_over_r": 0.01, "energy_ok": energy <= 1e-4, "r2_ok": True,
                "delta_p_ok": True, "r2_diff": 0.0, "integrator": integrator,
                "substeps": setting.substeps}
    plan = PLANS["default"]
    verlet = [REFERENCE, Setting(2e-4, 0.1), Setting(1e-4, 0.1), Setting(5e-5, 0.03),
              Setting(5e-5, 0.1), Setting(2e-5, 0.01)] + [Setting(5e-4, d) for d in plan.deltas]
    sub = [Setting(dt, 0.01, substeps=n) for n in (50, 200) for dt in (0.01, 0.02)]
    rows = [row(s, 1.0 / s.dt, 1e-3 if s.dt == 5e-4 else 1e-5) for s in verlet]
    before = long_settings(plan, verlet, rows)
    rows_all = rows + [row(s, 1.0 / s.dt, 1e-9, "subcycle") for s in sub]
    after = long_settings(plan, verlet + sub, rows_all)
    # the subcycle settings, cheapest in steps and passing, take no candidate's place
    assert after == before + sub
    assert before[:5] == verlet[:5]
    summary = per_setting(rows_all)
    assert summary[0]["integrator"] == "subcycle" and summary[0]["passes"]
    assert recommend(summary)["setting"] == "dt0.0002_d0.1"


@pytest.mark.lammps
def test_accuracy_subcycle_only_reuses_the_study_runs(quick, tmp_path):
    out, _, _ = quick
    sub_out = tmp_path / "acc"
    for tier in ("short", "long"):
        shutil.copytree(out / tier, sub_out / tier)
    result = study("accuracy", "--quick", "--subcycle-only", "--out", sub_out, "--no-bars")
    assert result.returncode == 0, result.stdout + result.stderr[-3000:]
    data = json.loads((sub_out / "accuracy.json").read_text())
    # every run cached: the reference and the subcycle setting, nothing else
    assert data["ran"]["short"]["cases"] == data["ran"]["short"]["cached"] == 6
    assert data["ran"]["long"]["cached"] == data["ran"]["long"]["cases"] == 12
    assert {s["setting"] for s in data["settings"]} == {"dt1e-05_d0.01",
                                                        "subcycle200-dt0.01_d0.01"}
    assert "recommended:" not in result.stdout and "no recommendation" in result.stdout
