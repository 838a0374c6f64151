"""The paper's closed-form predictions, in the scene's units (LAMMPS ``units lj``).

Every function takes plain numbers (or a case's ``summary.json`` as a dict
through :func:`case_theory`) so that it can be checked by hand.
"""

from __future__ import annotations

import math

import numpy as np


def wall_extent(L: float, dimension: int = 2) -> float:
    """Length (2D) or area (3D) of one wall of the cubic box.

    Parameters
    ----------
    L : float
        Side of the box (length).
    dimension : int
        2 or 3.

    Returns
    -------
    float
        ``L ** (dimension - 1)`` (length in 2D, length^2 in 3D).
    """
    return float(L) ** (int(dimension) - 1)


def box_volume(L: float, dimension: int = 2) -> float:
    """Area (2D) or volume (3D) of the box, ``L ** dimension``."""
    return float(L) ** int(dimension)


def delta_p_theory(N: int, m: float, g: float, L: float, dimension: int = 2) -> float:
    """Steady-state pressure difference P_B - P_A = N m g / L (2D), N m g / L^2 (3D) (doc/model.md 2).

    Momentum balance of the whole gas: the walls A and B must together hold
    the gas's weight N m g; per unit wall length (2D) that is N m g / L, per
    unit wall area (3D) N m g / L^2.

    Returns
    -------
    float
        Force / length in 2D (force / area in 3D).
    """
    return N * m * g / wall_extent(L, dimension)


def modified_eos_pressure_b(N: int, kT: float, m: float, g: float, L: float,
                            dimension: int = 2) -> float:
    """Pressure on the downstream wall B from the paper's modified equation of state.

    The paper's eq. (modifEoS) with the ideal-gas term ``N kT``:
    ``P_B V = N kT + N m g L`` (in 2D ``V = L^2``, in 3D ``V = L^3``). The
    many-body (virial) term of eq. (modifiedLocPFin) is not included; see
    :func:`many_body_fraction` for its size.

    Parameters
    ----------
    kT : float
        Temperature in energy units (from the Maxwell-Boltzmann fit or
        ``m <v_x^2>``).

    Returns
    -------
    float
        Force / length (2D), force / area (3D).
    """
    return (N * kT + N * m * g * L) / box_volume(L, dimension)


def many_body_fraction(N: int, r: float, L: float, C_I: float, dimension: int = 2) -> float:
    """Size of the many-body pressure term the modified equation of state leaves out, over N kT / V.

    Second virial coefficient of hard spheres of diameter sigma = 2 r,
    ``B2 = (pi / 2) sigma^2`` in 2D and ``(2 pi / 3) sigma^3`` in 3D, times
    the fraction C_I^2 of encounters that interact (the others pass through
    and carry no collisional momentum): ``P V / (N kT) - 1 = C_I^2 B2 n`` to
    first order in the density ``n = N / V``.

    Returns
    -------
    float
        Dimensionless; 0 at C_I = 0.
    """
    sigma = 2.0 * float(r)
    b2 = math.pi / 2.0 * sigma**2 if int(dimension) == 2 else 2.0 * math.pi / 3.0 * sigma**3
    return float(C_I) ** 2 * b2 * N / box_volume(L, dimension)


