#!/usr/bin/env bash
# The fuzz job: builds the libFuzzer targets of the six hostile-input readers (config, bed,
# STL, checkpoint state, sweep file, command line) with clang, ASan and UBSan in build-fuzz, and runs each for a bounded
# time from its seeds (fuzz/corpus/<target>) and its kept crashers (fuzz/crashers/<target>).
# Fails (non-zero) when any target crashes, leaks, times out on one input or runs out of memory;
# the offending input is left in build-fuzz/findings/<target>/ (docs/testing.md: adding a crasher).
# The fuzz stage of scripts/test.sh (CI) runs it with FUZZ_SECONDS=20.
#
#   bash scripts/fuzz.sh                      # 30 s per target
#   FUZZ_SECONDS=300 bash scripts/fuzz.sh     # longer runs
#   FUZZ_RUNS=20000 FUZZ_SEED=7 bash scripts/fuzz.sh   # a fixed number of inputs, repeatable
#   FUZZ_TARGETS="stl bed" bash scripts/fuzz.sh
#   FUZZ_ARGS="-jobs=2 -workers=2" bash scripts/fuzz.sh   # extra libFuzzer flags
#
# The inputs the fuzzer finds interesting are kept between runs in build-fuzz/corpus/<target>
# (never in the source tree); rm -rf build-fuzz/corpus starts again from the seeds.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh # clang and libclang-rt-14-dev (libFuzzer) are in its list

seconds=${FUZZ_SECONDS:-30}
# FUZZ_RUNS bounds each target by a number of inputs instead (the time bound still applies as a
# ceiling): with the fixed FUZZ_SEED, a fresh build-fuzz/corpus and the same binary, the run
# tries the same inputs every time, so a CI failure reproduces.
runs=${FUZZ_RUNS:-}
seed=${FUZZ_SEED:-1}
read -r -a targets <<<"${FUZZ_TARGETS:-config bed stl state sweep cli}"
read -r -a extra <<<"${FUZZ_ARGS:-}"
timeout_per_input=${FUZZ_TIMEOUT:-10} # seconds; one slower input counts as a hang
rss_limit_mb=${FUZZ_RSS_LIMIT_MB:-2048} # also the largest single allocation (-malloc_limit_mb)

# Leak detection needs ptrace (scripts/sanitize.sh explains); where it cannot run, say so and fuzz
# without it rather than fail on LeakSanitizer's own fatal error.
leaks=1
if [[ ${ASAN_OPTIONS:-} == *detect_leaks=0* ]]; then
  leaks=0
elif ! bash scripts/sanitize.sh --lsan-check clang++; then
  if [[ ${GRANUDRUM_REQUIRE_LSAN:-0} == 1 ]]; then
    echo "fuzz: FAILED: GRANUDRUM_REQUIRE_LSAN=1 and LeakSanitizer cannot run here"
    exit 1
  fi
  echo "fuzz: WARNING: leak detection is OFF for this run; crashes and ASan/UBSan reports still fail"
  leaks=0
fi

# A build folder made by another compiler cannot be switched to clang in place.
if [[ -f build-fuzz/CMakeCache.txt ]] &&
   ! grep -q '^CMAKE_CXX_COMPILER:[A-Z]*=.*clang++' build-fuzz/CMakeCache.txt; then
  echo "fuzz: build-fuzz was configured with another compiler; reconfiguring from scratch"
  rm -rf build-fuzz
fi
CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DGRANUDRUM_BUILD_FUZZERS=ON -DGRANUDRUM_BUILD_TESTS=OFF -DGRANUDRUM_BUILD_BENCH=OFF \
  -DGRANUDRUM_OPENMP=OFF -DGRANUDRUM_MPI=OFF
cmake --build build-fuzz -j"$(nproc)" --target "${targets[@]/#/fuzz_}"

failed=()
for t in "${targets[@]}"; do
  case $t in
    config|bed|sweep) max_len=8192 ;;
    cli) max_len=1024 ;;     # a command line: up to 64 arguments, one per line
    stl) max_len=4096 ;;     # binary STL: 84 + 50 n bytes, up to 80 triangles
    state) max_len=16384 ;;  # the seed states are about 1 kB
    *) echo "fuzz: unknown target '$t' (config bed stl state sweep cli)"; exit 2 ;;
  esac
  corpus=build-fuzz/corpus/$t
  findings=build-fuzz/findings/$t
  mkdir -p "$corpus" "$findings"
  inputs=("$corpus" "fuzz/corpus/$t")
  [[ -d fuzz/crashers/$t ]] && inputs+=("fuzz/crashers/$t")
  dict=()
  [[ -f fuzz/$t.dict ]] && dict=(-dict="fuzz/$t.dict")
  [[ $t == sweep ]] && dict=(-dict="fuzz/config.dict") # a sweep file holds configuration keys
  bound=(-max_total_time="$seconds" -seed="$seed")
  if [[ -n $runs ]]; then bound+=(-runs="$runs"); fi
  echo "fuzz: $t for ${runs:+$runs inputs or }${seconds} s (seed $seed)"
  # -max_total_time bounds the run; -timeout and -rss_limit_mb turn a hang or a memory blow-up
  # on one input into a failure; the first folder receives the new interesting inputs.
  if ASAN_OPTIONS="halt_on_error=1:detect_leaks=$leaks:print_stacktrace=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}" \
     UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}" \
     "build-fuzz/fuzz/fuzz_$t" "${bound[@]}" -max_len="$max_len" \
       -timeout="$timeout_per_input" -rss_limit_mb="$rss_limit_mb" -detect_leaks="$leaks" \
       -print_final_stats=1 \
       -artifact_prefix="$findings/" "${dict[@]}" "${extra[@]}" "${inputs[@]}" \
       >"build-fuzz/fuzz-$t.log" 2>&1; then
    grep -E '^stat::number_of_executed_units|^Done [0-9]+ runs' "build-fuzz/fuzz-$t.log" || true
  else
    echo "fuzz: $t FAILED; the end of build-fuzz/fuzz-$t.log:"
    tail -n 60 "build-fuzz/fuzz-$t.log"
    echo "fuzz: the input is in $findings/ (keep it in fuzz/crashers/$t/, see docs/testing.md)"
    failed+=("$t")
  fi
done
if ((${#failed[@]} > 0)); then
  echo "fuzz: FAILED: ${failed[*]}"
  exit 1
fi
echo "fuzz: ${targets[*]}: no crash in ${seconds} s each"
