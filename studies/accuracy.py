"""``python -m studies accuracy``: what accuracy costs in time (doc/accuracy.md).

The study runs the reference cases (the paper's box at C_E = 0.05 with C_I = 0,
0.1 and 0.7, or the cases of a given scene) at every timestep dt of
:data:`DTS` and every stiffness delta_max / r of :data:`DELTAS` (K from
delta_max, doc/model.md 1), plus adaptive stepping (``run.adaptive``, LAMMPS
``fix dt/reset``) at each stiffness, and compares each setting with the
reference setting dt = 1e-5, delta_max / r = 0.01 (the paper's).

It has two tiers, because what a setting costs in accuracy shows on two time
scales:

- **short** (every setting; a few time units, several seeds): the largest
  relative total-energy error, the momentum-balance residual, the fraction of
  interacting encounters, the largest penetration of a contact
  (``outputs.penetration``), steps per contact t_c / dt with
  t_c = pi sqrt(m / (2 K)), and the cost: steps and wall seconds per
  simulated time unit (a run's cost is proportional to its duration, so these
  extrapolate to any duration).
- **long** (the reference, the cheapest settings that pass the energy
  tolerance in the short tier, and the coarsest dt of each stiffness for
  contrast; longer runs, several seeds): P_B - P_A over the second half of
  the run against N m g / L, with a Student-t interval over seeds, and the
  Maxwell-Boltzmann fit of v_x over the same window (R^2 and kT,
  :func:`analysis.maxwell.fit_maxwell_boltzmann`), against the reference's.

A setting passes when, for every case, the energy error is at most
:data:`ENERGY_TOLERANCE` (in both tiers), the R^2 difference from the
reference is consistent with at most :data:`R2_TOLERANCE` (its 95% interval
over seeds reaches into [-0.002, 0.002]), and its mean P_B - P_A lies inside
the reference's 95% seed interval. The recommendation is the passing setting
with the fewest steps per simulated time unit (cost per step is the same for
all settings within the noise of a shared machine; ties go to the stiffer
spring, the paper's contact).

Runs go through :func:`workflow.execute.run_cases` (parallel, cached: a
second run computes only what is missing) into ``OUT/short/`` and
``OUT/long/``; the study writes ``accuracy.csv``, ``accuracy.json``,
``accuracy.md`` and the plot ``accuracy.png``/``.svg`` into ``OUT``.

::

    python -m studies accuracy [SCENE] [--out DIR] [--quick | --full] [--jobs N]
                                [--set KEY=VALUE ...] [--plan] [--no-bars]
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workflow.files import write_json_atomic, write_text_atomic
from workflow.plugin import REPO_ROOT
from workflow.schema import (Case, SceneError, SceneFile, contact_time, load_scene, parse_sets,
                             stiffness)

#: the issue's tolerances
ENERGY_TOLERANCE = 1e-4
R2_TOLERANCE = 0.002

#: the grid of the study: Verlet timesteps x allowed penetrations delta_max / r
DTS = (1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4)
DELTAS = (0.01, 0.03, 0.1)
REFERENCE_DT, REFERENCE_DELTA = 1e-5, 0.01

#: contacts resolved inside the step: fix nve/subcycle at the paper's
#: K = 1e6, dt x RK4 sub-steps per contact; beside the Verlet grid, never instead:
#: they get a long run each, and the recommendation (the ``fast`` preset, a
#: Verlet setting) is chosen among the Verlet settings only
SUBCYCLE_DTS = (0.005, 0.01, 0.02, 0.05)
SUBCYCLE_SUBSTEPS = (50, 100, 200, 400)
SUBCYCLE_DELTA = 0.01
#: at C_I = 0 (no pair style) the sub-steps play no part: one run per dt, at this count
SUBCYCLE_SHARED_SUBSTEPS = 200

#: the reference cases: the paper's box at C_E = 0.05 (doc/model.md 2)
DEFAULT_SCENE = REPO_ROOT / "scenes" / "paper.toml"
DEFAULT_SETS = [("C_E", 0.05), ("C_I", [0.0, 0.1, 0.7])]


@dataclass(frozen=True)
class Setting:
    """How a case is integrated: a fixed dt, or adaptive steps, at a stiffness.

    Attributes
    ----------
    dt : float
        The timestep (time); with ``adaptive`` the shortest step.
    delta_max_over_r : float
        Allowed penetration at the head-on approach speed over r (-): sets K.
    adaptive : tuple or None
        ``(name, dt_max, xmax, emax)`` of ``run.adaptive`` (time, length, energy).
    substeps : int or None
        RK4 sub-steps per contact time with ``run.integrator = "subcycle"`` (fix
        nve/subcycle); None: velocity Verlet.
    """

    dt: float
    delta_max_over_r: float
    adaptive: tuple | None = None
    substeps: int | None = None

    @property
    def subcycle(self) -> bool:
        return self.substeps is not None

    @property
    def integrator(self) -> str:
        return "subcycle" if self.subcycle else "verlet"

    @property
    def label(self) -> str:
        """Folder-safe name, e.g. ``dt1e-05_d0.01``, ``adaptive-x_d0.01`` or
        ``subcycle200-dt0.01_d0.01``."""
        if self.subcycle:
            return f"subcycle{self.substeps}-dt{self.dt:g}_d{self.delta_max_over_r:g}"
        if self.adaptive is None:
            return f"dt{self.dt:g}_d{self.delta_max_over_r:g}"
        return f"{self.adaptive[0]}_d{self.delta_max_over_r:g}"

    @property
    def longest_step(self) -> float:
        return self.dt if self.adaptive is None else self.adaptive[1]

    @property
    def is_reference(self) -> bool:
        return self.adaptive is None and not self.subcycle and self.dt == REFERENCE_DT and \
            self.delta_max_over_r == REFERENCE_DELTA


REFERENCE = Setting(REFERENCE_DT, REFERENCE_DELTA)


@dataclass(frozen=True)
class Tier:
    """One tier of the study: duration, seeds, what is recorded.

    Attributes
    ----------
    name : str
        ``"short"`` or ``"long"``.
    duration : float
        Simulated time of each run (time).
    seeds : tuple of int
        ``particles.seed`` values: initial signs and encounter draws.
    wall_interval : float
        Time between rows of walls.csv (time).
    dump_interval : float or None
        Time between snapshots over the second half of the run; None: none.
    penetration : bool
        Record the largest penetration (about 15% more per step).
    """

    name: str
    duration: float
    seeds: tuple
    wall_interval: float
    dump_interval: float | None = None
    penetration: bool = False


@dataclass(frozen=True)
class Plan:
    """What a study runs. See :data:`PLANS`."""

    mode: str
    dts: tuple
    deltas: tuple
    adaptive: tuple  # names of the adaptive variants (ADAPTIVE_VARIANTS)
    short: Tier
    long: Tier
    candidates: int  # cheapest settings passing the short energy test that get a long run
    contrast: bool  # also the coarsest dt of each stiffness in the long tier
    long_all: bool = False  # every setting gets a long run (the full study)
    # fix nve/subcycle at SUBCYCLE_DELTA: dt x sub-steps, each also run long
    subcycle_dts: tuple = ()
    subcycle_substeps: tuple = ()


PLANS = {
    # a test of the machinery: 1-2 minutes on 2 cores
    "quick": Plan("quick", dts=(1e-5, 1e-4, 5e-4), deltas=(0.01, 0.1), adaptive=("adaptive-x",),
                  short=Tier("short", 0.5, (1,), 0.01, penetration=True),
                  long=Tier("long", 1.0, (1, 2), 0.01, dump_interval=0.05),
                  candidates=1, contrast=False, subcycle_dts=(0.01,), subcycle_substeps=(200,)),
    # the default: about 10-15 minutes on 2 shared cores (doc/accuracy.md)
    "default": Plan("default", dts=DTS, deltas=DELTAS, adaptive=("adaptive-x", "adaptive-xe"),
                    short=Tier("short", 5.0, (1, 2), 0.05, penetration=True),
                    long=Tier("long", 40.0, (1, 2, 3), 0.1, dump_interval=0.5),
                    candidates=4, contrast=True, subcycle_dts=SUBCYCLE_DTS,
                    subcycle_substeps=SUBCYCLE_SUBSTEPS),
    # the paper's duration and window for every setting: 3.4e9 steps or more (the
    # adaptive runs count at dt_max), about 10 core-hours at 1e5 steps/s
    "full": Plan("full", dts=DTS, deltas=DELTAS, adaptive=("adaptive-x", "adaptive-xe"),
                 short=Tier("short", 20.0, (1, 2, 3), 0.1, penetration=True),
                 long=Tier("long", 500.0, (1, 2, 3, 4, 5), 0.1, dump_interval=1.0),
                 candidates=0, contrast=False, long_all=True, subcycle_dts=SUBCYCLE_DTS,
                 subcycle_substeps=SUBCYCLE_SUBSTEPS),
}

#: adaptive variants, per stiffness (t_c the contact time, delta_max the allowed
#: penetration, m v0^2 the energy scale): the longest step gives 10 steps per
#: contact (the guard's limit); "x" bounds the displacement per step only,
#: "xe" also the energy change of a particle per step, so that contacts
#: take short steps and free flight long ones
ADAPTIVE_VARIANTS = {
    "adaptive-x": {"dt_max": "t_c/10", "xmax": "delta_max/10", "emax": "0"},
    "adaptive-xe": {"dt_max": "t_c/10", "xmax": "delta_max/4", "emax": "m v0^2/20"},
}


def adaptive_setting(name: str, delta: float, scene) -> Setting:
    """The adaptive variant ``name`` at stiffness ``delta`` for the particles of ``scene``."""
    s = copy.deepcopy(scene)
    col = dataclasses.replace(s.effects.collisions, delta_max_over_r=delta, K=None)
    s = dataclasses.replace(s, effects=dataclasses.replace(s.effects, collisions=col))
    t_c = contact_time(s)
    delta_max = stiffness(s)[1]
    dt_max = float(f"{t_c / 10:.3g}")
    energy = s.particles.mass * s.particles.v0**2
    if name == "adaptive-x":
        xmax, emax = delta_max / 10, 0.0
    elif name == "adaptive-xe":
        xmax, emax = delta_max / 4, energy / 20
    else:
        raise ValueError(name)
    return Setting(float(f"{dt_max / 100:.3g}"), delta,
                   (name, dt_max, float(f"{xmax:.6g}"), float(f"{emax:.6g}")))


def settings_of(plan: Plan, scene, only: str | None = None) -> list[Setting]:
    """Every setting of the plan: the dt x stiffness grid, the adaptive variants, then
    fix nve/subcycle's dt x sub-steps. ``only = "subcycle"``: the reference and the
    subcycle settings (the reference is what they are compared with)."""
    subcycle = [Setting(dt, SUBCYCLE_DELTA, substeps=n) for n in plan.subcycle_substeps
                for dt in plan.subcycle_dts]
    if only == "subcycle":
        return [REFERENCE] + subcycle
    out = [Setting(dt, d) for d in plan.deltas for dt in plan.dts]
    out += [adaptive_setting(a, d, scene) for d in plan.deltas for a in plan.adaptive]
    return out + subcycle


# ---------------------------------------------------------------------------
# cases


def _scene_file(scene: Path | None, sets: list) -> SceneFile:
    if scene is None:
        return load_scene(DEFAULT_SCENE, None, DEFAULT_SETS + list(sets))
    return load_scene(scene, None, list(sets))


#: sweep keys the study sets itself (a scene's sweep over them is dropped)
STUDY_KEYS = {"dt", "run.dt", "duration", "run.duration", "seed", "particles.seed",
              "effects.collisions.delta_max_over_r", "effects.collisions.K",
              "outputs.wall_interval", "outputs.dumps.interval", "integrator",
              "run.integrator", "run.substeps"}


def _whole_multiple(interval: float, dt: float, duration: float) -> float:
    """``interval`` if it is a whole number of ``dt``, else the shortest longer one that is
    and divides ``duration`` (rows every 0.05 at dt = 0.02: every 0.1)."""
    k = max(1, math.ceil(interval / dt - 1e-9))
    while abs(duration / (k * dt) - round(duration / (k * dt))) > 1e-9 * duration / (k * dt) \
            and k * dt < duration:
        k += 1
    return float(f"{k * dt:.12g}")


def cases_for(scene_file: SceneFile, setting: Setting, tier: Tier) -> list[Case]:
    """The cases of ``scene_file`` integrated with ``setting`` for ``tier`` (one per seed).

    The study sets dt, the duration, the seeds, the stiffness (a scene's K is
    replaced by delta_max / r), the rows, the snapshots and the penetration
    probe; it accepts coarse contacts (it measures them). Case ids are the
    scene's, prefixed by the setting's label.
    """
    base = copy.deepcopy(scene_file.base)
    effects = base.setdefault("effects", {})
    col = effects.setdefault("collisions", {})
    col.pop("K", None)
    col["delta_max_over_r"] = setting.delta_max_over_r
    run = base.setdefault("run", {})
    for key in ("adaptive", "integrator", "substeps"):
        run.pop(key, None)
    run.update(dt=setting.dt, duration=tier.duration, accept_coarse_contacts=True)
    if setting.adaptive is not None:
        _, dt_max, xmax, emax = setting.adaptive
        run["adaptive"] = {"dt_max": dt_max, "xmax": xmax, "emax": emax}
    wall_interval, dump_interval = tier.wall_interval, tier.dump_interval
    if setting.subcycle:
        run.update(integrator="subcycle", substeps=setting.substeps)
        # rows and snapshots come on steps: a whole number of the (long) dt
        wall_interval = _whole_multiple(wall_interval, setting.dt, tier.duration)
        if dump_interval is not None:
            dump_interval = _whole_multiple(dump_interval, setting.dt, tier.duration / 2)
    outputs = base.setdefault("outputs", {})
    outputs.update(wall_interval=wall_interval, penetration=tier.penetration, video=False)
    outputs.pop("dumps", None)
    if dump_interval is not None:
        outputs["dumps"] = {"window": [0.5, 1.0], "interval": dump_interval}
    sweep = {k: v for k, v in scene_file.sweep.items() if k not in STUDY_KEYS}
    sweep["seed"] = list(tier.seeds)
    study = SceneFile(name=scene_file.name, preset=f"accuracy-{tier.name}", base=base,
                      sweep=sweep)
    return [dataclasses.replace(c, case_id=f"{setting.label}_{c.case_id}")
            for c in study.cases()]


def _shares_run(setting: Setting, case: Case) -> Setting | None:
    """At C_I = 0 no spring acts: a fixed-dt case runs once, at the reference stiffness
    (with fix nve/subcycle: once per dt, at :data:`SUBCYCLE_SHARED_SUBSTEPS`)."""
    if setting.subcycle:
        if case.scene.effects.collisions.C_I == 0 and \
                setting.substeps != SUBCYCLE_SHARED_SUBSTEPS:
            return Setting(setting.dt, setting.delta_max_over_r,
                           substeps=SUBCYCLE_SHARED_SUBSTEPS)
        return None
    if case.scene.effects.collisions.C_I == 0 and setting.adaptive is None and \
            setting.delta_max_over_r != REFERENCE_DELTA:
        return Setting(setting.dt, REFERENCE_DELTA)
    return None


def tier_cases(scene_file: SceneFile, settings: list[Setting], tier: Tier):
    """``(to_run, table)``: cases to run, and (setting, case, case folder id) for every row."""
    to_run: dict[str, Case] = {}
    table = []
    for setting in settings:
        for case in cases_for(scene_file, setting, tier):
            shared = _shares_run(setting, case)
            if shared is None:
                to_run[case.case_id] = case
                table.append((setting, case, case.case_id))
            else:
                prefix = f"{setting.label}_"
                run_id = f"{shared.label}_{case.case_id.removeprefix(prefix)}"
                table.append((setting, case, run_id))
                if run_id not in to_run:
                    to_run[run_id] = [c for c in cases_for(scene_file, shared, tier)
                                      if c.case_id == run_id][0]
    # the longest first: the sweep ends sooner on few cores
    ordered = sorted(to_run.values(), key=lambda c: -estimate_steps(c))
    return ordered, table


def estimate_steps(case: Case) -> float:
    """Steps a case takes (an adaptive one: as at its longest step; a lower bound)."""
    run = case.scene.run
    step = run.dt if run.adaptive is None else run.adaptive.dt_max
    return run.duration / step


# ---------------------------------------------------------------------------
# metrics


def _summary(folder: Path) -> dict | None:
    try:
        data = json.loads((folder / "summary.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return data if data.get("status") == "completed" else None


def velocity_fit(folder: Path, summary: dict) -> dict:
    """R^2 and kT of the Maxwell-Boltzmann fit of v_x over the second half (cached).

    ``kT_moment`` is m <v_x^2> over the same samples: the kinetic temperature,
    far less noisy than the fitted kT.
    """
    cache = folder / "accuracy_fit.json"
    try:
        cached = json.loads(cache.read_text())
        if cached.get("code_version") == summary["code_version"] and "kT_moment" in cached:
            # a number that was not finite is written as null
            return {k: math.nan if v is None else v for k, v in cached.items()}
    except (OSError, json.JSONDecodeError):
        pass
    from analysis.case import analyse_case

    window = (0.5 * summary["duration"], summary.get("end_time", summary["duration"]))
    result = analyse_case(folder, window=window, n_null=0, write=False)
    fit = {"code_version": summary["code_version"], "window": list(window),
           "r2": math.nan, "kT": math.nan, "kT_moment": math.nan, "frames": 0}
    if result.velocity is not None:
        vx = result.velocity.vx
        fit.update(r2=float(vx.r2), kT=float(vx.kT), kT_moment=float(vx.kT_moment),
                   frames=int(result.velocity.n_frames))
    write_json_atomic(cache, fit)
    return fit


def _t(values) -> tuple[float, float, float]:
    from analysis.stats import t_interval

    iv = t_interval(values)
    return iv.value, iv.lo, iv.hi


def _welch(a: list, b: list) -> tuple[float, float, float]:
    """Difference of means a - b with its 95% interval from Welch's t-test
    (:func:`scipy.stats.ttest_ind`, ``equal_var=False``); non-finite values left out."""
    from scipy import stats

    a, b = np.asarray(a, float), np.asarray(b, float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if a.size == 0 or b.size == 0:
        return math.nan, math.nan, math.nan
    diff = float(a.mean() - b.mean())
    if a.size < 2 or b.size < 2:
        return diff, math.nan, math.nan
    if np.ptp(a) == 0 and np.ptp(b) == 0:  # no spread on either side: the difference is exact
        return diff, diff, diff
    ci = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    return diff, float(ci.low), float(ci.high)


def _max(values) -> float:
    x = [v for v in values if v is not None and np.isfinite(v)]
    return max(x) if x else math.nan


COLUMNS = [
    "setting", "adaptive", "dt", "dt_max", "xmax", "emax", "delta_max_over_r", "K",
    "contact_time", "steps_per_contact", "steps_per_contact_mean", "C_E", "C_I",
    "short_duration", "short_seeds", "energy_rel_error", "momentum_residual", "encounters",
    "interacting_fraction", "max_penetration_over_r", "max_penetration_over_delta_max",
    "steps_per_time", "wall_seconds_per_time", "steps_per_second",
    "long_duration", "long_window_start", "long_window_end", "long_seeds",
    "energy_rel_error_long", "delta_p", "delta_p_ci_lo", "delta_p_ci_hi", "delta_p_theory",
    "r2", "r2_diff", "r2_diff_ci_lo", "r2_diff_ci_hi", "kT", "kT_rel_diff", "kT_moment",
    "kT_moment_rel_diff",
    "energy_ok", "r2_ok", "delta_p_ok",
    # fix nve/subcycle: the integrator, its sub-steps per contact, the RK4
    # sub-steps it took per time unit, its largest step-safety ratio (below 1)
    "integrator", "substeps", "rk4_substeps_per_time", "max_step_safety",
]


def _group(table, folder: Path):
    """(setting label, C_E, C_I) -> (setting, [summary per seed], [folder per seed], scene).

    The scene is the setting's own (a C_I = 0 run can be shared by stiffnesses).
    """
    groups: dict = {}
    for setting, case, run_id in table:
        s = case.scene
        key = (setting.label, s.effects.gravity.C_E, s.effects.collisions.C_I)
        entry = groups.setdefault(key, (setting, [], [], s))
        summary = _summary(folder / run_id)
        if summary is not None:
            entry[1].append(summary)
            entry[2].append(folder / run_id)
    return groups


def short_metrics(summaries: list[dict], scene) -> dict:
    """Metrics of the short tier over the seeds of one setting and case."""
    first = summaries[0]
    r = first["r"]
    t_c, delta_max = contact_time(scene), stiffness(scene)[1]
    end = [s.get("end_time", s["duration"]) for s in summaries]
    steps = [s["steps"] for s in summaries]
    encounters = sum(s["encounters"] for s in summaries)
    interacting = sum(s["interacting_encounters"] for s in summaries)
    pen = _max(s.get("max_penetration") for s in summaries)
    mean_step = sum(end) / sum(steps)
    sub = [s.get("subcycle") for s in summaries]
    subcycle = {}
    if all(sub):
        # inside the step a contact takes about ``substeps`` RK4 sub-steps; measured:
        # sub-steps taken / contacts resolved (a cluster of 3 counts once per sub-step)
        contacts = sum(x["contacts_resolved"] for x in sub)
        rk4 = sum(x["rk4_substeps"] for x in sub)
        subcycle = {"steps_per_contact_mean": rk4 / contacts if contacts else math.nan,
                    "rk4_substeps_per_time": float(np.mean(
                        [x["rk4_substeps"] / t for x, t in zip(sub, end)])),
                    "max_step_safety": _max(x.get("max_step_safety") for x in sub)}
    return {
        "short_duration": first["duration"], "short_seeds": len(summaries),
        "energy_rel_error": _max(s["energy_rel_error"] for s in summaries),
        "momentum_residual": _max(s["momentum_residual"] for s in summaries),
        "encounters": encounters,
        "interacting_fraction": interacting / encounters if encounters else math.nan,
        "max_penetration_over_r": pen / r if np.isfinite(pen) else math.nan,
        "max_penetration_over_delta_max": pen / delta_max if np.isfinite(pen) else math.nan,
        "steps_per_contact_mean": t_c / mean_step,
        "steps_per_time": float(np.mean([n / t for n, t in zip(steps, end)])),
        "wall_seconds_per_time": float(np.mean([s["wall_seconds"] / t
                                                for s, t in zip(summaries, end)])),
        "steps_per_second": float(np.mean([s["steps_per_second"] for s in summaries])),
        **subcycle,
    }


def long_metrics(summaries: list[dict], folders: list[Path]) -> dict:
    """Metrics of the long tier over the seeds of one setting and case (values per seed too)."""
    fits = [velocity_fit(f, s) for f, s in zip(folders, summaries)]
    delta_p = [s["delta_p"] for s in summaries if s.get("delta_p") is not None]
    dp, lo, hi = _t(delta_p)
    return {
        "long_duration": summaries[0]["duration"],
        "long_window_start": fits[0]["window"][0], "long_window_end": fits[0]["window"][1],
        "long_seeds": len(summaries),
        "energy_rel_error_long": _max(s["energy_rel_error"] for s in summaries),
        "delta_p": dp, "delta_p_ci_lo": lo, "delta_p_ci_hi": hi,
        "delta_p_theory": summaries[0]["delta_p_theory"],
        "r2": float(np.nanmean([f["r2"] for f in fits])),
        "kT": float(np.nanmean([f["kT"] for f in fits])),
        "kT_moment": float(np.nanmean([f["kT_moment"] for f in fits])),
        "_r2_values": [f["r2"] for f in fits], "_delta_p_values": delta_p,
    }


def build_rows(short_table, long_table, out: Path) -> list[dict]:
    """One row per (setting, C_E, C_I): the short tier's metrics, the long tier's if run."""
    short = _group(short_table, out / "short")
    long = _group(long_table, out / "long")
    rows = []
    for key, (setting, summaries, _folders, scene) in short.items():
        if not summaries:
            continue
        ad = setting.adaptive
        t_c = contact_time(scene)
        row = {"setting": setting.label, "adaptive": ad is not None, "dt": setting.dt,
               "dt_max": ad[1] if ad else setting.dt, "xmax": ad[2] if ad else math.nan,
               "emax": ad[3] if ad else math.nan,
               "delta_max_over_r": setting.delta_max_over_r, "K": stiffness(scene)[0],
               "contact_time": t_c,
               # fix nve/subcycle resolves a contact in its sub-steps, not in the steps
               "steps_per_contact": float(setting.substeps) if setting.subcycle
               else t_c / setting.longest_step,
               "C_E": key[1], "C_I": key[2], "integrator": setting.integrator,
               "substeps": setting.substeps}
        row.update(short_metrics(summaries, scene))
        if key in long and long[key][1]:
            row.update(long_metrics(long[key][1], long[key][2]))
        rows.append(row)
    _compare(rows)
    return rows


def _compare(rows: list[dict]) -> None:
    """Differences from the reference of the same case, and the pass/fail per tolerance."""
    ref = {(r["C_E"], r["C_I"]): r for r in rows if r["setting"] == REFERENCE.label}
    for row in rows:
        row["energy_ok"] = bool(
            row["energy_rel_error"] <= ENERGY_TOLERANCE
            and not (row.get("energy_rel_error_long", 0.0) > ENERGY_TOLERANCE))
        base = ref.get((row["C_E"], row["C_I"]))
        if base is None or "r2" not in row or "r2" not in base:
            row["r2_ok"] = row["delta_p_ok"] = None
            continue
        d, lo, hi = _welch(row["_r2_values"], base["_r2_values"])
        row.update(r2_diff=d, r2_diff_ci_lo=lo, r2_diff_ci_hi=hi)
        row["kT_rel_diff"] = row["kT"] / base["kT"] - 1.0 if base["kT"] else math.nan
        row["kT_moment_rel_diff"] = row["kT_moment"] / base["kT_moment"] - 1.0 \
            if base["kT_moment"] else math.nan
        if np.isfinite(lo):
            row["r2_ok"] = bool(lo <= R2_TOLERANCE and hi >= -R2_TOLERANCE)
        else:
            row["r2_ok"] = bool(abs(d) <= R2_TOLERANCE)
        if row is base:
            row["delta_p_ok"] = True
        elif np.isfinite(base["delta_p_ci_lo"]):
            row["delta_p_ok"] = bool(base["delta_p_ci_lo"] <= row["delta_p"] <=
                                     base["delta_p_ci_hi"])
        else:
            row["delta_p_ok"] = None


def per_setting(rows: list[dict]) -> list[dict]:
    """Each setting over its cases: cost, worst errors, passes; cheapest first."""
    out = []
    for label in dict.fromkeys(r["setting"] for r in rows):
        rs = [r for r in rows if r["setting"] == label]
        tested = all(r.get("r2_ok") is not None for r in rs)
        passes = tested and all(r["energy_ok"] and r["r2_ok"] and r["delta_p_ok"] for r in rs)
        out.append({
            "setting": label, "adaptive": rs[0]["adaptive"], "dt": rs[0]["dt"],
            "integrator": rs[0].get("integrator", "verlet"), "substeps": rs[0].get("substeps"),
            "dt_max": rs[0]["dt_max"], "delta_max_over_r": rs[0]["delta_max_over_r"],
            "K": rs[0]["K"], "steps_per_contact": rs[0]["steps_per_contact"],
            "steps_per_time": float(np.mean([r["steps_per_time"] for r in rs])),
            "wall_seconds_per_time": float(np.mean([r["wall_seconds_per_time"] for r in rs])),
            "energy_rel_error": _max(r["energy_rel_error"] for r in rs),
            "energy_rel_error_long": _max(r.get("energy_rel_error_long") for r in rs),
            "max_abs_r2_diff": _max(abs(r["r2_diff"]) for r in rs if "r2_diff" in r),
            "max_penetration_over_r": _max(r["max_penetration_over_r"] for r in rs),
            "energy_ok": all(r["energy_ok"] for r in rs), "long_tested": tested,
            "passes": passes,
        })
    out.sort(key=lambda s: (s["steps_per_time"], s["delta_max_over_r"]))
    return out


def recommend(settings: list[dict]) -> dict | None:
    """The cheapest Verlet setting that passes every tolerance (:func:`per_setting` order).

    It is the ``fast`` preset (velocity Verlet); fix nve/subcycle's settings are
    measured beside it, never chosen (its own preset is ``exact``).
    """
    for s in settings:
        if s["passes"] and s.get("integrator", "verlet") != "subcycle":
            return s
    return None


def long_settings(plan: Plan, settings: list[Setting], rows: list[dict]) -> list[Setting]:
    """Settings of the long tier: the reference, the cheapest passing the short energy
    test, and (contrast) the coarsest dt of each stiffness; all of them in the full study."""
    if plan.long_all:
        return list(settings)
    # the Verlet candidates are chosen among the Verlet settings alone, so that the
    # subcycle settings (each run long, after them) leave the Verlet study as it was
    summary = per_setting([r for r in rows if r.get("integrator", "verlet") != "subcycle"])
    by_label = {s.label: s for s in settings}
    chosen = [REFERENCE]
    verlet = {s.label for s in settings if not s.subcycle}
    for s in summary:
        if len(chosen) > plan.candidates:
            break
        if s["energy_ok"] and s["setting"] != REFERENCE.label:
            chosen.append(by_label[s["setting"]])
    if plan.contrast:
        for d in plan.deltas:
            coarse = Setting(max(plan.dts), d)
            if coarse not in chosen and coarse.label in verlet:
                chosen.append(coarse)
    return chosen + [s for s in settings if s.subcycle]


# ---------------------------------------------------------------------------
# outputs


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return str(v)


def write_csv(rows: list[dict], path: Path) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(COLUMNS)
        for row in rows:
            writer.writerow([_cell(row.get(c)) for c in COLUMNS])


def _fmt(v, spec=".2g") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:{spec}}"


def markdown_table(rows: list[dict]) -> str:
    """accuracy.csv as a Markdown table, the key columns, one row per setting and case."""
    head = ["setting", "C_I", "steps/contact", "energy err (short)", "energy err (long)",
            "momentum res.", "interacting", "max pen./r", "wall s per time", "P_B-P_A",
            "R^2", "R^2 - ref [95%]", "kT/ref - 1 (fit; m<v_x^2>)", "pass E/R2/dP"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        r2d = "-"
        if "r2_diff" in r:
            r2d = f"{r['r2_diff']:+.4f} [{_fmt(r.get('r2_diff_ci_lo'), '+.4f')}, " \
                  f"{_fmt(r.get('r2_diff_ci_hi'), '+.4f')}]"
        dp = "-"
        if "delta_p" in r:
            dp = f"{r['delta_p']:.4f} [{_fmt(r['delta_p_ci_lo'], '.4f')}, " \
                 f"{_fmt(r['delta_p_ci_hi'], '.4f')}]"
        passes = "/".join(_fmt(r.get(k)) for k in ("energy_ok", "r2_ok", "delta_p_ok"))
        cells = [r["setting"], f"{r['C_I']:g}", f"{r['steps_per_contact']:.3g}",
                 _fmt(r["energy_rel_error"]), _fmt(r.get("energy_rel_error_long")),
                 _fmt(r["momentum_residual"]), _fmt(r["interacting_fraction"], ".3f"),
                 _fmt(r["max_penetration_over_r"], ".3f"), _fmt(r["wall_seconds_per_time"], ".3g"),
                 dp, _fmt(r.get("r2"), ".4f"), r2d,
                 f"{_fmt(r.get('kT_rel_diff'), '+.3f')}; {_fmt(r.get('kT_moment_rel_diff'), '+.3f')}",
                 passes]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def markdown_settings(settings: list[dict]) -> str:
    """One row per setting over its cases, cheapest first (:func:`per_setting`)."""
    head = ["setting", "dt (max)", "delta_max/r", "K", "steps/contact", "steps per time",
            "wall s per time", "energy err short", "energy err long", "max abs R^2 diff",
            "max pen./r", "passes"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in settings:
        verdict = "yes" if s["passes"] else ("no" if s["long_tested"] else
                                             "no (energy)" if not s["energy_ok"] else "not run long")
        cells = [s["setting"], f"{s['dt_max']:g}", f"{s['delta_max_over_r']:g}", f"{s['K']:.4g}",
                 f"{s['steps_per_contact']:.3g}", f"{s['steps_per_time']:.4g}",
                 f"{s['wall_seconds_per_time']:.3g}", _fmt(s["energy_rel_error"]),
                 _fmt(s["energy_rel_error_long"]), _fmt(s["max_abs_r2_diff"], ".4f"),
                 _fmt(s["max_penetration_over_r"], ".3f"), verdict]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(rows: list[dict], settings: list[dict], chosen: dict | None, out: Path) -> list[Path]:
    """Energy error and R^2 difference against wall seconds per time unit, PNG and SVG.

    Left: the largest energy error over the cases, a curve per stiffness
    through the dt values (filled: short runs; open: long runs), adaptive
    settings as stars, fix nve/subcycle as diamonds (a curve per sub-step count
    through its dt values). Right: R^2 - R^2_ref at the largest C_I with its 95%
    Welch interval over seeds, for the settings with long runs.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.6))
    deltas = sorted({s["delta_max_over_r"] for s in settings})
    colors = dict(zip(deltas, ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]))
    top_ci = max(r["C_I"] for r in rows)

    def is_subcycle(x):
        return x.get("integrator", "verlet") == "subcycle"

    for delta, color in colors.items():
        fixed = sorted((s for s in settings if not s["adaptive"] and not is_subcycle(s) and
                        s["delta_max_over_r"] == delta), key=lambda s: s["dt"], reverse=True)
        if fixed:
            left.plot([s["wall_seconds_per_time"] for s in fixed],
                      [s["energy_rel_error"] for s in fixed], "o-", color=color,
                      label=f"delta_max/r = {delta:g} (K = {fixed[0]['K']:.3g})")
        for s in fixed:
            left.annotate(f"{s['dt']:g}", (s["wall_seconds_per_time"], s["energy_rel_error"]),
                          fontsize=6, xytext=(3, 3), textcoords="offset points")
            if np.isfinite(s["energy_rel_error_long"]):
                left.plot(s["wall_seconds_per_time"], s["energy_rel_error_long"], "o",
                          mfc="none", mec=color, ms=7)
        for s in settings:
            if s["adaptive"] and s["delta_max_over_r"] == delta:
                left.plot(s["wall_seconds_per_time"], s["energy_rel_error"], "*", ms=11,
                          color=color, mec="k", mew=0.5)
                left.annotate(s["setting"].split("_")[0], (s["wall_seconds_per_time"],
                              s["energy_rel_error"]), fontsize=6, xytext=(4, -8),
                              textcoords="offset points")
        for r in rows:
            if r["delta_max_over_r"] != delta or r["C_I"] != top_ci or "r2_diff" not in r \
                    or is_subcycle(r):
                continue
            lo, hi = r.get("r2_diff_ci_lo", math.nan), r.get("r2_diff_ci_hi", math.nan)
            err = [[r["r2_diff"] - lo], [hi - r["r2_diff"]]] if np.isfinite(lo) else None
            right.errorbar(r["wall_seconds_per_time"], r["r2_diff"], yerr=err,
                           fmt="*" if r["adaptive"] else "o", color=color, capsize=3, ms=6)
            right.annotate(f"{r['dt']:g}" if not r["adaptive"] else r["setting"].split("_")[0],
                           (r["wall_seconds_per_time"], r["r2_diff"]), fontsize=6,
                           xytext=(4, 2), textcoords="offset points")
    # fix nve/subcycle (K = 1e6): a curve per sub-step count through its dt values
    counts = sorted({s["substeps"] for s in settings if is_subcycle(s)})
    shades = dict(zip(counts, plt.cm.copper(np.linspace(0.0, 0.8, max(1, len(counts))))))
    for n in counts:
        sub = sorted((s for s in settings if is_subcycle(s) and s["substeps"] == n),
                     key=lambda s: s["dt"], reverse=True)
        color = shades[n]
        left.plot([s["wall_seconds_per_time"] for s in sub], [s["energy_rel_error"] for s in sub],
                  "D-", color=color, ms=5, lw=0.9,
                  label=f"nve/subcycle, {n} RK4 sub-steps/contact (K = {sub[0]['K']:.3g})")
        for s in sub:
            left.annotate(f"{s['dt']:g}", (s["wall_seconds_per_time"], s["energy_rel_error"]),
                          fontsize=6, xytext=(3, -8), textcoords="offset points")
            if np.isfinite(s["energy_rel_error_long"]):
                left.plot(s["wall_seconds_per_time"], s["energy_rel_error_long"], "D",
                          mfc="none", mec=color, ms=7)
        for r in rows:
            if not is_subcycle(r) or r["substeps"] != n or r["C_I"] != top_ci or \
                    "r2_diff" not in r:
                continue
            lo, hi = r.get("r2_diff_ci_lo", math.nan), r.get("r2_diff_ci_hi", math.nan)
            err = [[r["r2_diff"] - lo], [hi - r["r2_diff"]]] if np.isfinite(lo) else None
            right.errorbar(r["wall_seconds_per_time"], r["r2_diff"], yerr=err, fmt="D",
                           color=color, capsize=3, ms=5,
                           label=f"nve/subcycle {n}" if r["dt"] == max(
                               x["dt"] for x in sub) else None)
            right.annotate(f"{r['dt']:g}", (r["wall_seconds_per_time"], r["r2_diff"]),
                           fontsize=6, xytext=(4, 2), textcoords="offset points")
    left.plot([], [], "o", mfc="none", mec="gray", label="same, long runs")
    left.plot([], [], "*", color="gray", mec="k", ms=11, label="adaptive (fix dt/reset)")
    left.axhline(ENERGY_TOLERANCE, color="k", ls="--", lw=0.8, label="tolerance 1e-4")
    right.axhspan(-R2_TOLERANCE, R2_TOLERANCE, color="0.85", label="tolerance +-0.002")
    right.axhline(0.0, color="k", lw=0.6)
    if chosen is not None:
        left.plot(chosen["wall_seconds_per_time"], chosen["energy_rel_error"], "o", ms=16,
                  mfc="none", mec="k", mew=1.5, label=f"chosen: {chosen['setting']}")
        for r in rows:
            if r["setting"] == chosen["setting"] and r["C_I"] == top_ci and "r2_diff" in r:
                right.plot(r["wall_seconds_per_time"], r["r2_diff"], "o", ms=16, mfc="none",
                           mec="k", mew=1.5, label=f"chosen: {chosen['setting']}")
    left.set(xscale="log", yscale="log", xlabel="wall seconds per simulated time unit (one case)",
             ylabel="max relative energy error over the cases",
             title="energy error against cost (labels: dt; diamonds: fix nve/subcycle)")
    right.set(xscale="log", xlabel="wall seconds per simulated time unit (one case)",
              ylabel=f"R^2 - R^2_ref of v_x at C_I = {top_ci:g} (95% over seeds)",
              title="velocity distribution against cost (long runs)")
    left.legend(fontsize=6.5)
    right.legend(fontsize=6.5)
    fig.tight_layout()
    paths = [out / "accuracy.png", out / "accuracy.svg"]
    fig.savefig(paths[0], dpi=130)
    fig.savefig(paths[1])
    plt.close(fig)
    return paths


