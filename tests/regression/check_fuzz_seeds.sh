#!/usr/bin/env bash
# The committed fuzz seeds are the ones the current code writes: runs the seed generator
# (fuzz/make_seeds.cpp, which also checks that every seed is accepted by its reader) into a
# scratch folder and compares each file it wrote with the source tree's (docs/testing.md).
#   check_fuzz_seeds.sh MAKE_FUZZ_SEEDS SOURCE_FUZZ_DIR SCRATCH_DIR
set -euo pipefail
generator=$1
source_dir=$2
scratch=$3
rm -rf "$scratch"
mkdir -p "$scratch"
# The generator checks every seed of each target's folder, the examples among them: copy those in.
for target in config bed stl state sweep cli; do
  mkdir -p "$scratch/corpus/$target"
done
cp "$source_dir"/corpus/config/quick-*.toml "$scratch/corpus/config/" 2> /dev/null || true
"$generator" "$scratch"
stale=0
while IFS= read -r file; do
  rel=${file#"$scratch"/}
  if ! cmp -s "$file" "$source_dir/$rel"; then
    echo "check_fuzz_seeds: fuzz/$rel is not what the current code writes" >&2
    stale=$((stale + 1))
  fi
done < <(find "$scratch" -type f | sort)
if ((stale > 0)); then
  echo "check_fuzz_seeds: $stale stale seed(s); regenerate them with" \
    "'build/tests/make_fuzz_seeds fuzz' from the source tree and commit them" >&2
  exit 1
fi
echo "check_fuzz_seeds: every generated seed is current and accepted"
