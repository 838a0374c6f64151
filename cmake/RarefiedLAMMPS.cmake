# Finds the LAMMPS that the plugin is built for and describes it to the build:
#
#   a Python environment with a LAMMPS wheel   -DPython_EXECUTABLE=<env>/bin/python
#   an installed LAMMPS (make install)         -DLAMMPS_DIR=<prefix>/lib/cmake/LAMMPS
#   a LAMMPS build folder                      -DLAMMPS_SOURCE_DIR=<lammps>/src
#                                              -DLAMMPS_BINARY_DIR=<its build folder>
#
# Sets, for the plugin target:
#   RAREFIED_LAMMPS_INCLUDE_DIRS  LAMMPS's (and, for a wheel, MPI's) header folders
#   RAREFIED_LAMMPS_DEFINITIONS   LAMMPS's integer sizes (LAMMPS_SMALLBIG, ...) as LAMMPS was built
#   RAREFIED_LAMMPS_LINK          what to link: liblammps and its MPI library (or the target)
#   RAREFIED_LAMMPS_RPATH         where those libraries are at run time
#   RAREFIED_LAMMPS_LIBRARY       the file that holds LAMMPS's symbols (probed for the string ABI)
#   RAREFIED_LAMMPS_VERSION       yyyymmdd of that LAMMPS
#   RAREFIED_CXX11_ABI            0 or 1: the _GLIBCXX_USE_CXX11_ABI LAMMPS was compiled with

# The oldest LAMMPS the plugin builds and loads in (the stable release of 2 Aug 2023;
# tests/test_releases.py runs the plugin's core tests against it)
set(RAREFIED_OLDEST_LAMMPS 20230802)
set(RAREFIED_OLDEST_LAMMPS_NAME "2 Aug 2023")

# yyyymmdd from "20230802", "2025.7.22.4" (a wheel's package version) or "2 Aug 2023" (version.h)
function(rarefied_version_number text out)
  set(months Jan Feb Mar Apr May Jun Jul Aug Sep Oct Nov Dec)
  if(text MATCHES "^([0-9][0-9][0-9][0-9])([0-9][0-9])([0-9][0-9])")
    set(number "${CMAKE_MATCH_1}${CMAKE_MATCH_2}${CMAKE_MATCH_3}")
  elseif(text MATCHES "^([0-9][0-9][0-9][0-9])\\.([0-9]+)\\.([0-9]+)")
    math(EXPR number "${CMAKE_MATCH_1} * 10000 + ${CMAKE_MATCH_2} * 100 + ${CMAKE_MATCH_3}")
  elseif(text MATCHES "^([0-9]+) ([A-Z][a-z][a-z]) ([0-9][0-9][0-9][0-9])$")
    list(FIND months "${CMAKE_MATCH_2}" month)
    math(EXPR number "${CMAKE_MATCH_3} * 10000 + (${month} + 1) * 100 + ${CMAKE_MATCH_1}")
  else()
    set(number "")
  endif()
  set(${out} "${number}" PARENT_SCOPE)
endfunction()

# RAREFIED_LAMMPS_VERSION from the version text; refuses a LAMMPS older than the oldest
# one the plugin is tested with
macro(rarefied_check_version text origin)
  rarefied_version_number("${text}" RAREFIED_LAMMPS_VERSION)
  if(NOT RAREFIED_LAMMPS_VERSION)
    message(FATAL_ERROR "Cannot read the version of the ${origin} (found '${text}')")
  endif()
  if(RAREFIED_LAMMPS_VERSION LESS RAREFIED_OLDEST_LAMMPS)
    message(FATAL_ERROR "LAMMPS ${RAREFIED_LAMMPS_VERSION} is too old: the plugin needs LAMMPS "
                        "${RAREFIED_OLDEST_LAMMPS_NAME} (${RAREFIED_OLDEST_LAMMPS}) or newer")
  endif()
endmacro()

set(RAREFIED_LAMMPS_DEFINITIONS "")
set(RAREFIED_LAMMPS_RPATH "")

