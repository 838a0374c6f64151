"""Least-squares Maxwell-Boltzmann fits of velocity histograms, and their R^2 (doc/model.md 1).

The paper fits the normalised histogram (PDF) of v_x over the snapshots
between 250 and 500 time units with the 1D Maxwell-Boltzmann

    f(v) = sqrt(m / (2 pi kT)) exp(-m v^2 / (2 kT)),

kT free, by least squares, and reports R^2 = 1 - SS_res / SS_tot. Here the
model is averaged over each bin (the difference of the cumulative
distribution across the bin, divided by the bin width) rather than sampled at
the bin centre, so that a finite bin width does not bias kT; for narrow bins
the two agree. The same code fits the 2D (or 3D) speed distribution, a chi
distribution with ``dimension`` degrees of freedom:
f(s) = (m s / kT) exp(-m s^2 / (2 kT)) in 2D.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, special

#: default histogram: 41 bins over +-4 rms for a component, 41 over [0, 3 rms] for the speed.
#: An odd count centres a bin on v = 0 and keeps every edge off +-rms, where the
#: C_I = 0 gas has all its samples (+-v0 with rms = v0).
DEFAULT_BINS = 41
COMPONENT_SPAN = 4.0
SPEED_SPAN = 3.0


def component_cdf(v: np.ndarray, kT: float, m: float) -> np.ndarray:
    """Cumulative distribution of one velocity component of a Maxwell-Boltzmann gas."""
    return 0.5 * (1.0 + special.erf(np.asarray(v) * math.sqrt(m / (2.0 * kT))))


def speed_cdf(s: np.ndarray, kT: float, m: float, dimension: int = 2) -> np.ndarray:
    """Cumulative distribution of the speed (chi distribution with ``dimension`` dof)."""
    s = np.maximum(np.asarray(s, dtype=float), 0.0)
    return special.gammainc(0.5 * dimension, m * s * s / (2.0 * kT))


def component_pdf(v, kT: float, m: float) -> np.ndarray:
    """The paper's 1D Maxwell-Boltzmann density ``sqrt(m/(2 pi kT)) exp(-m v^2/(2 kT))`` (1/velocity)."""
    v = np.asarray(v, dtype=float)
    return math.sqrt(m / (2.0 * math.pi * kT)) * np.exp(-m * v * v / (2.0 * kT))


def model_cdf(v: np.ndarray, kT: float, m: float, kind: str, dimension: int = 2) -> np.ndarray:
    """Cumulative distribution of a component (``kind="component"``) or of the speed."""
    if kind == "component":
        return component_cdf(v, kT, m)
    return speed_cdf(v, kT, m, dimension)


def bin_model(edges: np.ndarray, kT: float, m: float, kind: str, dimension: int = 2) -> np.ndarray:
    """Bin-averaged model density: (CDF(e_{i+1}) - CDF(e_i)) / width (1/velocity)."""
    return np.diff(model_cdf(edges, kT, m, kind, dimension)) / np.diff(edges)


def histogram_edges(samples: np.ndarray, kind: str, bins: int = DEFAULT_BINS) -> np.ndarray:
    """Bin edges from the samples' rms: +-4 rms (component) or [0, 3 rms] (speed)."""
    x = np.asarray(samples, dtype=float)
    rms = math.sqrt(float(np.mean(x * x))) if x.size else 1.0
    if not rms > 0.0:
        rms = 1.0
    if kind == "component":
        return np.linspace(-COMPONENT_SPAN * rms, COMPONENT_SPAN * rms, bins + 1)
    return np.linspace(0.0, SPEED_SPAN * rms, bins + 1)


