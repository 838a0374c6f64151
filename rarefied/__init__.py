"""Rarefied gas under weak gravity with stochastic soft-sphere collisions, on LAMMPS.

The project's Python side: :mod:`rarefied.lmp` starts LAMMPS with the
project's plugin loaded; ``workflow`` and ``analysis`` build on it.
"""