def identity_residual(t, impulse_lo, impulse_hi, momentum, total_mass: float,
                      g: float = 0.0) -> float:
    """Max relative residual of the wall-momentum identity along one axis (doc/model.md 2).

    ``I_hi(t) - I_lo(t) = N m g t - (P(t) - P(0))`` for the two walls
    normal to the axis (A, B along x with gravity g; C, D along y; E, F along
    z in 3D, g = 0), divided by the sum of the magnitudes of its terms
    (doc/output_format.md), max over rows.

    Parameters
    ----------
    t, impulse_lo, impulse_hi, momentum : array_like
        Row times (time), accumulated impulses on the two walls and the gas's
        total momentum along the axis (mass length / time).
    total_mass : float
        N m (mass).
    g : float
        Gravity along the axis (length / time^2).

    Returns
    -------
    float
        Dimensionless; exact physics gives round-off (about 1e-12).
    """
    t, i_lo, i_hi, p = (np.asarray(a, dtype=float) for a in (t, impulse_lo, impulse_hi,
                                                               momentum))
    drift = total_mass * g * t
    residual = (i_hi - i_lo) - (drift - (p - p[0]))
    scale = np.abs(i_hi) + np.abs(i_lo) + np.abs(drift) + np.abs(p) + abs(p[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(scale > 0, np.abs(residual) / scale, 0.0)
    return float(np.max(rel)) if rel.size else math.nan


def ideal_gas_pressure(N: int, kT: float, L: float, dimension: int = 2) -> float:
    """Ideal-gas pressure ``N kT / V`` (the paper's eq. for wall A, no gravity)."""
    return N * kT / box_volume(L, dimension)


def mean_free_path(N: int, r: float, L: float, dimension: int = 2) -> float:
    """The paper's primitive mean free path (Discussion).

    In 2D ``l = 1 / (4 sqrt(2) r n)`` with ``n = N / L^2``; for the paper's
    box (N = 400, r = L/100) this is ``L / (16 sqrt(2))`` (about 0.88 at L = 20).
    In 3D the same argument gives ``l = 1 / (sqrt(2) pi (2r)^2 n)``.

    Returns
    -------
    float
        Length, for collision probability 1 (divide by ``C_I^2`` otherwise).
    """
    n = N / box_volume(L, dimension)
    if int(dimension) == 2:
        return 1.0 / (4.0 * math.sqrt(2.0) * r * n)
    return 1.0 / (math.sqrt(2.0) * math.pi * (2.0 * r) ** 2 * n)


def knudsen_number(N: int, r: float, L: float, C_I: float, dimension: int = 2) -> float:
    """Kn = l / (p L) with p = C_I^2, the collision probability per encounter (doc/model.md 2).

    Returns
    -------
    float
        Dimensionless; ``math.inf`` at ``C_I = 0`` (no collisions).
    """
    p = float(C_I) ** 2
    if p == 0.0:
        return math.inf
    return mean_free_path(N, r, L, dimension) / (p * L)


def round_trip_time(L: float, r: float, v0: float) -> float:
    """Time of a free flight A -> B -> A at speed ``v0`` (doc/model.md 2, C_I = 0).

    The particle's surface touches the walls, so its centre travels
    ``L - 2 r`` each way; at C_I = 0 every wall sees the same particles
    return with this period, which is why the paper's pressure oscillates.

    Returns
    -------
    float
        Time.
    """
    return 2.0 * (L - 2.0 * r) / v0


def mean_speed(kT: float, m: float, dimension: int = 2) -> float:
    """Mean speed of a Maxwell-Boltzmann gas: sqrt(pi kT / (2m)) in 2D, sqrt(8 kT / (pi m)) in 3D."""
    if int(dimension) == 2:
        return math.sqrt(math.pi * kT / (2.0 * m))
    return math.sqrt(8.0 * kT / (math.pi * m))


def mean_free_time(N: int, r: float, L: float, C_I: float, kT: float, m: float,
                   dimension: int = 2) -> float:
    """Mean time between interacting encounters, ``l / (C_I^2 <|v|>)``.

    Returns
    -------
    float
        Time; ``math.inf`` at ``C_I = 0``.
    """
    p = float(C_I) ** 2
    if p == 0.0:
        return math.inf
    return mean_free_path(N, r, L, dimension) / (p * mean_speed(kT, m, dimension))


def case_theory(summary: dict) -> dict:
    """The theory values of one case from its ``summary.json`` parameters.

    Returns
    -------
    dict
        ``delta_p_theory`` (force/length), ``mean_free_path`` (length),
        ``Kn`` (-, ``inf`` at C_I = 0), ``round_trip_time`` (time).
    """
    d = int(summary.get("dimension", 2))
    N, m, g, L, r = (summary[k] for k in ("N", "m", "g", "L", "r"))
    return {
        "delta_p_theory": delta_p_theory(N, m, g, L, d),
        "mean_free_path": mean_free_path(N, r, L, d),
        "Kn": knudsen_number(N, r, L, summary["C_I"], d),
        "round_trip_time": round_trip_time(L, r, summary.get("v0", 1.0)),
    }
