# Builds src_fix/ into one LAMMPS plugin, rarefiedplugin.so, against the LAMMPS
# of the PyPI wheel installed in the Python given as Python_EXECUTABLE.
#
# The wheel's LAMMPSConfig.cmake computes its prefix one directory too high, so
# find_package(LAMMPS) fails as shipped; the wheel is located through Python
# instead. MPI headers and library come from the venv's mpich wheel (the one
# liblammps.so was linked against), never from a system MPI.
cmake_minimum_required(VERSION 3.16)
project(rarefiedplugin LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

if(NOT Python_EXECUTABLE)
  message(FATAL_ERROR "Pass -DPython_EXECUTABLE=<venv>/bin/python (the venv with the lammps wheel)")
endif()

execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
    "import importlib.util, sys; s = importlib.util.find_spec('lammps'); print(s.submodule_search_locations[0] if s else ''); print(sys.prefix)"
  OUTPUT_VARIABLE _py_out OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _py_rc)
string(REPLACE "\n" ";" _py_lines "${_py_out}")
list(GET _py_lines 0 LAMMPS_PY_DIR)
list(GET _py_lines 1 VENV_PREFIX)
if(NOT _py_rc EQUAL 0 OR NOT LAMMPS_PY_DIR)
  message(FATAL_ERROR "The lammps wheel is not installed in ${Python_EXECUTABLE}")
endif()

find_path(LAMMPS_INCLUDE_DIR lammps.h PATHS "${LAMMPS_PY_DIR}/include/lammps" NO_DEFAULT_PATH)
find_library(LAMMPS_LIBRARY NAMES lammps PATHS "${LAMMPS_PY_DIR}" NO_DEFAULT_PATH)
find_path(MPI_INCLUDE_DIR mpi.h PATHS "${VENV_PREFIX}/include" NO_DEFAULT_PATH)
find_library(MPI_LIBRARY NAMES mpi PATHS "${VENV_PREFIX}/lib" NO_DEFAULT_PATH)
foreach(_v LAMMPS_INCLUDE_DIR LAMMPS_LIBRARY MPI_INCLUDE_DIR MPI_LIBRARY)
  if(NOT ${_v})
    message(FATAL_ERROR "${_v} not found under ${LAMMPS_PY_DIR} / ${VENV_PREFIX}")
  endif()
endforeach()
message(STATUS "LAMMPS headers: ${LAMMPS_INCLUDE_DIR}")
message(STATUS "MPI (mpich wheel): ${MPI_LIBRARY}")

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
# the wheel's liblammps is built with these sizes of tagint/bigint
target_compile_definitions(rarefiedplugin PRIVATE LAMMPS_SMALLBIG)
target_include_directories(rarefiedplugin PRIVATE src_fix "${LAMMPS_INCLUDE_DIR}"
                                                  "${MPI_INCLUDE_DIR}")
target_compile_options(rarefiedplugin PRIVATE -Wall -Wextra)
# symbols resolve against the liblammps and libmpi already loaded by the host
target_link_libraries(rarefiedplugin PRIVATE "${LAMMPS_LIBRARY}" "${MPI_LIBRARY}")
set_target_properties(rarefiedplugin PROPERTIES BUILD_RPATH "${LAMMPS_PY_DIR};${VENV_PREFIX}/lib"
                                                INSTALL_RPATH "${LAMMPS_PY_DIR};${VENV_PREFIX}/lib")
target_link_options(rarefiedplugin PRIVATE -Wl,--allow-shlib-undefined)
