"""One case folder -> every analysis of it, its results in ``analysis.json`` (by summary.json)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import physics
import numpy as np

from . import theory, transients
from .io import CaseDump, OutputFormatError, read_summary, read_walls, write_json_atomic
from .maxwell import DEFAULT_BINS
from .pressure import WallPressure
from .stats import Interval, wilson_interval
from .velocity import default_window, velocity_distribution

#: bumped when the analysis's results change meaning
ANALYSIS_VERSION = "1"

#: keys of the analysis's results; a summary.json written by an older version of
#: the analysis may still hold them, and they are not read from there
ANALYSIS_KEYS = ("mb", "mb_vy", "mb_speed", "delta_p_ci", "delta_p_err", "delta_p_ci_method",
                 "pressure_steady", "Kn", "mean_free_path", "eos", "periodic_memory",
                 "periodic_memory_noise", "running_range", "contact_fraction",
                 "free_flight_fraction", "mean_vx", "interacting_fraction",
                 "interacting_fraction_ci", "analysis")


@dataclass
class CaseResult:
    """Everything the report needs about one completed case.

    Attributes
    ----------
    folder : Path
        The case folder.
    summary : dict
        What the report reads: the workflow's record (``summary.json``) with the
        analysis's results (``results``) over it.
    results : dict
        The analysis's results alone, as written to ``analysis.json``.
    pressure : MDAnalysis.analysis.results.Results
        :class:`analysis.pressure.WallPressure` results.
    velocity : MDAnalysis.analysis.results.Results or None
        :func:`analysis.velocity.velocity_distribution` results (those of
        :class:`~analysis.velocity.VelocityDistribution`); None without a dump.
    velocity_window : (float, float) or None
        Time window of the velocity histograms (time).
    notes : list of str
        Deviations from doc/output_format.md noticed while reading.
    transient : dict or None
        The series of :func:`analysis.transients.case_series` (p_x, excess kurtosis of
        v_x and v_y, interacting collisions per particle, every row); None without the
        velocity moments in walls.csv.
    """

    folder: Path
    summary: dict
    pressure: object
    velocity: object | None
    velocity_window: tuple | None
    notes: list = field(default_factory=list)
    results: dict = field(default_factory=dict)
    transient: dict | None = None

    @property
    def case_id(self) -> str:
        return str(self.summary.get("case_id", self.folder.name))

    @property
    def C_E(self) -> float:
        return float(self.summary["C_E"])

    @property
    def C_I(self) -> float:
        return float(self.summary["C_I"])

    @property
    def seed(self):
        return self.summary.get("seed")

    @property
    def delta_p_ci(self) -> Interval:
        return self.pressure.delta_p_ci

    def value(self, dotted: str) -> float:
        """A number of the summary by dotted key (``"mb.r2"``); nan when absent or null."""
        return dotted_value(self.summary, dotted)


def dotted_value(record: dict, dotted: str) -> float:
    """A number of a nested record by dotted key (``"mb.r2"``); nan when absent or null."""
    cur = record
    for part in dotted.split("."):
        if not isinstance(cur, dict) or part not in cur:
            return math.nan
        cur = cur[part]
    try:
        return float(cur) if cur is not None else math.nan
    except (TypeError, ValueError):
        return math.nan


REQUIRED_SUMMARY = ("C_E", "C_I", "dt", "duration", "N", "L", "r", "m", "g")


def free_flight_half_width(v0: float, g: float, L: float) -> float:
    """Half-width of the band of |v_x| a particle without collisions can have (velocity).

    Energy conservation in gravity: v_x^2 changes by at most 2 g L across the
    box, so |v_x| stays within v0 - sqrt(v0^2 - 2 g L) of v0; 1e-3 v0 more
    allows for the integrator.
    """
    return v0 - math.sqrt(max(v0 * v0 - 2.0 * abs(g) * L, 0.0)) + 1e-3 * v0


def analyse_case(folder: Path, window=None, bins: int = DEFAULT_BINS, n_null: int = 200,
                 write: bool = True) -> CaseResult:
    """Run every analysis of one completed case and (by default) write the results back.

    Parameters
    ----------
    folder : Path
        ``OUT/<case_id>/`` with ``summary.json`` of status ``completed``.
    window : (float, float), optional
        Time window of the velocity histograms; default the paper's 250-500,
        or the last half of a shorter run (time).
    bins : int
        Bins of the velocity histograms.
    n_null : int
        Synthetic histograms for the R^2 band of a perfect Maxwellian.
    write : bool
        Write the results to ``analysis.json`` in the case folder (``summary.json``,
        the workflow's record, is never rewritten).

    Returns
    -------
    CaseResult
    """
    folder = Path(folder)
    summary = read_summary(folder / "summary.json")
    missing = [k for k in REQUIRED_SUMMARY if k not in summary or summary[k] is None]
    if missing:
        raise OutputFormatError(f"{folder / 'summary.json'}: missing key(s) {', '.join(missing)}")
    for k in ANALYSIS_KEYS:
        summary.pop(k, None)
    notes: list[str] = []
    d = int(summary.get("dimension", 2))
    N, m, g, L, r = int(summary["N"]), float(summary["m"]), float(summary["g"]), \
        float(summary["L"]), float(summary["r"])
    v0 = float(summary.get("v0", 1.0))
    C_I = float(summary["C_I"])
    walls = read_walls(folder / "walls.csv", d)
    duration = float(summary["duration"])
    steady = summary.get("steady_window")
    if not (isinstance(steady, (list, tuple)) and len(steady) == 2):
        notes.append("summary.json has no steady_window: the last half of the run is used")
        steady = (0.5 * duration, duration)
    pressure = WallPressure(walls, N, m, g, L, steady, dimension=d, r=r, v0=v0).run().results

    if summary.get("delta_p") is not None and np.isfinite(pressure.delta_p):
        if not math.isclose(summary["delta_p"], pressure.delta_p, rel_tol=1e-9, abs_tol=1e-12):
            notes.append(f"delta_p in summary.json ({summary['delta_p']:.6g}) differs from "
                         f"walls.csv over steady_window ({pressure.delta_p:.6g})")

    velocity, vwindow = None, None
    dump_path = folder / "dump.lammpstrj"
    if dump_path.is_file():
        vwindow = (tuple(window) if window is not None
                   else default_window(duration, summary.get("dumps")))
        with CaseDump(dump_path, float(summary["dt"])) as dump:
            frames = dump.frames_in_window(*vwindow)
            if frames.size == 0:
                notes.append(f"no dump frame in the velocity window {vwindow[0]:g}-"
                             f"{vwindow[1]:g}; frames span {dump.times[0]:g}-{dump.times[-1]:g}")
            else:
                # float32 values, as MDAnalysis holds them (VelocityDistribution)
                v = dump.frames.velocities(d)[frames].astype(float)
                contacts = dump.frames.column("v_contacts")[frames] \
                    if "v_contacts" in dump.frames.columns else None
                velocity = velocity_distribution(
                    v, np.mean(contacts > 0, axis=1) if contacts is not None else None,
                    m=m, dimension=d, bins=bins, n_null=n_null,
                    free_flight=(v0, free_flight_half_width(v0, g, L)))
                # the pooled samples are only needed for v_x (pooled fits, Figure 3)
                velocity.samples = {"vx": velocity.samples["vx"].astype(np.float32)}
                vwindow = (float(dump.times[frames[0]]), float(dump.times[frames[-1]]))

    th = theory.case_theory(summary)
    kT_fit = velocity.vx.kT if velocity is not None else math.nan
    # at C_I = 0 the v_x histogram is not a Maxwellian and its fit means
    # nothing; the kinetic energy still gives kT = m <v^2> / dimension
    use_fit = bool(np.isfinite(kT_fit) and C_I > 0)
    kT_eos = kT_fit if use_fit else pressure.kT_kinetic
    eos_b = physics.modified_eos_pressure_b(N, kT_eos, m, g, L, d)
    ideal_a = physics.ideal_gas_pressure(N, kT_eos, L, d)
    encounters = summary.get("encounters")
    interacting = summary.get("interacting_encounters")
    frac = wilson_interval(int(interacting), int(encounters)) \
        if encounters and interacting is not None else Interval(math.nan, math.nan, math.nan, 0,
                                                                "wilson")
    add = {
        "pressure_steady": pressure.steady,
        "delta_p_ci": [pressure.delta_p_ci.lo, pressure.delta_p_ci.hi],
        "delta_p_err": pressure.delta_p_err,
        "delta_p_ci_method": "95% normal, from the gas momentum fluctuation (analysis/pressure.py)",
        "Kn": th["Kn"],
        "mean_free_path": th["mean_free_path"],
        "eos": {
            "kT": kT_eos,
            "kT_source": "mb" if use_fit else "kinetic energy",
            "P_B_modified_eos": eos_b,
            "P_B_over_eos": pressure.steady.get("B", math.nan) / eos_b if eos_b else math.nan,
            "P_A_ideal": ideal_a,
            "P_A_over_ideal": pressure.steady.get("A", math.nan) / ideal_a if ideal_a else math.nan,
        },
        "periodic_memory": pressure.periodic_memory,
        "periodic_memory_noise": pressure.periodic_memory_noise,
        "running_range": pressure.running_range,
        "interacting_fraction": frac.value,
        "interacting_fraction_ci": [frac.lo, frac.hi],
        "analysis": {
            "version": ANALYSIS_VERSION,
            "delta_p": pressure.delta_p,
            "momentum_residual": pressure.momentum_residual,
            "identity_axes": pressure.identity_axes,
            "energy_rel_error": pressure.energy_rel_error,
            "kT_kinetic": pressure.kT_kinetic,
            "steady_rows": list(pressure.steady_window),
            "velocity_window": list(vwindow) if velocity is not None else None,
        },
    }
    if velocity is not None:
        add["mb"] = velocity.vx.as_dict()
        add["mb_vy"] = velocity.vy.as_dict()
        add["mb_speed"] = velocity.speed.as_dict()
        add["contact_fraction"] = velocity.contact_fraction
        add["free_flight_fraction"] = velocity.free_flight_fraction
        add["mean_vx"] = velocity.mean_vx
    summary.update(add)
    result = CaseResult(folder, summary, pressure, velocity, vwindow, notes, results=add,
                        transient=transients.case_series(walls, N))
    if write:
        write_results(result)
    return result


def write_results(c: CaseResult) -> Path:
    """The analysis's results of one case, ``<case>/analysis.json`` (doc/output_format.md)."""
    return write_json_atomic(c.folder / "analysis.json",
                             {"case_id": c.case_id, "analysis_of": "summary.json", **c.results})
