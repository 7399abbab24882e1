# granudrum: DEM simulator of wet granulation in rotating drums.
cmake_minimum_required(VERSION 3.25)
project(granudrum VERSION 0.1.0 LANGUAGES CXX)

option(GRANUDRUM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(GRANUDRUM_BUILD_BENCH "Build the Google Benchmark targets" ON)
option(GRANUDRUM_OPENMP "Use OpenMP threads" ON)
option(GRANUDRUM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GRANUDRUM_BUILD_FUZZERS "Build the libFuzzer targets (clang only)" OFF)
option(GRANUDRUM_MPI "Build the MPI layer granudrum_mpi and its mpi test tier (docs/mpi.md)" ON)
# The Python package (python/, docs/python.md) is ON by default when pybind11 and the headers of
# Debian's python3 are found, and OFF in sanitized and fuzz builds: a Python extension under ASan
# needs the sanitizer runtime preloaded into the interpreter.
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GranudrumPython)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(GranudrumWarnings)

find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
find_package(CLI11 REQUIRED)
# zlib (Debian's zlib1g-dev) compresses the .vtu snapshots of output.vtk_format = "binary_zlib".
find_package(ZLIB REQUIRED)
# Eigen (Debian's libeigen3-dev, header-only): the Levenberg-Marquardt of analysis/kinetic_fit.cpp.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
if(GRANUDRUM_OPENMP)
  find_package(OpenMP REQUIRED)
endif()
if(GRANUDRUM_MPI)
  set(MPI_CXX_SKIP_MPICXX ON) # the C API only: no deprecated C++ bindings
  find_package(MPI COMPONENTS CXX)
  if(NOT MPI_CXX_FOUND)
    message(FATAL_ERROR "GRANUDRUM_MPI is ON but no MPI for C++ was found. On Debian install Open "
                        "MPI: apt-get install openmpi-bin libopenmpi-dev (scripts/install-deps.sh "
                        "does), or configure with -DGRANUDRUM_MPI=OFF to build without MPI.")
  endif()
endif()

add_subdirectory(src)
# The bench harness is built without GRANUDRUM_BUILD_BENCH too: `granudrum bench` needs it.
add_subdirectory(bench/harness)
add_subdirectory(apps)
if(GRANUDRUM_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(GRANUDRUM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GRANUDRUM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(GRANUDRUM_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
