"""Confidence intervals used by the ensembles and the verdicts of the report, and their text.

All intervals are two-sided at ``level`` (default 0.95). :func:`fmt` and
:func:`ci_text` are the one way the analysis writes a number or an interval.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats as _stats


@dataclass(frozen=True)
class Interval:
    """An estimate with a two-sided confidence interval.

    Attributes
    ----------
    value : float
        Point estimate (same unit as the data).
    lo, hi : float
        Bounds of the interval; ``nan`` when it cannot be computed.
    n : int
        Number of independent values behind it.
    method : str
        How the interval was made (``"student-t"``, ``"normal"``, ...).
    """

    value: float
    lo: float
    hi: float
    n: int
    method: str

    @property
    def half_width(self) -> float:
        """Half the interval's width (nan when undefined)."""
        return 0.5 * (self.hi - self.lo)

    @property
    def defined(self) -> bool:
        """True when both bounds are finite numbers."""
        return bool(np.isfinite(self.lo) and np.isfinite(self.hi))

    def contains(self, x: float) -> bool:
        """True when ``lo <= x <= hi``."""
        return self.defined and self.lo <= x <= self.hi

    def as_dict(self) -> dict:
        return asdict(self)


def fmt(x: float | None, spec: str = ".4g") -> str:
    """A number for the report: ``format(x, spec)``; ``n/a`` for None or nan, ``inf``, ``-inf``."""
    if x is None or not np.isfinite(x):
        return "n/a" if x is None or not np.isinf(x) else ("inf" if x > 0 else "-inf")
    return f"{x:{spec}}"


def bounds_text(ci: Interval, spec: str = ".4g") -> str:
    """``[lo, hi]``."""
    return f"[{fmt(ci.lo, spec)}, {fmt(ci.hi, spec)}]"


def ci_short(ci: Interval, spec: str = ".4g") -> str:
    """``value [lo, hi]`` without the method (just the value when the interval is undefined):
    the report's short form."""
    if not ci.defined:
        return fmt(ci.value, spec)
    return f"{fmt(ci.value, spec)} {bounds_text(ci, spec)}"


def ci_text(ci: Interval, spec: str = ".4g") -> str:
    """``value [lo, hi] (method)``; ``value (method)`` when zero-width; ``n/a`` without a value."""
    if not np.isfinite(ci.value):
        return "n/a"
    if not ci.defined:
        return f"{fmt(ci.value, spec)} (no interval)"
    if ci.lo == ci.hi:
        return f"{fmt(ci.value, spec)} ({ci.method})"
    how = f"t over {ci.n} seeds" if ci.method == "student-t" else ci.method
    return f"{fmt(ci.value, spec)} {bounds_text(ci, spec)} ({how})"


def t_interval(values, level: float = 0.95) -> Interval:
    """Student-t confidence interval of the mean of independent values.

    Parameters
    ----------
    values : array_like
        Independent measurements (e.g. one per seed); nan entries are dropped.
    level : float
        Confidence level.

    Returns
    -------
    Interval
        Mean and ``mean +- t_{(1+level)/2, n-1} s / sqrt(n)``; bounds are nan
        when fewer than two values remain.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0, "student-t")
    mean = float(x.mean())
    if n < 2:
        return Interval(mean, math.nan, math.nan, n, "student-t")
    sem = float(x.std(ddof=1)) / math.sqrt(n)
    lo, hi = t_bounds(mean, sem, n - 1, level)
    return Interval(mean, float(lo), float(hi), n, "student-t")


def t_bounds(mean, sem, dof: int, level: float = 0.95):
    """``mean + t sem`` at the two Student-t quantiles of ``level`` (``scipy.stats.t.interval``).

    Works elementwise on arrays of means and standard errors; a zero ``sem``
    gives a zero-width interval.
    """
    q_lo, q_hi = _stats.t.interval(level, dof)
    return mean + q_lo * sem, mean + q_hi * sem


def normal_interval(value: float, sigma: float, level: float = 0.95, n: int = 1,
                    method: str = "normal") -> Interval:
    """``value +- z sigma``, z the standard normal quantile at ``(1+level)/2``."""
    if not (np.isfinite(value) and np.isfinite(sigma)):
        return Interval(float(value), math.nan, math.nan, n, method)
    z = float(_stats.norm.ppf(0.5 + level / 2.0))
    return Interval(float(value), float(value - z * sigma), float(value + z * sigma), n, method)


def wilson_interval(successes: int, trials: int, level: float = 0.95) -> Interval:
    """Wilson score interval of a binomial proportion.

    Used for the fraction of encounters drawn to interact, which the model
    makes C_I^2 per encounter (doc/model.md 1).
    """
    if trials <= 0:
        return Interval(math.nan, math.nan, math.nan, 0, "wilson")
    ci = _stats.binomtest(int(successes), int(trials)).proportion_ci(confidence_level=level,
                                                                      method="wilson")
    return Interval(successes / trials, float(ci.low), float(ci.high), int(trials), "wilson")


def slope_interval(x, y, level: float = 0.95) -> Interval:
    """Least-squares slope of ``y`` on ``x`` with its Student-t interval (n - 2 dof).

    Bounds are nan with fewer than three points or fewer than two distinct ``x``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = int(x.size)
    if n < 2 or np.unique(x).size < 2:
        return Interval(math.nan, math.nan, math.nan, n, "ols-slope")
    fit = _stats.linregress(x, y)
    slope = float(fit.slope)
    if n < 3:
        return Interval(slope, math.nan, math.nan, n, "ols-slope")
    lo, hi = t_bounds(slope, float(fit.stderr), n - 2, level)
    return Interval(slope, float(lo), float(hi), n, "ols-slope")


