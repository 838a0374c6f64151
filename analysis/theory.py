"""The paper's closed-form predictions for one case (doc/model.md 2).

The formulas are defined once, in :mod:`physics`; :func:`case_theory` evaluates
them from a case's ``summary.json``.
"""

from __future__ import annotations

from physics import delta_p_theory, knudsen_number, mean_free_path, round_trip_time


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
