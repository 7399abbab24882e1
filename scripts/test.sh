#!/usr/bin/env bash
# The README's second command, and what CI runs (.ci/run calls exactly this): builds and runs the
# stages named in GRANUDRUM_TEST_STAGES, in this order, each stage's failure fatal (docs/testing.md
# has what each checks and its time). By default all three, about 20 minutes on two idle cores
# from a fresh clone:
#   release  the whole suite (unit, regression, validation, hostile, mpi), Release build in
#            build/
#   asan     the suite under AddressSanitizer + UndefinedBehaviorSanitizer at -O1, build-asan/
#            (scripts/sanitize.sh), but the longest tests (each a minute or more under the sanitizers,
#            named below and in docs/testing.md), which the release stage runs
#   fuzz     each libFuzzer target (six) for FUZZ_SECONDS (default here 15) from its seeds and kept
#            crashers, with a fixed seed (FUZZ_SEED), build-fuzz/ (scripts/fuzz.sh)
# Build folders are reused: a second run rebuilds only what changed.
#
#   bash scripts/test.sh                                   # all three stages (CI)
#   GRANUDRUM_TEST_STAGES=release bash scripts/test.sh     # the release suite alone (~5 min)
#   GRANUDRUM_TEST_STAGES="asan fuzz" bash scripts/test.sh # any subset, run in the order above
#   SANITIZE_EXCLUDE='^$' GRANUDRUM_TEST_STAGES=asan bash scripts/test.sh   # every test sanitized
set -euo pipefail
cd "$(dirname "$0")/.."

read -r -a stages <<<"${GRANUDRUM_TEST_STAGES:-release asan fuzz}"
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

# The sanitizer stage runs every label but the tests below: each takes a minute or more under
# the sanitizers (about 1400 of the stage's 1750 test-seconds) and repeats, at length, code that
# shorter sanitized tests run too (docs/testing.md says which covers what). They run in the
# release stage; SANITIZE_EXCLUDE='^$' sanitizes them as well.
asan_excluded='^(QuickDrum\.NoParticleLeavesTheDrumInTwoRotations|QuickDrum\.MakeBedGivesSettledBedInsideTheDrumThatRoundTrips|Restart\.KillNineDuringRunsNeverLeavesAnUnreadableCheckpoint|SweepRun\.ResumeAfterSigkillAndPartsWithCollectGiveTheSingleMachineTable|SweepRun\.AFailedRunIsReportedAndTheOthersGoOn|SweepExamples\.ReducedPhaseDiagramRunsFromItsFile|Modes/LiquidConservation\.TotalIsConstantAndBridgeVolumesFollowTheMode/.*|Energy\.DroppedBedKeepsItsEnergyOver1e5Steps|Energy\.CompressedDensePackingKeepsItsEnergy|Energy\.DroppedBedErrorShrinksWithTheSquareOfTheStep|References\..*)$'
asan_stage() {
  SANITIZE_PRESET=asan SANITIZE_EXCLUDE="${SANITIZE_EXCLUDE:-$asan_excluded}" bash scripts/sanitize.sh
}

fuzz_stage() {
  FUZZ_SECONDS="${FUZZ_SECONDS:-15}" bash scripts/fuzz.sh
}

if wanted release; then run_stage release release_stage; fi
if wanted asan; then run_stage asan asan_stage; fi
if wanted fuzz; then run_stage fuzz fuzz_stage; fi
summary=$(printf '%s, ' "${report[@]}")
echo "test: every stage passed (${summary%, })"