def _public(obj):
    """``obj`` without the entries whose key starts with ``_`` (the values per seed the
    rows carry for the comparisons)."""
    if isinstance(obj, dict):
        return {k: _public(v) for k, v in obj.items() if not str(k).startswith("_")}
    if isinstance(obj, (list, tuple)):
        return [_public(v) for v in obj]
    return obj


# ---------------------------------------------------------------------------
# the study


@dataclass
class Study:
    """A study's plan, its cases, and (after :meth:`run`) its results.

    Attributes
    ----------
    rows : list of dict
        One per setting and case (the columns of accuracy.csv, :data:`COLUMNS`).
    settings : list of dict
        One per setting (:func:`per_setting`), cheapest first.
    chosen : dict or None
        The recommendation (:func:`recommend`).
    """

    plan: Plan
    scene_file: SceneFile
    out: Path
    jobs: int
    bars: bool | None = None
    only: str | None = None  # "subcycle": the reference and fix nve/subcycle's settings
    rows: list = field(default_factory=list)
    settings: list = field(default_factory=list)
    chosen: dict | None = None
    ran: dict = field(default_factory=dict)

    def all_settings(self) -> list[Setting]:
        scene = cases_for(self.scene_file, REFERENCE, self.plan.short)[0].scene
        return settings_of(self.plan, scene, self.only)

    def _run(self, tier: Tier, settings: list[Setting], say) -> list:
        from workflow.execute import run_cases

        to_run, table = tier_cases(self.scene_file, settings, tier)
        start = time.perf_counter()
        report = run_cases(to_run, self.out / tier.name, jobs=self.jobs, bars=self.bars, log=say)
        self.ran[tier.name] = {
            "duration": tier.duration, "seeds": list(tier.seeds),
            "wall_interval": tier.wall_interval, "dump_interval": tier.dump_interval,
            "window": [0.5 * tier.duration, tier.duration] if tier.dump_interval else None,
            "settings": [s.label for s in settings], "cases": len(to_run),
            "cached": len(report.cached), "completed": len(report.completed),
            "failed": report.failed, "wall_seconds": time.perf_counter() - start,
            "steps": sum(round(estimate_steps(c)) for c in to_run)}
        if report.interrupted:
            raise KeyboardInterrupt
        return table

    def run(self, say=print) -> None:
        settings = self.all_settings()
        short_table = self._run(self.plan.short, settings, say)
        rows = build_rows(short_table, [], self.out)
        chosen = long_settings(self.plan, settings, rows)
        long_table = self._run(self.plan.long, chosen, say)
        self.rows = build_rows(short_table, long_table, self.out)
        self.settings = per_setting(self.rows)
        self.chosen = recommend(self.settings)

    def write(self) -> list[Path]:
        out = self.out
        write_csv(self.rows, out / "accuracy.csv")
        write_text_atomic(
            out / "accuracy.md",
            "Per setting, worst over the cases, cheapest first:\n\n"
            + markdown_settings(self.settings)
            + "\nPer setting and case (C_E = 0.05 unless the scene says otherwise):\n\n"
            + markdown_table(self.rows))
        paths = plot(self.rows, self.settings, self.chosen, out)
        data = {"plan": dataclasses.asdict(self.plan), "adaptive_variants": ADAPTIVE_VARIANTS,
                "tolerances": {"energy_rel_error": ENERGY_TOLERANCE, "r2_diff": R2_TOLERANCE,
                               "delta_p": "inside the reference's 95% seed interval"},
                "ran": self.ran, "settings": self.settings, "chosen": self.chosen,
                "rows": self.rows}
        write_json_atomic(out / "accuracy.json", _public(data))
        return [out / "accuracy.csv", out / "accuracy.md", out / "accuracy.json", *paths]

    def report(self) -> str:
        lines = [f"{'setting':26s} {'steps/time':>10s} {'wall s/time':>11s} {'E short':>8s} "
                 f"{'E long':>8s} {'|dR2|':>7s} {'pen/r':>6s} {'steps/c':>7s}  pass"]
        for s in self.settings:
            lines.append(
                f"{s['setting']:26s} {s['steps_per_time']:10.4g} "
                f"{s['wall_seconds_per_time']:11.3g} {_fmt(s['energy_rel_error']):>8s} "
                f"{_fmt(s['energy_rel_error_long']):>8s} {_fmt(s['max_abs_r2_diff'], '.4f'):>7s} "
                f"{_fmt(s['max_penetration_over_r'], '.3f'):>6s} {s['steps_per_contact']:7.3g}  "
                + ("yes" if s["passes"] else "no" if s["long_tested"] else
                   "no (energy)" if not s["energy_ok"] else "not long-tested"))
        sub = [s for s in self.settings if s.get("integrator") == "subcycle"]
        if sub:
            ok = [s["setting"] for s in sub if s["passes"]]
            lines.append(
                f"fix nve/subcycle (beside the recommendation, not in it): {len(sub)} settings, "
                f"energy error {min(s['energy_rel_error'] for s in sub):.2g} to "
                f"{max(s['energy_rel_error'] for s in sub):.2g} (short), "
                f"{min(s['wall_seconds_per_time'] for s in sub):.3g} to "
                f"{max(s['wall_seconds_per_time'] for s in sub):.3g} wall s per time unit; "
                f"passing every tolerance: {', '.join(ok) if ok else 'none'}")
        if self.only == "subcycle":
            lines.append("no recommendation: --subcycle-only runs no Verlet setting but the "
                         "reference")
        elif self.chosen is None:
            lines.append("no setting passes every tolerance")
        else:
            c = self.chosen
            ref = next(s for s in self.settings if s["setting"] == REFERENCE.label)
            lines.append(
                f"recommended: {c['setting']} (dt = {c['dt']:g}, delta_max/r = "
                f"{c['delta_max_over_r']:g}, K = {c['K']:.4g}, {c['steps_per_contact']:.3g} "
                f"steps per contact): {ref['steps_per_time'] / c['steps_per_time']:.3g}x fewer "
                f"steps per time unit than the reference")
        return "\n".join(lines)


