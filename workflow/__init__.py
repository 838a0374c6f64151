"""Scenes -> rendered LAMMPS inputs -> runs, for the rarefied-gas study.

:mod:`workflow.lmp` starts LAMMPS from Python with the project's plugin
loaded; :mod:`workflow.plugin` tells LAMMPS where the plugin is.
"""