def integrated_autocorrelation_time(series: np.ndarray, max_lag: int | None = None) -> float:
    """Integrated autocorrelation time (in samples) of many parallel series.

    Parameters
    ----------
    series : ndarray, shape (n_samples, n_series)
        E.g. ``v_x^2`` of each particle (columns) over the frames (rows).
    max_lag : int, optional
        Largest lag considered; default ``n_samples - 1``.

    Returns
    -------
    float
        ``tau = 1 + 2 sum_k rho_k``, the sum stopped at the first lag where the
        autocorrelation ``rho_k`` drops below 0.05 (the noise floor of the
        estimate); at least 1. With one sample it is 1.
    """
    a = np.asarray(series, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    n = a.shape[0]
    if n < 2:
        return 1.0
    d = a - a.mean()
    var = float((d * d).mean())
    if var == 0.0:
        # frozen values never decorrelate: every sample repeats the first
        return float(n)
    tau = 1.0
    last = n - 1 if max_lag is None else min(max_lag, n - 1)
    for k in range(1, last + 1):
        rho = float((d[:-k] * d[k:]).mean()) / var
        if rho < 0.05:
            break
        tau += 2.0 * rho
    return min(tau, float(n))


def weighted_slope_interval(x, y, sigma, level: float = 0.95) -> Interval:
    """Weighted least-squares slope of ``y`` on ``x`` with known standard errors ``sigma``.

    The interval is normal, ``slope +- z / sqrt(sum w (x - xbar_w)^2)`` with
    ``w = 1 / sigma^2``: it uses each point's own uncertainty, not the
    scatter about the line (which is near zero when the points share their
    noise, e.g. the same seed at several gravities). Bounds are nan with
    fewer than two distinct ``x``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    s = np.asarray(sigma, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(s) & (s > 0)
    x, y, s = x[ok], y[ok], s[ok]
    n = int(x.size)
    if n < 2 or np.unique(x).size < 2:
        return Interval(math.nan, math.nan, math.nan, n, "weighted slope")
    w = 1.0 / s ** 2
    xm = x - np.sum(w * x) / np.sum(w)
    sxx = float(np.sum(w * xm ** 2))
    slope = float(np.sum(w * xm * y) / sxx)
    return normal_interval(slope, math.sqrt(1.0 / sxx), level, n=n, method="weighted slope")


def weighted_mean_interval(y, sigma, level: float = 0.95, method: str = "inverse-variance mean"
                           ) -> Interval:
    """Inverse-variance weighted mean of ``y`` with standard errors ``sigma``.

    The standard error is ``1 / sqrt(sum w)``, ``w = 1 / sigma^2``, scaled up
    by the Birge ratio ``sqrt(chi^2 / (n - 1))`` when the values scatter more
    than their errors say (never scaled down); the interval is normal.
    """
    y = np.asarray(y, dtype=float)
    s = np.asarray(sigma, dtype=float)
    ok = np.isfinite(y) & np.isfinite(s) & (s > 0)
    y, s = y[ok], s[ok]
    n = int(y.size)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0, method)
    w = 1.0 / s ** 2
    mean = float(np.sum(w * y) / np.sum(w))
    se = math.sqrt(1.0 / float(np.sum(w)))
    if n >= 2:
        birge = float(np.sum(w * (y - mean) ** 2)) / (n - 1)
        se *= math.sqrt(max(1.0, birge))
    return normal_interval(mean, se, level, n=n, method=method)


def family_level(m: int, level: float = 0.95) -> float:
    """Each of ``m`` intervals at ``1 - (1 - level) / m`` (Bonferroni): all ``m`` hold their
    true values together with probability at least ``level``."""
    return 1.0 - (1.0 - level) / max(1, int(m))


def welch_interval(a, b, level: float = 0.95) -> Interval:
    """Difference of means ``mean(a) - mean(b)`` with its Welch t interval.

    The standard error is ``sqrt(s_a^2 / n_a + s_b^2 / n_b)`` and the degrees of
    freedom Welch-Satterthwaite's; bounds are nan with fewer than two values
    in either sample.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    n = int(a.size + b.size)
    if a.size == 0 or b.size == 0:
        return Interval(math.nan, math.nan, math.nan, n, "welch")
    diff = float(a.mean() - b.mean())
    if a.size < 2 or b.size < 2:
        return Interval(diff, math.nan, math.nan, n, "welch")
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    se = math.sqrt(va + vb)
    if se == 0.0:
        return Interval(diff, diff, diff, n, "welch")
    dof = (va + vb) ** 2 / (va ** 2 / (a.size - 1) + vb ** 2 / (b.size - 1))
    lo, hi = t_bounds(diff, se, dof, level)
    return Interval(diff, float(lo), float(hi), n, "welch")