def density_histogram(samples: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Counts / (all samples x bin width): a PDF normalised over every sample, in or out of range."""
    counts, _ = np.histogram(samples, bins=edges)
    return counts / (max(len(samples), 1) * np.diff(edges))


def r_squared(observed: np.ndarray, model: np.ndarray) -> float:
    """Coefficient of determination ``1 - SS_res / SS_tot`` (nan when SS_tot = 0)."""
    ss_res = float(np.sum((observed - model) ** 2))
    ss_tot = float(np.sum((observed - observed.mean()) ** 2))
    return 1.0 - ss_res / ss_tot if ss_tot > 0 else math.nan


@dataclass
class MBFit:
    """A Maxwell-Boltzmann fit of a velocity histogram.

    Attributes
    ----------
    kind : str
        ``"component"`` (v_x or v_y, signed) or ``"speed"``.
    kT : float
        Fitted temperature (energy).
    kT_err : float
        One standard error of ``kT`` from the least-squares covariance (energy).
    r2 : float
        Coefficient of determination of the fit (-).
    edges : ndarray
        Bin edges (velocity).
    pdf : ndarray
        Measured density per bin (1/velocity).
    model : ndarray
        Fitted model averaged over each bin (1/velocity).
    n_samples : int
        Velocity values in the histogram.
    kT_moment : float
        ``m <v^2>`` (component) or ``m <s^2> / dimension`` (speed): the
        temperature from the second moment, to compare with ``kT`` (energy).
    """

    kind: str
    kT: float
    kT_err: float
    r2: float
    edges: np.ndarray
    pdf: np.ndarray
    model: np.ndarray
    n_samples: int
    kT_moment: float
    m: float = 1.0
    dimension: int = 2
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """Scalars for ``summary.json``."""
        d = {"kT": self.kT, "kT_err": self.kT_err, "r2": self.r2,
             "kT_moment": self.kT_moment, "n_samples": self.n_samples, "bins": len(self.pdf)}
        d.update(self.extra)
        return d


def fit_histogram(edges: np.ndarray, pdf: np.ndarray, m: float, kind: str,
                  dimension: int = 2, kT0: float = 1.0) -> tuple[float, float, float, np.ndarray]:
    """Least-squares fit of a binned density with kT free.

    Returns
    -------
    tuple
        ``(kT, kT_err, r2, model)``; nan values when the fit fails.
    """
    def residual(p):
        return bin_model(edges, math.exp(p[0]), m, kind, dimension) - pdf

    try:
        # kT = exp(p) keeps the temperature positive without bounds
        sol = optimize.least_squares(residual, x0=[math.log(max(kT0, 1e-12))], method="lm")
    except (ValueError, RuntimeError):
        return math.nan, math.nan, math.nan, np.full_like(pdf, math.nan)
    kT = math.exp(sol.x[0])
    model = bin_model(edges, kT, m, kind, dimension)
    dof = max(len(pdf) - 1, 1)
    s2 = float(np.sum(sol.fun ** 2)) / dof
    jac = sol.jac[:, 0] / kT  # d model / d kT, since p = log kT
    jtj = float(np.sum(jac * jac))
    kT_err = math.sqrt(s2 / jtj) if jtj > 0 else math.nan
    return kT, kT_err, r_squared(pdf, model), model


def fit_maxwell_boltzmann(samples, m: float = 1.0, kind: str = "component",
                          dimension: int = 2, bins: int = DEFAULT_BINS,
                          edges: np.ndarray | None = None) -> MBFit:
    """Histogram velocity samples and fit the Maxwell-Boltzmann with kT free.

    Parameters
    ----------
    samples : array_like
        Velocity components (signed, ``kind="component"``) or speeds
        (``kind="speed"``), velocity units; pooled over particles and frames.
    m : float
        Particle mass.
    kind : {"component", "speed"}
    dimension : int
        Degrees of freedom of the speed distribution (2 in the paper's box).
    bins : int
        Number of bins when ``edges`` is not given.
    edges : ndarray, optional
        Bin edges (velocity); default from :func:`histogram_edges`.

    Returns
    -------
    MBFit
    """
    if kind not in ("component", "speed"):
        raise ValueError(f"kind must be 'component' or 'speed', not {kind!r}")
    x = np.asarray(samples, dtype=float).ravel()
    if edges is None:
        edges = histogram_edges(x, kind, bins)
    pdf = density_histogram(x, edges)
    second = float(np.mean(x * x)) if x.size else math.nan
    kT_moment = m * second if kind == "component" else m * second / dimension
    if x.size == 0:
        nan = math.nan
        return MBFit(kind, nan, nan, nan, edges, pdf, np.full_like(pdf, nan), 0, nan, m, dimension)
    kT, kT_err, r2, model = fit_histogram(edges, pdf, m, kind, dimension,
                                          kT0=kT_moment if kT_moment > 0 else 1.0)
    return MBFit(kind, kT, kT_err, r2, edges, pdf, model, int(x.size), kT_moment, m, dimension)


def null_r2_band(fit: MBFit, n_eff: int, n_draws: int = 200, seed: int = 0,
                 quantiles=(0.05, 0.5, 0.95)) -> np.ndarray:
    """R^2 that a perfect Maxwell-Boltzmann gas would give with this much data.

    Draws ``n_draws`` histograms of ``n_eff`` independent samples from the
    fitted distribution (multinomial over the same bins, plus one bin for
    the samples outside them), fits each like the data and returns the
    quantiles of their R^2. A claim such as "R^2 >= 0.99" can only be
    resolved when even a perfect gas reaches it with this much data.

    Parameters
    ----------
    fit : MBFit
        The fit of the data (its kT, bins and kind are reused).
    n_eff : int
        Number of independent velocity samples behind the histogram.

    Returns
    -------
    ndarray
        R^2 quantiles (-), nan when the fit is undefined.
    """
    if not (np.isfinite(fit.kT) and n_eff >= 1):
        return np.full(len(quantiles), math.nan)
    edges = fit.edges
    p_in = np.diff(model_cdf(edges, fit.kT, fit.m, fit.kind, fit.dimension))
    p = np.append(p_in, max(0.0, 1.0 - float(p_in.sum())))
    p = p / p.sum()
    rng = np.random.default_rng(seed)
    counts = rng.multinomial(int(n_eff), p, size=n_draws)[:, :-1]
    width = np.diff(edges)
    r2 = np.empty(n_draws)
    for i in range(n_draws):
        pdf = counts[i] / (n_eff * width)
        r2[i] = fit_histogram(edges, pdf, fit.m, fit.kind, fit.dimension, kT0=fit.kT)[2]
    return np.quantile(r2[np.isfinite(r2)], quantiles) if np.isfinite(r2).any() else \
        np.full(len(quantiles), math.nan)
