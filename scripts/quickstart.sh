#!/usr/bin/env bash
# The README's first command: install the dependencies, build granudrum, and run the quick
# drum example to its picture (quick-out/cross_section.png).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release
cmake --build build -j"$(nproc)" --target granudrum
./build/apps/granudrum run examples/quick-drum.toml -o quick-out --force
echo "picture: $(pwd)/quick-out/cross_section.png"
