#!/usr/bin/env bash
# A physics reference check (docs/testing.md, "References"): runs an example on a bed that is not
# among its references and checks its window means against their bed-to-bed spread.
#   check_reference.sh GRANUDRUM EXAMPLE.toml REFERENCE.csv OUTDIR
set -euo pipefail
granudrum=$1 example=$2 reference=$3 outdir=$4
here="$(cd "$(dirname "$0")/../.." && pwd)"
# Bed 4: the references were recorded on beds 1, 2, 3, 5 and 6 (tools/reference_series.py make).
"$granudrum" -q run "$example" -o "$outdir" --force --set particles.seed=4 --set run.seed=4 \
  --set run.threads=1
python3 "$here/tools/reference_series.py" check "$reference" "$outdir"
