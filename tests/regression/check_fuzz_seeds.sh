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
# The generator makes each target's folder and checks every seed in it, the examples among them
# (the only seeds it does not write): copy those in.
mkdir -p "$scratch/corpus/config"
cp "$source_dir"/corpus/config/quick-*.toml "$scratch/corpus/config/"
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