def plan_text(plan: Plan, scene_file: SceneFile, only: str | None = None) -> str:
    """What the plan runs: tiers, settings, cases and steps."""
    study = Study(plan, scene_file, Path("."), 1, only=only)
    settings = study.all_settings()
    to_run, _ = tier_cases(scene_file, settings, plan.short)
    steps = sum(estimate_steps(c) for c in to_run)
    ids = sorted({(c.scene.effects.gravity.C_E, c.scene.effects.collisions.C_I)
                  for c in to_run})
    ids = [f"(C_E {ce:g}, C_I {ci:g})" for ce, ci in ids]
    n_sub = len(plan.subcycle_dts) * len(plan.subcycle_substeps)
    subcycle = (f"{len(plan.subcycle_dts)} dt x {len(plan.subcycle_substeps)} sub-step counts "
                f"of fix nve/subcycle at delta_max/r = {SUBCYCLE_DELTA:g} (dt "
                f"{', '.join(f'{d:g}' for d in plan.subcycle_dts)}; sub-steps "
                f"{', '.join(map(str, plan.subcycle_substeps))})") if n_sub else ""
    if only == "subcycle":
        what = f"the reference + {subcycle}"
    else:
        what = (f"{len(plan.dts)} dt x {len(plan.deltas)} stiffness + "
                f"{len(plan.adaptive) * len(plan.deltas)} adaptive"
                + (f" + {subcycle}" if n_sub else ""))
    lines = [f"accuracy study ({plan.mode}{', subcycle only' if only else ''}): "
             f"{len(settings)} settings ({what}), cases {', '.join(ids)}",
             f"  short tier: {plan.short.duration:g} time units, seeds "
             f"{list(plan.short.seeds)}, {len(to_run)} runs, {steps:.3g} steps",
             f"  long tier: {plan.long.duration:g} time units (window "
             f"{plan.long.duration / 2:g}-{plan.long.duration:g}), seeds {list(plan.long.seeds)}, "
             + ("every setting" if plan.long_all else
                "the reference and every fix nve/subcycle setting" if only == "subcycle" else
                f"the reference, the {plan.candidates} cheapest passing the energy test"
                + (", the coarsest dt of each stiffness" if plan.contrast else "")
                + (", every fix nve/subcycle setting" if n_sub else ""))]
    if plan.long_all:
        long_runs, _ = tier_cases(scene_file, settings, plan.long)
        lines[-1] += (f": {len(long_runs)} runs, at least "
                      f"{sum(estimate_steps(c) for c in long_runs):.3g} steps")
    return "\n".join(lines)


