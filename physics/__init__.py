"""Every physical quantity of the project, defined once (doc/model.md 1, 2).

A light module (NumPy only) that both :mod:`workflow` and :mod:`analysis`
use: the wall pressures, P_B - P_A over a window, the momentum identities per
axis, the energy error, the wall extent, N m g / L and the equations of state.
Functions take plain numbers or arrays over the rows of ``walls.csv``.
"""

from .quantities import (  # noqa: F401
    AXES,
    HENDERSON_SERIES,
    box_volume,
    compressibility_factor,
    delta_p_theory,
    energy_rel_error,
    excess_pressure_hypothesis,
    hard_disk_wall_pressure,
    henderson_contact_value,
    henderson_z,
    ideal_gas_pressure,
    identity_residuals,
    interacting_collision_rate,
    knudsen_number,
    many_body_fraction,
    mean_free_path,
    mean_free_time,
    mean_speed,
    modified_eos_pressure_b,
    momentum_residual,
    packing_fraction,
    round_trip_time,
    stochastic_bulk_excess,
    stochastic_contact_value,
    stochastic_virial_excess,
    finite_box_excess,
    running_pressure,
    wall_extent,
    window_delta_p,
    window_pressure,
    windowed_pressure,
)
