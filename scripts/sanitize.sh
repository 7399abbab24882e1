#!/usr/bin/env bash
# The sanitizer job: builds the `dev` preset (Debug, AddressSanitizer + UndefinedBehaviorSanitizer,
# folder build-dev) and runs the test suite under it. Any sanitizer report fails the run: ASan
# and UBSan stop the test at the first report (halt_on_error) with a stack trace, and the
# test's non-zero exit fails ctest. By default nothing is excluded.
#
#   bash scripts/sanitize.sh                       # every test, every label
#   SANITIZE_LABEL=unit bash scripts/sanitize.sh   # only the tests of a ctest label (regex)
#   SANITIZE_EXCLUDE='^QuickDrum\.' bash scripts/sanitize.sh   # skip tests by name (regex)
#   bash scripts/sanitize.sh -R Bed                # further arguments go to ctest
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset dev
cmake --build build-dev -j"$(nproc)"

# detect_leaks: LeakSanitizer needs ptrace; where the container forbids it, set
# ASAN_OPTIONS=detect_leaks=0 in the environment (a later option wins).
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=0:print_stacktrace=1:detect_leaks=1:strict_string_checks=1:check_initialization_order=1:detect_stack_use_after_return=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"

filter=()
if [[ -n ${SANITIZE_LABEL:-} ]]; then filter+=(-L "$SANITIZE_LABEL"); fi
if [[ -n ${SANITIZE_EXCLUDE:-} ]]; then filter+=(-E "$SANITIZE_EXCLUDE"); fi
# Debug + ASan runs the heavy tests several times slower than the release suite: a longer timeout.
ctest --test-dir build-dev --output-on-failure -j"$(nproc)" --timeout 1800 "${filter[@]}" "$@"
