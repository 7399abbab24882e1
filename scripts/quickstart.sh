#!/usr/bin/env bash
# The README's first command: install the dependencies, build granudrum and its Python package,
# and run the quick drum example to its pictures (quick-out/cross_section.png and the 3-D
# picture quick-out/drum_3d.png).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release
targets=(granudrum)
# The Python package (docs/python.md), when the configuration found pybind11 (it does after
# install-deps.sh): `cmake --install build --component python --prefix ~/.local` installs it.
if grep -q '^GRANUDRUM_BUILD_PYTHON:BOOL=ON' build/CMakeCache.txt; then
  targets+=(granudrum_python)
fi
cmake --build build -j"$(nproc)" --target "${targets[@]}"
./build/apps/granudrum run examples/quick-drum.toml -o quick-out --force
python3 tools/render_drum_3d.py quick-out >/dev/null
echo "pictures: $(pwd)/quick-out/cross_section.png, $(pwd)/quick-out/drum_3d.png"
