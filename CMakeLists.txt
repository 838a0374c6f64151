# Builds src_fix/ into one LAMMPS plugin, rarefiedplugin.so, against the LAMMPS that will
# load it: a LAMMPS wheel in a Python environment (-DPython_EXECUTABLE=<env>/bin/python, as
# make setup does), an installed LAMMPS (-DLAMMPS_DIR) or a LAMMPS build folder
# (-DLAMMPS_SOURCE_DIR and -DLAMMPS_BINARY_DIR). cmake/RarefiedLAMMPS.cmake finds it, reads
# its version (refusing one older than the oldest supported) and its C++ string ABI.
# doc/plugin_in_your_lammps.md has the commands.
cmake_minimum_required(VERSION 3.16)
project(rarefiedplugin LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

include(cmake/RarefiedLAMMPS.cmake)

add_library(rarefiedplugin MODULE
  src_fix/rarefiedplugin.cpp
  src_fix/pair_harmonic_stochastic.cpp
  src_fix/fix_stochastic_encounters.cpp
  src_fix/fix_wall_impulse.cpp
  src_fix/fix_nve_subcycle.cpp
  src_fix/contact_math.cpp
  src_fix/cluster_integrator.cpp
  src_fix/contact_clusters.cpp
  src_fix/fix_nve_subcycle_passes.cpp
  src_fix/compute_velocity_moments.cpp)
set_target_properties(rarefiedplugin PROPERTIES PREFIX "" SUFFIX ".so")
# only lammpsplugin_init is exported: calls inside the plugin then bind directly
# instead of through the PLT (measured: a few percent of a step)
set_target_properties(rarefiedplugin PROPERTIES CXX_VISIBILITY_PRESET hidden
                                                VISIBILITY_INLINES_HIDDEN ON)
# LAMMPS's integer sizes, its version for the few guards of API changes, and the string ABI
# its library was compiled with (otherwise every std::string argument fails to resolve)
target_compile_definitions(rarefiedplugin PRIVATE ${RAREFIED_LAMMPS_DEFINITIONS}
                           LAMMPS_VERSION_NUMBER=${RAREFIED_LAMMPS_VERSION}
                           _GLIBCXX_USE_CXX11_ABI=${RAREFIED_CXX11_ABI})
target_include_directories(rarefiedplugin PRIVATE src_fix ${RAREFIED_LAMMPS_INCLUDE_DIRS})
target_compile_options(rarefiedplugin PRIVATE -Wall -Wextra)
# symbols resolve against the liblammps and MPI library already loaded by the host
target_link_libraries(rarefiedplugin PRIVATE ${RAREFIED_LAMMPS_LINK})
set_target_properties(rarefiedplugin PROPERTIES BUILD_RPATH "${RAREFIED_LAMMPS_RPATH}"
                                                INSTALL_RPATH "${RAREFIED_LAMMPS_RPATH}")
target_link_options(rarefiedplugin PRIVATE -Wl,--allow-shlib-undefined)