def main(args) -> int:
    """The ``accuracy`` subcommand (arguments parsed by :mod:`workflow.cli`)."""
    mode = "quick" if args.quick else "full" if args.full else "default"
    plan = PLANS[mode]
    scene_file = _scene_file(args.scene, parse_sets(args.sets))
    jobs = args.jobs or os.cpu_count() or 1
    # every case must be valid before anything runs
    only = "subcycle" if getattr(args, "subcycle_only", False) else None
    if only and not plan.subcycle_dts:
        raise SceneError(f"--subcycle-only: the {mode} plan has no fix nve/subcycle settings")
    study = Study(plan, scene_file, args.out, jobs, bars=False if args.no_bars else None,
                  only=only)
    for tier in (plan.short, plan.long):
        tier_cases(scene_file, study.all_settings(), tier)
    print(plan_text(plan, scene_file, only))
    if args.plan:
        return 0
    start = time.perf_counter()
    study.run(say=lambda text: print(text, file=sys.stderr, flush=True))
    paths = study.write()
    print(study.report())
    print(f"study wall time {time.perf_counter() - start:.0f} s; wrote "
          + ", ".join(str(p) for p in paths))
    failed = [c for t in study.ran.values() for c in t["failed"]]
    if failed:
        print("failed: " + ", ".join(failed), file=sys.stderr)
        return 1
    return 0
