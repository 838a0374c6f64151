"""The project's physical quantities, each defined once (doc/model.md 1, 2).

Closed forms take plain numbers; the series functions take NumPy arrays over
the rows of ``walls.csv`` (``time``, ``I_W``, ``px``, ...) and work on whole
columns at once. Units are the scene's (LAMMPS ``units lj``): pressures are
force / length in 2D and force / area in 3D.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

#: the momentum identities of doc/model.md 2: axis -> (lower wall, upper wall,
#: momentum column); gravity acts along x only
AXES = {"x": ("A", "B", "px"), "y": ("C", "D", "py"), "z": ("E", "F", "pz")}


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
    """Steady-state P_B - P_A = N m g / L (2D), N m g / L^2 (3D) (doc/model.md 2).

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
    """Mean speed of a Maxwell-Boltzmann gas: sqrt(pi kT / (2m)) in 2D, sqrt(8 kT / (pi m)) in 3D.
    """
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


# --------------------------------------------------------------------------
# series over the rows of walls.csv


def running_pressure(t, impulse, extent: float) -> np.ndarray:
    """The paper's running pressure ``I_W(t) / (L_W t)`` (doc/model.md 1); nan at t = 0.

    Parameters
    ----------
    t, impulse : array_like
        Row times (time) and the impulse accumulated on the wall (mass length / time).
    extent : float
        The wall's length (2D) or area (3D), :func:`wall_extent`.
    """
    t, impulse = np.asarray(t, dtype=float), np.asarray(impulse, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(t > 0, impulse / (extent * t), np.nan)


def windowed_pressure(t, impulse, extent: float) -> np.ndarray:
    """Pressure over each row's interval since the previous one, ``dI_W / (L_W dt)``; nan in row 0.
    """
    t, impulse = np.asarray(t, dtype=float), np.asarray(impulse, dtype=float)
    out = np.full_like(t, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        out[1:] = np.diff(impulse) / (extent * np.diff(t))
    return out


def window_pressure(t, impulse, extent: float, i0: int, i1: int) -> float:
    """Pressure over the rows i0..i1 from the impulses, ``(I(t1) - I(t0)) / (L_W (t1 - t0))``.

    P_B - P_A over a window is ``window_pressure(B) - window_pressure(A)``.
    """
    return float((impulse[i1] - impulse[i0]) / (extent * (t[i1] - t[i0])))


def window_delta_p(t, impulse_a, impulse_b, extent: float, i0: int, i1: int) -> float:
    """P_B - P_A over the rows i0..i1 (doc/model.md 2): the one definition, used by the
    workflow's ``summary.json`` and by the analysis (:class:`analysis.pressure.WallPressure`).
    """
    return (window_pressure(t, impulse_b, extent, i0, i1)
            - window_pressure(t, impulse_a, extent, i0, i1))


def identity_residuals(walls: Mapping[str, np.ndarray], total_mass: float,
                       g: float) -> dict[str, np.ndarray]:
    """Relative residual of the momentum identity on every walled axis, per row (doc/model.md 2).

    ``I_B - I_A = N m g t - (Px(t) - Px(0))``, ``I_D - I_C = -(Py(t) - Py(0))``
    and in 3D ``I_F - I_E = -(Pz(t) - Pz(0))``, each residual divided by the
    sum of the magnitudes of its terms, ``|I_hi| + |I_lo| + N m |g| t + |P(t)| + |P(0)|``
    (0 where all of them are 0), so that it is a relative round-off error at any row.

    Parameters
    ----------
    walls : mapping of str to ndarray
        Columns ``time``, ``I_W`` and ``px``/``py``/``pz`` of ``walls.csv``.
    total_mass : float
        N m (mass).
    g : float
        Gravity along +x (length / time^2).

    Returns
    -------
    dict of str to ndarray
        Axis (``x``, ``y``, ``z``) -> residual per row (-), for every axis with
        both walls and its momentum column.
    """
    t = np.asarray(walls["time"], dtype=float)
    out = {}
    for axis, (lo, hi, p) in AXES.items():
        if f"I_{lo}" not in walls or f"I_{hi}" not in walls or p not in walls:
            continue
        i_lo = np.asarray(walls[f"I_{lo}"], dtype=float)
        i_hi = np.asarray(walls[f"I_{hi}"], dtype=float)
        mom = np.asarray(walls[p], dtype=float)
        drift = total_mass * g * t if axis == "x" else np.zeros_like(t)
        residual = (i_hi - i_lo) - (drift - (mom - mom[0]))
        scale = np.abs(i_hi) + np.abs(i_lo) + np.abs(drift) + np.abs(mom) + abs(mom[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            out[axis] = np.where(scale > 0, np.abs(residual) / scale, 0.0)
    return out


def momentum_residual(walls: Mapping[str, np.ndarray], total_mass: float, g: float) -> float:
    """Largest :func:`identity_residuals` over rows and axes (-); nan with no walled axis."""
    axes = identity_residuals(walls, total_mass, g)
    return float(max(np.max(r) for r in axes.values())) if axes else math.nan


def energy_rel_error(etotal) -> float:
    """Largest relative total-energy error over the rows, ``max |E - E0| / |E0|`` (-).

    nan if E0 = 0.
    """
    e = np.asarray(etotal, dtype=float)
    if e.size == 0 or e[0] == 0:
        return math.nan
    return float(np.nanmax(np.abs(e - e[0])) / abs(e[0]))


# --------------------------------------------------------------------------
# hard disks (doc/model.md 2)


def henderson_z(eta: float) -> float:
    """Compressibility factor of hard disks at packing eta, Henderson's equation of state.

    ``Z = (1 + eta^2 / 8) / (1 - eta)^2`` (D. Henderson, Mol. Phys. 30, 971 (1975)).
    """
    return (1.0 + eta**2 / 8.0) / (1.0 - eta) ** 2


def hard_disk_wall_pressure(N: int, kT: float, L: float, r: float) -> float:
    """Wall pressure of N hard disks of radius r in the square box of side L (2D).

    Henderson's Z times the ideal wall pressure ``N kT / (L (L - 2 r))``: the
    centres reach a side of ``L - 2 r``, the impulse is spread over the wall's
    length L. Packing ``eta = N pi r^2 / L^2``.
    """
    eta = N * math.pi * r**2 / L**2
    return N * kT * henderson_z(eta) / (L * (L - 2.0 * r))


def packing_fraction(N: int, r: float, L: float) -> float:
    """Area fraction of N disks of radius r in the square box of side L, ``N pi r^2 / L^2`` (-).

    The whole box area L^2, not the area (L - 2 r)^2 the centres reach: with
    it Henderson's Z matches the wall pressure of the finite box at C_I = 1
    (doc/eos.md, "Which area").
    """
    return N * math.pi * r**2 / float(L) ** 2


def compressibility_factor(P: float, N: int, kT: float, L: float, r: float) -> float:
    """Wall pressure over the ideal wall pressure, ``Z = P L (L - 2 r) / (N kT)`` (-) (2D).

    The ideal gas of point centres that reach a square of side ``L - 2 r``
    presses a wall of length L with ``N kT / (L (L - 2 r))``
    (:func:`hard_disk_wall_pressure` with Z = 1); ``Z - 1`` is the excess
    (collisional, virial) part (doc/eos.md).

    Parameters
    ----------
    P : float
        Wall pressure (force / length).
    kT : float
        Temperature (energy), e.g. ``2 <ke> / (2 N)``.
    """
    return P * L * (L - 2.0 * r) / (N * kT)


def excess_pressure_hypothesis(C_I: float, eta: float) -> float:
    """Excess pressure of the stochastic gas if a fraction C_I^2 of encounters act as hard disks.

    ``Z - 1 = C_I^2 (Z_HD(eta) - 1)``, Z_HD :func:`henderson_z` (doc/eos.md):
    exact at second-virial order (each pair collides with probability C_I^2),
    an assumption beyond it.
    """
    return float(C_I) ** 2 * (henderson_z(eta) - 1.0)


#: Henderson's Z expanded in eta: Z = 1 + 2 eta + (25/8) eta^2 + ...; the exact
#: hard-disk values are 2 and 4 (4/3 - sqrt(3)/pi) = 3.1280
HENDERSON_SERIES = (2.0, 25.0 / 8.0)


def stochastic_virial_excess(C_I: float, eta: float) -> float:
    """Excess pressure of the stochastic gas to second order in density, ``Z - 1`` (-) (2D).

    Each pair that meets interacts with probability p = C_I^2, independently
    of the other pairs (every encounter draws its own dice), so every Mayer
    bond of the hard-disk virial series is weighted by p (an equilibrium gas
    of penetrable disks of Boltzmann factor 1 - p in the core):
    B_2 -> p B_2 (one bond), B_3 -> p^3 B_3 (the triangle of three bonds),
    so ``Z - 1 = p 2 eta + p^3 (25/8) eta^2 + O(eta^3)``, the hard-disk
    coefficients of :data:`HENDERSON_SERIES` (doc/eos.md). At C_I = 1 the
    neglected terms are Henderson's remaining ``Z_HD - 1 - 2 eta - (25/8) eta^2``.
    """
    p = float(C_I) ** 2
    c1, c2 = HENDERSON_SERIES
    return p * c1 * eta + p**3 * c2 * eta**2


def stochastic_bulk_excess(C_I: float, eta: float) -> float:
    """Excess pressure of the unbounded stochastic gas, ``Z - 1`` at packing eta (-) (2D).

    Every Mayer bond of the hard-disk virial series is weighted by p = C_I^2, the chance
    that a pair that meets interacts: the second-order term has one bond (p 2 eta), the
    third-order one the triangle of three (p^3 (25/8) eta^2, :data:`HENDERSON_SERIES`),
    and every higher diagram at least four, so Henderson's remaining terms are taken
    with p^4 (an upper bound on their weight, 6e-4 of Z - 1 at C_I = 0.7 in the paper's
    box). At C_I = 1 this is Henderson's ``Z_HD - 1`` exactly (:func:`henderson_z`).
    """
    p = float(C_I) ** 2
    c1, c2 = HENDERSON_SERIES
    rest = henderson_z(eta) - 1.0 - c1 * eta - c2 * eta**2
    return p * c1 * eta + p**3 * c2 * eta**2 + p**4 * rest


def finite_box_excess(C_I: float, N: int, r: float, L: float) -> float:
    """Excess wall pressure ``Z - 1`` of the stochastic gas in the square box (-) (2D).

    ``Z = P L (L - 2 r) / (N kT)`` as :func:`compressibility_factor` measures it. The
    centres reach the square of side ``l = L - 2 r``, at the mean density
    ``n_a = N / l^2``. Within a diameter sigma = 2 r of a wall a disk misses the
    partners the wall cuts off, so the wall adsorbs: to first order in density the
    excess per unit wall length is ``p n_b^2 (2/3) sigma^3`` (the part of the exclusion
    disc beyond the wall, integrated over the distance to it), and over the four walls
    ``n_a = n_b + p n_b^2 (8/3) sigma^3 / l`` fixes the bulk density n_b (corners
    neglected: O(sigma^2 / l^2)). A wall carries the bulk pressure over the length l
    (mechanical equilibrium), so ``Z = (n_b / n_a) (1 + X(eta_b))``, X
    :func:`stochastic_bulk_excess` at the bulk packing ``eta_b = n_b pi r^2``. At
    C_I = 1 this is Henderson's hard-disk equation of state with the same treatment of
    the box (doc/eos.md).
    """
    p = float(C_I) ** 2
    ell = float(L) - 2.0 * float(r)
    sigma = 2.0 * float(r)
    n_a = N / ell**2
    c = p * (8.0 / 3.0) * sigma**3 / ell
    n_b = 2.0 * n_a / (1.0 + math.sqrt(1.0 + 4.0 * c * n_a))
    eta_b = n_b * math.pi * float(r) ** 2
    return (n_b / n_a) * (1.0 + stochastic_bulk_excess(C_I, eta_b)) - 1.0

# --------------------------------------------------------------------------
# kinetic theory of the interacting contacts (doc/model.md 2)


def henderson_contact_value(eta: float) -> float:
    """Contact value g(sigma) of the pair distribution of hard disks at packing eta (-).

    Henderson's ``(1 - 7 eta / 16) / (1 - eta)^2``, the contact value of his equation of
    state (:func:`henderson_z`, Z = 1 + 2 eta g(sigma)).
    """
    return (1.0 - 7.0 * eta / 16.0) / (1.0 - eta) ** 2


def stochastic_contact_value(C_I: float, eta: float) -> float:
    """Contact value of the pair distribution of the stochastic gas, for the pairs about to
    interact (-) (2D).

    A pair that meets interacts with probability p = C_I^2, else passes through, every
    encounter drawing anew; in equilibrium that is the gas of penetrable disks whose
    Boltzmann factor is 1 - p inside the core (:func:`stochastic_virial_excess`). Pairs
    arrive at contact with the density y(sigma) of the cavity function, whose first order
    in density is n times the overlap of two cores at contact, each Mayer bond weighted by
    -p: y = 1 + p^2 (25/16) eta + ..., against Henderson's 1 + (25/16) eta + .... So

        y(sigma) = 1 + C_I^4 (g_H(eta) - 1),

    exact to first order in density and at C_I = 1 (hard disks, Henderson), an
    approximation between (the next terms carry p^3 and higher). It is not the
    interpolation 1 + C_I^2 (g_H - 1), which would weight the partner's neighbours once
    instead of twice.
    """
    return 1.0 + float(C_I) ** 4 * (henderson_contact_value(eta) - 1.0)


def interacting_collision_rate(N: int, r: float, L: float, C_I: float, kT: float,
                               m: float) -> float:
    """Interacting contacts per particle per time unit of the stochastic gas in the
    square box (1 / time) (2D), from the parameters alone.

    Enskog's frequency of hard disks, nu = 2 n sigma g(sigma) sqrt(pi kT / m)
    (sigma = 2 r, sqrt(pi kT / m) the mean relative speed of a 2D Maxwellian), times the
    fraction C_I^2 of arrivals that interact, with the contact value
    :func:`stochastic_contact_value` of the stochastic gas. In the box the centres fill
    the accessible square of side l = L - 2 r, so n = N / l^2 and eta = N pi r^2 / l^2;
    a centre within sigma of its side loses the part of its contact circle beyond it
    (arccos(u / sigma) / pi of it at distance u), on average 4 sigma / (pi l) of the
    contacts over the square. Left out: the walls' adsorption (penetrable disks pile up
    at a wall, by C_I^2 n^2 2 sigma^3 / 3 per unit length, about C_I^2 x 0.9% of the
    particles in the paper's box), which lowers the bulk density and so the rate.

    Returns
    -------
    float
        2 x (contacts per time unit) / N; 0 at C_I = 0.
    """
    sigma = 2.0 * float(r)
    side = float(L) - sigma
    n = N / side**2
    eta = N * math.pi * float(r) ** 2 / side**2
    cut = 1.0 - 4.0 * sigma / (math.pi * side)
    return (float(C_I) ** 2 * 2.0 * n * sigma * stochastic_contact_value(C_I, eta)
            * math.sqrt(math.pi * kT / m) * cut)
