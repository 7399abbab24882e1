# Finds what the Python package needs (pybind11 and the development files of the python3 that
# has Debian's numpy and pandas) and sets the option GRANUDRUM_BUILD_PYTHON: ON by default when
# both are found and the build is neither sanitized nor fuzzed.
# Debian's own interpreter first: a python3 earlier on the PATH (pyenv, a virtual environment)
# does not see Debian's numpy, pandas and pytest, which the package and its tests use.
find_program(GRANUDRUM_PYTHON_EXECUTABLE NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
find_program(GRANUDRUM_PYTHON_EXECUTABLE NAMES python3)
set(granudrum_python_default OFF)
if(GRANUDRUM_PYTHON_EXECUTABLE)
  set(Python_EXECUTABLE ${GRANUDRUM_PYTHON_EXECUTABLE})
  find_package(Python 3.9 COMPONENTS Interpreter Development.Module QUIET)
  if(Python_FOUND)
    set(PYBIND11_FINDPYTHON ON)
    find_package(pybind11 2.6 CONFIG QUIET)
  endif()
  if(Python_FOUND AND pybind11_FOUND AND NOT GRANUDRUM_SANITIZE AND NOT GRANUDRUM_BUILD_FUZZERS)
    set(granudrum_python_default ON)
  endif()
endif()
option(GRANUDRUM_BUILD_PYTHON "Build the Python package granudrum (python/, docs/python.md)"
       ${granudrum_python_default})
if(GRANUDRUM_BUILD_PYTHON AND NOT (Python_FOUND AND pybind11_FOUND))
  message(FATAL_ERROR "GRANUDRUM_BUILD_PYTHON is ON but pybind11 or the Python headers were not "
                      "found; on Debian: apt-get install pybind11-dev python3-dev "
                      "(scripts/install-deps.sh does), or configure with -DGRANUDRUM_BUILD_PYTHON=OFF")
endif()