if(LAMMPS_SOURCE_DIR OR LAMMPS_BINARY_DIR)
  # a build folder of LAMMPS: headers in its src/, settings in the build's CMakeCache.txt
  if(NOT LAMMPS_SOURCE_DIR OR NOT LAMMPS_BINARY_DIR)
    message(FATAL_ERROR "A LAMMPS build folder needs both -DLAMMPS_SOURCE_DIR=<lammps>/src and "
                        "-DLAMMPS_BINARY_DIR=<the folder LAMMPS was built in>")
  endif()
  if(NOT EXISTS "${LAMMPS_SOURCE_DIR}/version.h" OR NOT EXISTS "${LAMMPS_SOURCE_DIR}/lammps.h")
    message(FATAL_ERROR "LAMMPS_SOURCE_DIR=${LAMMPS_SOURCE_DIR} has no version.h and lammps.h: "
                        "give the src/ folder of the LAMMPS source tree")
  endif()
  file(STRINGS "${LAMMPS_SOURCE_DIR}/version.h" _line REGEX "define LAMMPS_VERSION \"")
  string(REGEX REPLACE ".*LAMMPS_VERSION \"([^\"]*)\".*" "\\1" _version_text "${_line}")
  rarefied_check_version("${_version_text}" "LAMMPS source tree ${LAMMPS_SOURCE_DIR}")
  if(NOT EXISTS "${LAMMPS_BINARY_DIR}/CMakeCache.txt")
    message(FATAL_ERROR "LAMMPS_BINARY_DIR=${LAMMPS_BINARY_DIR} has no CMakeCache.txt: "
                        "give the folder LAMMPS was built in with CMake")
  endif()
  load_cache("${LAMMPS_BINARY_DIR}" READ_WITH_PREFIX _lmp_ LAMMPS_SIZES BUILD_MPI BUILD_SHARED_LIBS)
  find_library(RAREFIED_LAMMPS_LIBRARY NAMES lammps lammps_mpi lammps_serial
               PATHS "${LAMMPS_BINARY_DIR}" NO_DEFAULT_PATH)
  if(NOT RAREFIED_LAMMPS_LIBRARY)
    # a static liblammps: the lmp executable exports LAMMPS's symbols (PLUGIN package)
    find_program(RAREFIED_LAMMPS_LIBRARY NAMES lmp PATHS "${LAMMPS_BINARY_DIR}" NO_DEFAULT_PATH)
  endif()
  if(NOT RAREFIED_LAMMPS_LIBRARY)
    message(FATAL_ERROR "No liblammps.so or lmp in LAMMPS_BINARY_DIR=${LAMMPS_BINARY_DIR}: build "
                        "LAMMPS there first (with -D PKG_PLUGIN=on)")
  endif()
  string(TOUPPER "${_lmp_LAMMPS_SIZES}" _sizes)
  if(NOT _sizes)
    set(_sizes SMALLBIG)
  endif()
  set(RAREFIED_LAMMPS_DEFINITIONS "LAMMPS_${_sizes}")
  set(RAREFIED_LAMMPS_INCLUDE_DIRS "${LAMMPS_SOURCE_DIR}")
  if(_lmp_BUILD_MPI)
    # the MPI that LAMMPS was built with: the cluster's (its mpicxx / module on the PATH)
    set(MPI_CXX_SKIP_MPICXX TRUE)
    find_package(MPI REQUIRED COMPONENTS CXX)
    set(RAREFIED_LAMMPS_LINK MPI::MPI_CXX)
  else()
    list(APPEND RAREFIED_LAMMPS_INCLUDE_DIRS "${LAMMPS_SOURCE_DIR}/STUBS")
    set(RAREFIED_LAMMPS_LINK "")
  endif()
  if(RAREFIED_LAMMPS_LIBRARY MATCHES "\\.so")
    list(APPEND RAREFIED_LAMMPS_LINK "${RAREFIED_LAMMPS_LIBRARY}")
  endif()
  set(RAREFIED_LAMMPS_RPATH "${LAMMPS_BINARY_DIR}")
  set(_origin "LAMMPS build ${LAMMPS_BINARY_DIR}")

