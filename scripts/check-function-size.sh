#!/usr/bin/env bash
# Lists the functions of src/ and apps/ longer than a threshold (clang-tidy's
# readability-function-size, lambdas counting towards the function around them; docs/testing.md)
# and fails when one of them is not among the documented exceptions below.
#   scripts/check-function-size.sh [BUILD_DIR]   (default build; needs compile_commands.json:
#   configure with -DCMAKE_EXPORT_COMPILE_COMMANDS=ON)
# Environment: FUNCTION_LINES (threshold, default 80), JOBS (parallel clang-tidy runs, default 1).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
threshold=${FUNCTION_LINES:-80}
jobs=${JOBS:-1}

# Functions allowed above the threshold, one "path function" a line, each with why. Keep it short:
# an entry here is a function still to split, not a permanent licence.
exceptions=()

if ! command -v clang-tidy > /dev/null; then
  echo "check-function-size: clang-tidy not found (scripts/install-deps.sh)" >&2
  exit 2
fi
if [[ ! -f $build/compile_commands.json ]]; then
  echo "check-function-size: no $build/compile_commands.json; configure with" \
    "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON" >&2
  exit 2
fi
# The sources of src/ and apps/ that this build compiles: a build without a layer (the sanitizer
# build has no MPI) has no compile commands for it, so clang-tidy could not parse its files.
root=$(pwd)
mapfile -t files < <(sed -n 's/^ *"file": *"\(.*\)",\{0,1\}$/\1/p' "$build/compile_commands.json" |
  sed "s|^$root/||" | grep -E '^(src|apps)/.*\.cpp$' | sort -u)
if ((${#files[@]} == 0)); then
  echo "check-function-size: $build/compile_commands.json names no C++ source under src apps" >&2
  exit 2
fi
# Say what the build leaves out, so that a partial check is not mistaken for the whole.
skipped=$(comm -23 <(find src apps -type f -name '*.cpp' | sort) <(printf '%s\n' "${files[@]}"))
if [[ -n $skipped ]]; then
  echo "check-function-size: not in this build, not checked: $(wc -l <<< "$skipped") file(s)" \
    "($(tr '\n' ' ' <<< "$skipped" | cut -c1-200))"
fi

# Headers count too (functions defined in a class), each reported once however often included.
config="{CheckOptions: [{key: readability-function-size.LineThreshold, value: $threshold}]}"
raw=$(printf '%s\n' "${files[@]}" |
  xargs -P "$jobs" -n 1 clang-tidy -p "$build" --quiet --checks='-*,readability-function-size' \
    --config="$config" --header-filter="^$root/(src|apps)/" 2> /dev/null || true)
# A file clang-tidy cannot parse would otherwise pass unseen: reported, and the exit status 2.
unreadable=$(grep ': error: ' <<< "$raw" || true)

# A warning line names the function; the note after it gives its length.
found=$(awk -v root="$root/" '
  /warning: function .* exceeds recommended size/ {
    split($0, at, ":"); path = at[1]; sub(root, "", path); line = at[2]
    name = $0; sub(/^.*warning: function \047/, "", name); sub(/\047 exceeds.*$/, "", name)
    next
  }
  name != "" && /note: [0-9]+ lines including/ {
    n = $0; sub(/^.*note: /, "", n); sub(/ lines.*$/, "", n)
    print path ":" line " " name " " n; name = ""
  }' <<< "$raw" | sort -u -t: -k1,1 -k2,2n)

failures=0
declare -A seen=()
while read -r where name lines; do
  [[ -z $where ]] && continue
  path=${where%%:*}
  status="TOO LONG"
  for entry in "${exceptions[@]}"; do
    if [[ $entry == "$path $name" ]]; then
      status="exception"
      seen[$entry]=1
    fi
  done
  if [[ $status == "TOO LONG" ]]; then failures=$((failures + 1)); fi
  printf '%-10s %5s lines  %s  %s\n' "$status" "$lines" "$where" "$name"
done <<< "$found"
# An exception no longer needed is said (not an error), so that the list only shrinks.
for entry in "${exceptions[@]}"; do
  if [[ -z ${seen[$entry]:-} ]]; then
    echo "check-function-size: note: '$entry' is no longer above $threshold lines; remove it" \
      "from the exceptions"
  fi
done

if [[ -n $unreadable ]]; then
  echo "$unreadable" >&2
  echo "check-function-size: clang-tidy could not read the files above" >&2
  exit 2
fi
if ((failures > 0)); then
  echo "check-function-size: $failures function(s) above $threshold lines; split them into" \
    "named steps (or, with a reason, list them in the script's exceptions)" >&2
  exit 1
fi
echo "check-function-size: no function above $threshold lines in ${#files[@]} files" \
  "outside the ${#exceptions[@]} exceptions"
