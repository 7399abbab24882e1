#!/usr/bin/env bash
# Checks that every C++ source of the repo follows its .clang-format (the CTest test
# Style.SourcesFollowClangFormat, label style; docs/testing.md). To fix what it reports:
#   clang-format -i $(git ls-files '*.cpp' '*.hpp')
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(find apps bench fuzz python src tests -type f \( -name '*.cpp' -o -name '*.hpp' \) | sort)
if ((${#files[@]} == 0)); then
  echo "check-format: no C++ sources found under apps bench fuzz python src tests" >&2
  exit 2
fi
if ! clang-format --dry-run --Werror "${files[@]}"; then
  echo "check-format: the files above differ from .clang-format; run clang-format -i on them" >&2
  exit 1
fi
echo "check-format: ${#files[@]} files follow .clang-format"