elseif(LAMMPS_DIR)
  # an installed LAMMPS: its LAMMPSConfig.cmake brings headers, sizes and MPI
  set(_given_dir "${LAMMPS_DIR}")  # find_package overwrites LAMMPS_DIR when it finds nothing
  find_package(LAMMPS CONFIG QUIET NO_DEFAULT_PATH PATHS "${LAMMPS_DIR}")
  if(NOT LAMMPS_FOUND)
    message(FATAL_ERROR "No LAMMPSConfig.cmake in LAMMPS_DIR=${_given_dir}: give the folder "
                        "<prefix>/lib/cmake/LAMMPS of a LAMMPS installed with CMake")
  endif()
  set(_version_text "${LAMMPS_VERSION}")
  get_target_property(RAREFIED_LAMMPS_LIBRARY LAMMPS::lammps LOCATION)
  # the target brings LAMMPS's integer sizes and MPI; its include folder holds lammps/
  # (the headers go to include/lammps), and the plugin includes "pair.h" and the like
  set(RAREFIED_LAMMPS_INCLUDE_DIRS "")
  get_target_property(_includes LAMMPS::lammps INTERFACE_INCLUDE_DIRECTORIES)
  foreach(_dir ${_includes})
    if(EXISTS "${_dir}/lammps/lammps.h")
      list(APPEND RAREFIED_LAMMPS_INCLUDE_DIRS "${_dir}/lammps")
    endif()
  endforeach()
  set(RAREFIED_LAMMPS_LINK LAMMPS::lammps)
  get_filename_component(RAREFIED_LAMMPS_RPATH "${RAREFIED_LAMMPS_LIBRARY}" DIRECTORY)
  set(_origin "installed LAMMPS ${_given_dir}")

elseif(Python_EXECUTABLE)
  # a LAMMPS wheel (PyPI): its LAMMPSConfig.cmake computes its prefix one folder too high,
  # so the wheel is found through its Python
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c
      "import importlib.util, sys; s = importlib.util.find_spec('lammps'); print(s.submodule_search_locations[0] if s else ''); print(sys.prefix)"
    OUTPUT_VARIABLE _py_out OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _py_rc)
  string(REPLACE "\n" ";" _py_lines "${_py_out}")
  list(LENGTH _py_lines _n)
  if(NOT _py_rc EQUAL 0 OR _n LESS 2)
    message(FATAL_ERROR "Python_EXECUTABLE=${Python_EXECUTABLE} does not run")
  endif()
  list(GET _py_lines 0 LAMMPS_PY_DIR)
  list(GET _py_lines 1 VENV_PREFIX)
  if(NOT LAMMPS_PY_DIR)
    message(FATAL_ERROR "The lammps wheel is not installed in ${Python_EXECUTABLE}")
  endif()
  find_path(RAREFIED_LAMMPS_INCLUDE_DIR lammps.h PATHS "${LAMMPS_PY_DIR}/include/lammps" NO_DEFAULT_PATH)
  find_library(RAREFIED_LAMMPS_LIBRARY NAMES lammps PATHS "${LAMMPS_PY_DIR}" NO_DEFAULT_PATH)
  if(NOT RAREFIED_LAMMPS_INCLUDE_DIR OR NOT RAREFIED_LAMMPS_LIBRARY)
    message(FATAL_ERROR "The lammps wheel in ${LAMMPS_PY_DIR} has no include/lammps/lammps.h or liblammps.so")
  endif()
  # the version and the integer sizes the wheel was built with, from its pkg-config file
  file(GLOB _pc "${LAMMPS_PY_DIR}/pkgconfig/*.pc")
  set(_version_text "")
  if(_pc)
    list(GET _pc 0 _pc)
    file(STRINGS "${_pc}" _version_line REGEX "^Version:")
    string(REGEX REPLACE "^Version: *" "" _version_text "${_version_line}")
    file(STRINGS "${_pc}" _cflags REGEX "^Cflags:")
    string(REGEX MATCHALL "-DLAMMPS_[A-Z_]+" _defs "${_cflags}")
    foreach(_d ${_defs})
      string(SUBSTRING "${_d}" 2 -1 _d)
      list(APPEND RAREFIED_LAMMPS_DEFINITIONS "${_d}")
    endforeach()
  endif()
  if(NOT RAREFIED_LAMMPS_DEFINITIONS MATCHES "LAMMPS_(SMALLSMALL|SMALLBIG|BIGBIG)")
    list(APPEND RAREFIED_LAMMPS_DEFINITIONS LAMMPS_SMALLBIG)  # LAMMPS's default sizes
  endif()
  # MPI: the 2024 and 2023 wheels bundle their MPI library (lammps.libs/, no mpi.h, no
  # mpiexec); the 2025 one uses the mpich wheel's. Headers: the environment's mpich wheel
  # (pip install mpich), or MPI_INCLUDE_DIR
  file(GLOB _bundled_mpi "${LAMMPS_PY_DIR}/../lammps.libs/libmpi-*.so*"
                         "${LAMMPS_PY_DIR}/../lammps.libs/libmpich-*.so*")
  if(_bundled_mpi)
    list(GET _bundled_mpi 0 RAREFIED_MPI_LIBRARY)
    get_filename_component(_mpi_dir "${RAREFIED_MPI_LIBRARY}" DIRECTORY)
  else()
    find_library(RAREFIED_MPI_LIBRARY NAMES mpi PATHS "${VENV_PREFIX}/lib" NO_DEFAULT_PATH)
    set(_mpi_dir "${VENV_PREFIX}/lib")
  endif()
  find_path(MPI_INCLUDE_DIR mpi.h PATHS "${VENV_PREFIX}/include" NO_DEFAULT_PATH)
  if(NOT MPI_INCLUDE_DIR OR NOT RAREFIED_MPI_LIBRARY)
    message(FATAL_ERROR "No mpi.h in ${VENV_PREFIX}/include (or no libmpi): pip install mpich "
                        "into that environment, or pass -DMPI_INCLUDE_DIR=<folder with an MPICH mpi.h>")
  endif()
  set(RAREFIED_LAMMPS_INCLUDE_DIRS "${RAREFIED_LAMMPS_INCLUDE_DIR}" "${MPI_INCLUDE_DIR}")
  set(RAREFIED_LAMMPS_LINK "${RAREFIED_LAMMPS_LIBRARY}" "${RAREFIED_MPI_LIBRARY}")
  set(RAREFIED_LAMMPS_RPATH "${LAMMPS_PY_DIR}" "${_mpi_dir}")
  set(_origin "LAMMPS wheel ${LAMMPS_PY_DIR}, MPI ${RAREFIED_MPI_LIBRARY}, mpi.h ${MPI_INCLUDE_DIR}")

