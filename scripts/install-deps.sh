#!/usr/bin/env bash
# Installs every build, test and plotting dependency of granudrum from Debian 12 packages, for
# every stage of scripts/test.sh: GCC's ASan/UBSan/LSan runtimes (libasan8, libubsan1) come with
# build-essential's g++; clang and libclang-rt-14-dev (libFuzzer and clang's sanitizer runtimes)
# are for the fuzz stage (scripts/fuzz.sh); clang-format for the style test
# (scripts/check-format.sh); clang-tidy for scripts/check-function-size.sh; openmpi-bin and
# libopenmpi-dev are for the MPI build (GRANUDRUM_MPI, docs/mpi.md) and its mpiexec-launched
# tests; zlib1g-dev compresses the
# binary_zlib snapshots (output.vtk_format); libeigen3-dev is the kinetic fit's
# Levenberg-Marquardt (header-only); python3-vtk9 is VTK's own reader, which
# tests/io/check_vtu_with_vtk.py opens the snapshots with; pybind11-dev and python3-dev build the
# Python package (python/, docs/python.md), python3-pandas is its readers' frames, and
# python3-pytest, python3-nbclient, python3-nbformat, python3-ipykernel and jupyter-nbconvert run
# its tests and the example notebook.
# Idempotent: packages already present are left as they are; apt is only asked when needed.
set -euo pipefail
packages=(build-essential cmake ninja-build pkg-config git
          libtomlplusplus-dev libcli11-dev libfmt-dev nlohmann-json3-dev
          libgtest-dev libgmock-dev libbenchmark-dev
          clang libclang-rt-14-dev clang-format clang-tidy
          openmpi-bin libopenmpi-dev zlib1g-dev libeigen3-dev
          python3 python3-matplotlib python3-numpy python3-vtk9
          pybind11-dev python3-dev python3-pandas python3-pytest python3-nbclient
          python3-nbformat python3-ipykernel jupyter-nbconvert)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages already installed"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
