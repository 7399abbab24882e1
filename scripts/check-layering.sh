#!/usr/bin/env bash
# Checks that the library's folders include each other only downwards, as docs/ARCHITECTURE.md
# ("Which folder may include which") draws them: each folder's allowed folders below, and the
# few files that sit above their folder, each with why. Fails naming every include outside them.
#   scripts/check-layering.sh
set -euo pipefail
cd "$(dirname "$0")/.."

# folder -> the folders its files may include (besides its own and core, which all may).
declare -A allowed=(
  [core]=""
  [particles]=""
  [walls]=""
  [analysis]="particles"
  [neighbor]="particles"
  [contact]="particles"
  [models]="contact"
  [integrate]="contact models"
  [liquid]="contact models particles"
  [parallel]="contact neighbor particles"
  [io]="contact neighbor parallel particles walls"
  [sim]="analysis contact integrate io liquid models neighbor parallel particles walls"
  [parallel/mpi]="contact integrate io neighbor parallel particles sim walls"
  [app]="io sim"
  [sweep]="io"
)
# Files above their folder's place: "file included-folder", each with its reason.
exceptions=(
  # The run's contact model composes the laws with the sweep's pair record and the liquid
  # model; it lives beside the contact state it acts on (contact/ holds both the low state and
  # this composition).
  "src/granudrum/contact/contact_model.hpp models"
  "src/granudrum/contact/contact_model.hpp integrate"
  "src/granudrum/contact/contact_model.hpp liquid"
  # The exact checkpoint of a Simulation reads and writes its parts' data.
  "src/granudrum/io/simulation_state.cpp sim"
)

failures=0
while IFS= read -r file; do
  rel=${file#src/granudrum/}
  folder=${rel%/*}
  [[ $folder == sim/run ]] && folder=sim # the drum run's analyzers and writers are sim's
  [[ -v allowed[$folder] ]] || {
    echo "check-layering: $file: folder '$folder' has no place in the layering; add it" >&2
    failures=$((failures + 1))
    continue
  }
  while IFS= read -r included; do
    [[ $included == "$folder" || $included == core ]] && continue
    # parallel/mpi may include parallel; parallel may not include parallel/mpi.
    ok=0
    for a in ${allowed[$folder]}; do [[ $included == "$a" ]] && ok=1; done
    for e in "${exceptions[@]}"; do [[ $e == "$file $included" ]] && ok=1; done
    if ((ok == 0)); then
      echo "check-layering: $file includes granudrum/$included/, which '$folder' may not" >&2
      failures=$((failures + 1))
    fi
  done < <(grep -oE '^#include "granudrum/[a-z_]+(/mpi)?/' "$file" |
    sed -E 's|^#include "granudrum/||; s|/$||' | sort -u)
done < <(find src/granudrum -type f \( -name '*.cpp' -o -name '*.hpp' \) | sort)

if ((failures > 0)); then
  echo "check-layering: $failures include(s) against the layering of docs/ARCHITECTURE.md" >&2
  exit 1
fi
echo "check-layering: every include of src/granudrum follows the layering"