else()
  message(FATAL_ERROR "Give the LAMMPS to build against: -DPython_EXECUTABLE=<env>/bin/python "
                      "(a LAMMPS wheel), -DLAMMPS_DIR=<prefix>/lib/cmake/LAMMPS (an installed "
                      "LAMMPS) or -DLAMMPS_SOURCE_DIR=<lammps>/src with -DLAMMPS_BINARY_DIR=<its build folder>")
endif()

rarefied_check_version("${_version_text}" "${_origin}")

# the C++ string ABI: the plugin calls LAMMPS functions taking std::string, whose mangled
# names differ between the two ABIs of libstdc++ (a wheel built on an old manylinux
# image uses the pre-C++11 one); Modify::add_fix(const std::string &, int) tells which
execute_process(COMMAND "${CMAKE_NM}" -D --defined-only "${RAREFIED_LAMMPS_LIBRARY}"
                COMMAND grep "_ZN9LAMMPS_NS6Modify7add_fixERK"
                OUTPUT_VARIABLE _add_fix RESULT_VARIABLE _nm_rc)
if(_add_fix MATCHES "add_fixERKNSt7__cxx1112basic_string")
  set(RAREFIED_CXX11_ABI 1)
elseif(_add_fix MATCHES "add_fixERKSsi")
  set(RAREFIED_CXX11_ABI 0)
else()
  message(FATAL_ERROR "Cannot tell the C++ string ABI of ${RAREFIED_LAMMPS_LIBRARY}: it exports "
                      "no LAMMPS_NS::Modify::add_fix(const std::string &, int) (${CMAKE_NM} -D)")
endif()

if(RAREFIED_LAMMPS_DEFINITIONS)
  set(_sizes "${RAREFIED_LAMMPS_DEFINITIONS}")
else()
  set(_sizes "integer sizes from LAMMPS::lammps")
endif()
message(STATUS "LAMMPS ${RAREFIED_LAMMPS_VERSION} (${_origin}); _GLIBCXX_USE_CXX11_ABI="
               "${RAREFIED_CXX11_ABI}; ${_sizes}")
