"""A finished case folder -> ``walls.csv`` and ``summary.json``; all folders -> ``summary.csv``.

The formats are those of ``doc/output_format.md``. ``walls_raw.csv`` is what
the LAMMPS input writes by itself (``fix ave/time``); :func:`write_walls` derives
``walls.csv`` from it: ``time = step * dt`` (LAMMPS's own elapsed time carries
round-off that depends on how the run was split into pieces), the running
pressure ``P_W = I_W / (L_W t)`` recomputed from it, and the windowed pressure
``Pwin_W = dI_W / (L_W dt)`` over each row's interval.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

import physics

from .files import (flatten, num, read_table, write_columns_csv, write_json_atomic,
                    write_table_csv)
from .lammpstrj import count_frames
from .render import MOMENT_COLUMNS, SUBCYCLE_COLUMNS, Derived
from .schema import Case, case_seed, jitter_radius, longest_step

LOG_TAIL_LINES = 30


def wall_length(case: Case) -> float:
    """Length (2D) or area (3D) L_W of any wall of the square box (physics.wall_extent)."""
    return physics.wall_extent(case.scene.box.L, case.scene.box.dimension)


def write_walls(folder: Path, case: Case, derived: Derived) -> dict[str, np.ndarray]:
    """Derive ``walls.csv`` from ``walls_raw.csv`` (written atomically); return its columns."""
    raw = read_table(folder / "walls_raw.csv")
    steps = raw["step"]
    if len(steps) == 0 or steps[0] != 0:
        raise ValueError("walls_raw.csv does not start at step 0")
    # fix ave/time does not check its writes, and a run killed in between leaves fewer
    # rows: the count catches both
    # (an adaptive run's rows go by time, not by a fixed number of steps)
    rows = derived.steps // derived.wall_every + 1
    fixed_dt = not getattr(derived, "adaptive", False)
    if fixed_dt and (len(steps) != rows or steps[-1] != derived.steps):
        raise ValueError(f"walls_raw.csv is incomplete: {len(steps)} rows up to step "
                         f"{int(steps[-1])}, expected {rows} up to step {derived.steps} "
                         "(a write was lost: is the disk full?)")
    # an adaptive run's time is LAMMPS's sum of its steps
    t = raw["time"] if derived.adaptive else steps * case.scene.run.dt
    out: dict[str, np.ndarray] = {"step": steps, "time": t}
    with np.errstate(divide="ignore", invalid="ignore"):
        for wall in derived.walls:
            length = wall_length(case)
            impulse = raw[f"I_{wall}"]
            out[f"I_{wall}"] = impulse
            out[f"hits_{wall}"] = raw[f"hits_{wall}"]
            # the paper's running pressure (doc/model.md 1); walls.csv writes 0 at t = 0,
            # as fix wall/impulse reports it, where it is undefined
            out[f"P_{wall}"] = np.nan_to_num(physics.running_pressure(t, impulse, length), nan=0.0)
            out[f"Pwin_{wall}"] = physics.windowed_pressure(t, impulse, length)
    # the counts of fix nve/subcycle only if it integrated (render.wall_columns)
    for name in ("px", "py", "pz", "ke", "pe", "etotal", "encounters", "interacting",
                 *MOMENT_COLUMNS, *SUBCYCLE_COLUMNS, "dt"):
        if name in raw:
            out[name] = raw[name]
    integer = {"step", "encounters", "interacting", *SUBCYCLE_COLUMNS} | \
        {f"hits_{w}" for w in derived.walls}
    write_columns_csv(folder / "walls.csv", out, integer)
    return out


def check_dump(path: Path, derived: Derived) -> None:
    """Raise ValueError unless the dump holds every frame of its window, each whole.

    LAMMPS stops with an ERROR when a dump write fails (a full disk, measured
    on a 200 kB tmpfs); this check holds whatever wrote or cut the file.
    """
    expected = (derived.dump_last - derived.dump_first) // derived.dump_every + 1
    whole, frames, ends_whole = count_frames(path, derived.N)
    if frames != expected or whole != expected or not ends_whole:
        raise ValueError(f"dump.lammpstrj is incomplete: {whole} whole frames of {derived.N} "
                         f"atoms ({frames} begun), expected {expected} (a write was lost: is "
                         "the disk full?)")


def steady_window(t: np.ndarray) -> tuple[int, int]:
    """Row indices of the steady window: the second half of the run (as the paper's 250-500)."""
    end = len(t) - 1
    start = int(np.searchsorted(t, t[-1] / 2.0))
    return min(start, end - 1) if end > 0 else 0, end


def summarize(folder: Path, rendered, run_info: dict) -> dict:
    """The ``summary.json`` of a completed case (doc/output_format.md)."""
    case, derived = rendered.case, rendered.derived
    walls = write_walls(folder, case, derived)
    if derived.dump_every is not None and not getattr(derived, "adaptive", False):
        check_dump(folder / "dump.lammpstrj", derived)
    t = walls["time"]
    s = case.scene
    if len(t) < 2:
        raise ValueError("walls_raw.csv has fewer than 2 rows")
    i0, i1 = steady_window(t)
    delta_p = None
    length = wall_length(case)
    if "I_A" in walls and "I_B" in walls:
        delta_p = physics.window_delta_p(t, walls["I_A"], walls["I_B"], length, i0, i1)
    energy_rel_error = physics.energy_rel_error(walls["etotal"])
    total_mass = derived.N * s.particles.mass
    summary = parameters(case, rendered)
    summary.update({
        "status": "completed",
        "pressure": {w: float(walls[f"P_{w}"][-1]) for w in derived.walls},
        "hits": {w: int(walls[f"hits_{w}"][-1]) for w in derived.walls},
        "steady_window": [float(t[i0]), float(t[i1])],
        "delta_p": delta_p,
        # momentum balance in steady state, doc/model.md 2: P_B - P_A = N m g / L (2D)
        "delta_p_theory": physics.delta_p_theory(derived.N, s.particles.mass, derived.g,
                                                 s.box.L, s.box.dimension),
        # nan (no walled axis) is written as null
        "momentum_residual": physics.momentum_residual(walls, total_mass, derived.g),
        "energy_rel_error": energy_rel_error if np.isfinite(energy_rel_error) else None,
        "encounters": int(walls["encounters"][-1]),
        "interacting_encounters": int(walls["interacting"][-1]),
        "wall_seconds": run_info.get("wall_seconds"),
        "steps_per_second": run_info.get("steps_per_second"),
        "ranks": run_info.get("ranks"),
        "max_penetration": run_info.get("max_penetration"),
    })
    if getattr(derived, "subcycle", False):
        # fix nve/subcycle's final counts, and its largest step-safety ratio (below 1:
        # no encounter can have begun unseen within a step)
        summary["subcycle"] = {name: int(walls[name][-1]) for name in SUBCYCLE_COLUMNS}
        summary["subcycle"]["max_step_safety"] = run_info.get("max_step_safety")
    if derived.adaptive:
        # the steps an adaptive run took, and the time they added up to
        summary["steps"] = int(walls["step"][-1])
        summary["end_time"] = float(t[-1])
    return summary


def parameters(case: Case, rendered) -> dict:
    """The identity and parameters of a case, after derivation."""
    s, d = case.scene, rendered.derived
    return {
        "status": None,
        "case_id": case.case_id, "scene": case.scene_name, "preset": case.preset,
        "protocol": case.protocol,
        "C_E": s.effects.gravity.C_E, "C_I": s.effects.collisions.C_I,
        "seed": s.particles.seed,
        # the initial state and how the case's seed follows from particles.seed: the seed
        # numpy drew the initial state from and the pair style's draws took (doc/model.md 1)
        "start": s.particles.start, "jitter": jitter_radius(s),
        "seeding": s.particles.seeding, "case_seed": case_seed(s),
        "dt": s.run.dt, "steps": d.steps,
        "duration": s.run.duration, "N": d.N, "L": s.box.L, "r": d.r, "m": s.particles.mass,
        "v0": s.particles.v0, "g": d.g, "K": d.K, "dimension": s.box.dimension,
        "delta_max": d.delta_max, "vicinity": s.effects.collisions.vicinity,
        "grid": list(s.particles.grid), "walls": dict(d.walls),
        "wall_interval": s.outputs.wall_interval,
        "dumps": None if s.outputs.dumps is None else {
            "window": [w * s.run.duration for w in s.outputs.dumps.window],
            "interval": s.outputs.dumps.interval},
        "video": None if d.video_every is None else {
            "interval": s.outputs.video.interval, "fps": s.outputs.video.fps,
            "frames": d.video_frames},
        "contact_time": d.contact_time,
        # a contact can begin on the longest step (schema.check_contact_resolution);
        # fix nve/subcycle solves a contact exactly or in run.substeps RK4 sub-steps
        "steps_per_contact": s.run.substeps if s.run.integrator == "subcycle"
        else d.contact_time / longest_step(s),
        "integrator": s.run.integrator,
        "substeps": s.run.substeps if s.run.integrator == "subcycle" else None,
        "adaptive": None if s.run.adaptive is None else dataclasses.asdict(s.run.adaptive),
        "swept": dict(case.swept),
        "code_version": rendered.code_version,
        "cache_key": rendered.cache_key,
    }


def failed_summary(case: Case, rendered, error: str, log_tail: str) -> dict:
    """The ``summary.json`` of a failed case: its parameters, the error and the log tail."""
    summary = parameters(case, rendered)
    summary.update({"status": "failed", "error": error, "log_tail": log_tail})
    return summary


def log_tail(folder: Path, lines: int = LOG_TAIL_LINES) -> str:
    """The last lines of the case's log.lammps (empty if there is none)."""
    path = folder / "log.lammps"
    if not path.exists():
        return ""
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])


def case_records(out: Path) -> dict[str, dict]:
    """The ``summary.json`` of every case folder of ``out`` (not the hidden ones), by folder
    name; a file that cannot be read or is no JSON object is left out."""
    records = {}
    for path in sorted(out.glob("*/summary.json")) if out.is_dir() else []:
        if path.parent.name.startswith("."):
            continue
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        if isinstance(data, dict):
            records[path.parent.name] = data
    return records


def write_summary_csv(out: Path) -> Path:
    """Rebuild ``out/summary.csv`` from every ``out/*/summary.json``, sorted by case_id.

    The workflow's record of each case, one row each (the analysis writes its own
    table, ``analysis.csv``).
    """
    rows = [flatten(data) for data in case_records(out).values()]
    rows.sort(key=lambda r: str(r.get("case_id", "")))
    return write_table_csv(out / "summary.csv", rows)
