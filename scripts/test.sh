#!/usr/bin/env bash
# The README's second command, and what CI runs (.ci/run calls exactly this): builds and runs the
# stages named in GRANUDRUM_TEST_STAGES, in this order, each stage's failure fatal (docs/testing.md
# has what each checks and its time). By default only `release`: the three stages together take
# about 35 minutes on two idle cores, beyond CI's 20-minute aim, so the sanitizer and fuzz stages
# are the full job, GRANUDRUM_TEST_STAGES="release asan fuzz".
#   release  the whole suite (unit, regression, validation), Release build in build/
#   asan     the suite under AddressSanitizer + UndefinedBehaviorSanitizer at -O1, build-asan/
#            (scripts/sanitize.sh; the few heavy tests it leaves out are named in docs/testing.md)
#   fuzz     each libFuzzer target for FUZZ_SECONDS (default here 20) from its seeds and kept
#            crashers, build-fuzz/ (scripts/fuzz.sh)
# Build folders are reused: a second run rebuilds only what changed.
#
#   bash scripts/test.sh                                             # the release stage (CI)
#   GRANUDRUM_TEST_STAGES="release asan fuzz" bash scripts/test.sh   # the full job (any order
#   GRANUDRUM_TEST_STAGES="asan fuzz" bash scripts/test.sh           # given, run in the order above)
set -euo pipefail
cd "$(dirname "$0")/.."

read -r -a stages <<<"${GRANUDRUM_TEST_STAGES:-release}"
for s in "${stages[@]}"; do
  case $s in
    release|asan|fuzz) ;;
    *) echo "test: unknown stage '$s' in GRANUDRUM_TEST_STAGES (known: release asan fuzz)" >&2
       exit 2 ;;
  esac
done
if ((${#stages[@]} == 0)); then
  echo "test: GRANUDRUM_TEST_STAGES names no stage (known: release asan fuzz)" >&2
  exit 2
fi
wanted() { [[ " ${stages[*]} " == *" $1 "* ]]; }

bash scripts/install-deps.sh
jobs=$(nproc)
report=()
run_stage() {
  local name=$1 start=$SECONDS
  shift
  echo "=== test: stage $name ==="
  "$@"
  report+=("$name $((SECONDS - start)) s")
  echo "=== test: stage $name passed in $((SECONDS - start)) s ==="
}

release_stage() {
  cmake --preset release
  cmake --build build -j"$jobs"
  ctest --test-dir build --output-on-failure -j"$jobs" --timeout 900
}

# The sanitizer stage runs the unit and validation labels in full and the regression label but
# three tests whose length buys no sanitizer coverage the others lack; they run in the release
# stage (docs/testing.md says which, why, and what covers their code under the sanitizers).
asan_excluded='^(QuickDrum\.NoParticleLeavesTheDrumInTwoRotations|QuickDrum\.MakeBedGivesSettledBedInsideTheDrumThatRoundTrips|Restart\.KillNineDuringRunsNeverLeavesAnUnreadableCheckpoint)$'
asan_stage() {
  SANITIZE_PRESET=asan SANITIZE_EXCLUDE="${SANITIZE_EXCLUDE:-$asan_excluded}" bash scripts/sanitize.sh
}

fuzz_stage() {
  FUZZ_SECONDS="${FUZZ_SECONDS:-20}" bash scripts/fuzz.sh
}

if wanted release; then run_stage release release_stage; fi
if wanted asan; then run_stage asan asan_stage; fi
if wanted fuzz; then run_stage fuzz fuzz_stage; fi
summary=$(printf '%s, ' "${report[@]}")
echo "test: every stage passed (${summary%, })"
