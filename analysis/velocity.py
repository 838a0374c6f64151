"""Velocity distributions of a dump over a time window, with Maxwell-Boltzmann fits (doc/model.md 1)."""

from __future__ import annotations

import math

import numpy as np
from MDAnalysis.analysis.base import AnalysisBase
from MDAnalysis.analysis.results import Results

from .maxwell import DEFAULT_BINS, fit_maxwell_boltzmann, null_r2_band
from .stats import integrated_autocorrelation_time

#: the paper's window for the velocity histograms (time units, its Figure 3)
PAPER_WINDOW = (250.0, 500.0)


def default_window(duration: float, dumps: dict | None = None) -> tuple[float, float]:
    """The velocity window a case's analysis uses by default (time): the scene's own dump
    window (``summary.json`` ``dumps.window``, in time), else the paper's 250-500, or the
    last half of a run shorter than 500."""
    window = (dumps or {}).get("window") if isinstance(dumps, dict) else None
    if isinstance(window, (list, tuple)) and len(window) == 2:
        return (float(window[0]), float(window[1]))
    if duration >= PAPER_WINDOW[1]:
        return PAPER_WINDOW
    return (0.5 * duration, float(duration))


class VelocityDistribution(AnalysisBase):
    """Histograms of v_x, v_y and the speed over frames, each fitted by Maxwell-Boltzmann.

    Parameters
    ----------
    atomgroup : MDAnalysis.AtomGroup
        The gas (all atoms of a case's dump).
    m : float
        Particle mass.
    dimension : int
        2 (the paper) or 3.
    bins : int
        Bins per histogram.
    n_null : int
        Synthetic Maxwellian histograms for the R^2 band
        (:func:`analysis.maxwell.null_r2_band`); 0 to skip.
    free_flight : (float, float), optional
        ``(v0, half_width)``: the band ``||v_x| - v0| <= half_width`` in
        which a particle that never collided stays (velocity); its fraction
        of samples is reported.

    Attributes
    ----------
    results.vx, results.vy, results.speed : analysis.maxwell.MBFit
        Fits with kT (energy), kT_err, R^2 (-), the histogram (1/velocity).
    results.samples : dict of str to ndarray
        ``"vx"``, ``"vy"``, ``"speed"`` pooled over frames and atoms (velocity).
    results.mean_vx : float
        Mean v_x (velocity): the gas's drift along gravity.
    results.tau_frames : float
        Integrated autocorrelation time of each particle's v_x^2, in frames.
    results.n_eff : int
        Independent samples behind the v_x histogram:
        ``atoms x frames / tau_frames``.
    results.r2_null : ndarray
        R^2 a perfect Maxwellian gives with ``n_eff`` samples: 5%, 50%, 95%
        quantiles (-).
    results.contact_fraction : float
        Mean fraction of atoms with ``v_contacts > 0`` (in a contact) (-).
    results.free_flight_fraction : float
        Fraction of v_x samples in the free-flight band (-), nan if not asked.
    """

    def __init__(self, atomgroup, m=1.0, dimension=2, bins=DEFAULT_BINS, n_null=200, free_flight=None,
                 **kwargs):
        super().__init__(atomgroup.universe.trajectory, **kwargs)
        self._ag = atomgroup
        self.m = float(m)
        self.dimension = int(dimension)
        self.bins = int(bins)
        self.n_null = int(n_null)
        self.free_flight = free_flight

    def _prepare(self):
        self._v = []
        self._contacts = []

    def _single_frame(self):
        if not self._ts.has_velocities:
            raise ValueError("the dump has no vx vy vz columns")
        self._v.append(np.array(self._ag.velocities[:, : self.dimension], dtype=float))
        c = self._ts.data.get("v_contacts")
        if c is not None:
            self._contacts.append(float(np.mean(np.asarray(c)[self._ag.ix] > 0)))

    def _conclude(self):
        v = np.stack(self._v) if self._v else np.zeros((0, self._ag.n_atoms, self.dimension))
        contacts = np.array(self._contacts) if self._contacts else None
        self.results.update(velocity_distribution(
            v, contacts, m=self.m, dimension=self.dimension, bins=self.bins, n_null=self.n_null,
            free_flight=self.free_flight))


def velocity_distribution(v, contact_fractions=None, m=1.0, dimension=2, bins=DEFAULT_BINS,
                          n_null=200, free_flight=None) -> Results:
    """The histograms and fits of :class:`VelocityDistribution`, from arrays of frames.

    What :class:`VelocityDistribution` computes from an MDAnalysis trajectory,
    here from velocities already read (:func:`analysis.io.read_dump`), so that
    a dump is parsed once; the same arrays give the same numbers.

    Parameters
    ----------
    v : ndarray, shape (frames, atoms, dimension)
        Velocities (velocity), float64 (of float32 values, as MDAnalysis holds them).
    contact_fractions : ndarray, shape (frames,), optional
        Fraction of atoms with ``v_contacts > 0`` in each frame (-).
    m, dimension, bins, n_null, free_flight
        As for :class:`VelocityDistribution`.

    Returns
    -------
    MDAnalysis.analysis.results.Results
        The attributes ``results.*`` of :class:`VelocityDistribution`.
    """
    res = Results()
    dimension = int(dimension)
    n_frames, n_atoms = v.shape[0], v.shape[1]
    vx = v[:, :, 0]
    speed = np.sqrt(np.sum(v * v, axis=2))
    res.samples = {"vx": vx.ravel(), "vy": v[:, :, 1].ravel(), "speed": speed.ravel()}
    res.vx = fit_maxwell_boltzmann(res.samples["vx"], m, "component", dimension, bins)
    res.vy = fit_maxwell_boltzmann(res.samples["vy"], m, "component", dimension, bins)
    res.speed = fit_maxwell_boltzmann(res.samples["speed"], m, "speed", dimension, bins)
    res.mean_vx = float(vx.mean()) if vx.size else math.nan
    res.n_frames = n_frames
    # only collisions change |v_x| (walls flip its sign, gravity bends it
    # slightly), so v_x^2 measures how long a particle's sample repeats
    res.tau_frames = integrated_autocorrelation_time(vx ** 2) if n_frames else math.nan
    res.n_eff = int(max(n_atoms, round(n_atoms * n_frames / res.tau_frames))) \
        if n_frames else 0
    res.r2_null = null_r2_band(res.vx, res.n_eff, n_null) if n_null else np.full(3, math.nan)
    res.vx.extra = {"r2_null_p05": float(res.r2_null[0]), "r2_null_p50": float(res.r2_null[1]),
                    "r2_null_p95": float(res.r2_null[2]), "n_eff": res.n_eff,
                    "frames": n_frames}
    res.contact_fraction = float(np.mean(contact_fractions)) \
        if contact_fractions is not None and len(contact_fractions) else math.nan
    if free_flight is not None and vx.size:
        v0, half = free_flight
        res.free_flight_fraction = float(np.mean(np.abs(np.abs(vx) - v0) <= half))
    else:
        res.free_flight_fraction = math.nan
    return res
