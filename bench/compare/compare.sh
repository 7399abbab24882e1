#!/usr/bin/env bash
# granudrum against LIGGGHTS 3.8 and LAMMPS on the same drum, bed, contact law and step count,
# with the 'peer' parameter set (damping 5e-6 N s/m, dt 2e-8 s: where every code is stable).
# Prints each code's ns per particle-step and the ratios measured in this one run, ending with
# one line per comparison:   granudrum/LIGGGHTS dry 1-thread: 3.4x   (> 1: granudrum is faster)
#
# usage: bench/compare/compare.sh [options]
#   --granudrum BIN   granudrum program (default: $GRANUDRUM, else build*/apps/granudrum)
#   --bed DATA        LAMMPS data file of the settled 5k bed (id type diameter density x y z,
#                     centred on z, type 2 = wet); default: granudrum's own bench bed, converted
#   --beds-dir DIR    where granudrum caches its bench bed (default: ./bench-beds)
#   --steps N         timed steps of every run (default 20000)
#   --warmup N        untimed steps before them (default 2000)
#   --threads "1 2"   thread counts / MPI ranks to compare (default "1")
#   --no-wet          skip the wet comparison
#   --work DIR        folder for the inputs, logs and results (default ./compare-out)
#   --gd-set K=V      extra --set for granudrum (repeatable), e.g. run.skin_fraction=0.5
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
gd="${GRANUDRUM:-}"
bed_data=""
beds_dir="bench-beds"
steps=20000
warmup=2000
threads="1"
wet=1
work="compare-out"
gd_set=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --granudrum) gd="$2"; shift 2 ;;
    --bed) bed_data="$2"; shift 2 ;;
    --beds-dir) beds_dir="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --warmup) warmup="$2"; shift 2 ;;
    --threads) threads="$2"; shift 2 ;;
    --no-wet) wet=0; shift ;;
    --work) work="$2"; shift 2 ;;
    --gd-set) gd_set+=(--set "$2"); shift 2 ;;
    -h|--help) awk 'NR > 1 && /^#/ {sub(/^# ?/, ""); print; next} NR > 1 {exit}' "$0"; exit 0 ;;
    *) echo "compare.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
done

# ---- what must be installed
if [[ -z "$gd" ]]; then
  for c in "$root"/build/apps/granudrum "$root"/build-*/apps/granudrum; do
    if [[ -x "$c" ]]; then gd="$c"; break; fi
  done
fi
missing=()
[[ -n "$gd" && -x "$gd" ]] || missing+=("granudrum (build it: cmake --preset release && cmake --build build; or pass --granudrum BIN)")
command -v liggghts >/dev/null || missing+=("liggghts (LIGGGHTS-PUBLIC 3.8)")
command -v lmp >/dev/null || missing+=("lmp (LAMMPS)")
command -v python3 >/dev/null || missing+=("python3")
for t in $threads; do
  if [[ "$t" -gt 1 ]] && ! command -v mpirun >/dev/null; then missing+=("mpirun (Open MPI, comes with the peers)"); fi
done
if [[ ${#missing[@]} -gt 0 ]]; then
  echo "compare.sh: missing: ${missing[*]}" >&2
  echo "Install the peers on Debian 12 (as root, about 1 GB): apt-get install -y liggghts lammps" >&2
  exit 2
fi

mkdir -p "$work"
work="$(cd "$work" && pwd)"
echo "== granudrum vs LIGGGHTS / LAMMPS: $steps timed steps after $warmup, threads: $threads"
echo "   machine: $(hostname), $(nproc) hardware threads; load:$(uptime | sed 's/.*load average://')"
echo "   granudrum: $gd ($("$gd" --version))"
echo "   LIGGGHTS: $(dpkg-query -W -f='${Version}' liggghts 2>/dev/null || echo '?'); LAMMPS: $(dpkg-query -W -f='${Version}' lammps 2>/dev/null || echo '?')"

# ---- the shared inputs: bed (SI and CGS), drum mesh
# The case (granudrum's bench, bench/harness/bench.hpp): drum 400 um across and long,
# 96 facets, 156.6 rad/s about +z; k_n 100, k_t 80 N/m, mu 0.5, walls the same.
diameter=400e-6
length=400e-6
omega=156.6
period=$(python3 -c "import math; print(repr(2*math.pi/$omega))")
gamma=5e-6       # N s/m ('peer' set)
dt=2e-8          # s
skin_si=5e-6     # m: the peers' neighbour skin (granudrum keeps its own default)
if [[ -z "$bed_data" ]]; then
  echo "-- preparing granudrum's bench bed in $beds_dir (filled once, then cached)"
  "$gd" -q bench --case drum5k-dry --steps 1 --warmup 0 --sample-every 0 --beds-dir "$beds_dir" >/dev/null
  bed_file="$(ls -t "$beds_dir"/drum5k-*.bed | head -1)"
  python3 "$here/peer_inputs.py" bed2data "$bed_file" "$work/bed_si.data" --wet 100 300 --seed 1
  bed_data="$work/bed_si.data"
fi
bed_data="$(cd "$(dirname "$bed_data")" && pwd)/$(basename "$bed_data")"
python3 "$here/peer_inputs.py" cgs "$bed_data" "$work/bed_cgs.data" >/dev/null
python3 "$here/peer_inputs.py" stl "$diameter" "$length" 96 "$work/drum.stl" >/dev/null
natoms=$(awk '$2 == "atoms" {print $1; exit}' "$bed_data")
echo "   bed: $bed_data ($natoms particles); drum mesh: $work/drum.stl (384 triangles)"

# ---- runners; each prints the ns per particle-step of its timed steps (wall clock)
# cpu_meter FILE CMD...: runs CMD and writes the user+system CPU seconds of it and all its
# children (MPI ranks included) to FILE. On a shared, loaded machine the wall clock of a code
# depends on what else runs; its CPU time much less, so the CPU ratio is a cross-check.
cpu_meter() {
  python3 -c '
import resource, subprocess, sys
rc = subprocess.call(sys.argv[2:])
r = resource.getrusage(resource.RUSAGE_CHILDREN)
open(sys.argv[1], "w").write("%.3f\n" % (r.ru_utime + r.ru_stime))
sys.exit(rc)' "$@"
}
launch() { # NP TAG CMD...
  local np="$1" tag="$2"; shift 2
  if [[ "$np" -gt 1 ]]; then
    cpu_meter "$work/cpu_$tag" mpirun --allow-run-as-root --oversubscribe -np "$np" "$@"
  else
    cpu_meter "$work/cpu_$tag" "$@"
  fi
}
# The peers' "Loop time of T on P procs for N steps with M atoms" of the last run (the timed one).
peer_ns() { # LOG
  awk '/^Loop time of/ {t=$4; n=$9; m=$12} END {if (n > 0) printf "%.1f", t*1e9/(n*m); else print "nan"}' "$1"
}
peer_atoms_left() { # LOG: atoms at the end of the timed run (a blow-up loses atoms)
  awk '/^ *Step/ {h=1; next} h && NF > 1 && $1 ~ /^[0-9]+$/ {a=$2} /^Loop time/ {h=0} END {print a}' "$1"
}
gd_ns() { # JSON
  python3 -c "import json,sys; print('%.1f' % json.load(open(sys.argv[1]))['results'][0]['ns_per_particle_step'])" "$1"
}
run_granudrum() { # CASE NP TAG
  local log="$work/granudrum_$3.log"
  launch 1 "granudrum_$3" "$gd" bench --case "$1" --params peer --threads "$2" --steps "$steps" --warmup "$warmup" --sample-every 0 \
    --peer-bed "$bed_data" --json "$work/granudrum_$3.json" "${gd_set[@]}" >"$log" 2>&1 ||
    { echo "granudrum failed, see $log" >&2; echo nan; return 0; }
  gd_ns "$work/granudrum_$3.json"
}
run_liggghts() { # dry|wet NP TAG
  local log="$work/liggghts_$3.log" args
  if [[ "$1" == dry ]]; then
    args=(-in "$here/in.liggghts_dry" -var data "$bed_data" -var mesh "$work/drum.stl" -var gamma "$gamma"
          -var skin "$skin_si")
  else # CGS: gamma x 1e3 g/s, skin x 100 cm, sigma 72 dyn/cm, 0.01 poise
    args=(-in "$here/in.liggghts_wet" -var data "$work/bed_cgs.data" -var mesh "$work/drum.stl"
          -var gamma "$(python3 -c "print($gamma*1e3)")" -var skin "$(python3 -c "print($skin_si*100)")"
          -var liquid 0.09 -var sigma 72.0 -var visc 0.01)
  fi
  (cd "$work" && launch "$2" "liggghts_$3" stdbuf -o0 liggghts "${args[@]}" -var dt "$dt" -var period "$period" -var nwarm "$warmup" \
    -var nsteps "$steps" -var pz "$2" -log "$log" >/dev/null 2>&1) || { echo "LIGGGHTS failed, see $log" >&2; echo nan; return 0; }
  check_atoms "$log" LIGGGHTS
  peer_ns "$log"
}
run_lammps() { # NP TAG
  local log="$work/lammps_$2.log"
  (cd "$work" && launch "$1" "lammps_$2" lmp -in "$here/in.lammps_dry" -var data "$bed_data" -var gamma "$gamma" -var dt "$dt" \
    -var skin "$skin_si" -var omega "$omega" -var radius 2.0e-4 -var zlo -2.0e-4 -var zhi 2.0e-4 \
    -var nwarm "$warmup" -var nsteps "$steps" -var pz "$1" -log "$log" >/dev/null 2>&1) ||
    { echo "LAMMPS failed, see $log" >&2; echo nan; return 0; }
  check_atoms "$log" LAMMPS
  peer_ns "$log"
}
check_atoms() { # LOG NAME
  local left; left=$(peer_atoms_left "$1")
  if [[ "$left" != "$natoms" ]]; then echo "warning: $2 ended with $left of $natoms particles (unstable?), see $1" >&2; fi
}
ratio() { python3 -c "import sys; a, b = float(sys.argv[1]), float(sys.argv[2]); print('%.2f' % (a / b) if b > 0 and a == a else 'nan')" "$1" "$2"; }

# ---- the runs, interleaved per thread count so that the ratios share the machine's state
declare -A ns
for t in $threads; do
  echo "-- $t thread(s) / MPI rank(s)"
  ns[gd_dry_$t]=$(run_granudrum drum5k-dry "$t" "dry_$t");  echo "   granudrum dry: ${ns[gd_dry_$t]} ns/particle-step"
  ns[lig_dry_$t]=$(run_liggghts dry "$t" "dry_$t");          echo "   LIGGGHTS  dry: ${ns[lig_dry_$t]} ns/particle-step"
  ns[lmp_dry_$t]=$(run_lammps "$t" "dry_$t");                echo "   LAMMPS    dry: ${ns[lmp_dry_$t]} ns/particle-step"
  if [[ $wet -eq 1 ]]; then
    ns[gd_wet_$t]=$(run_granudrum drum5k-wet "$t" "wet_$t"); echo "   granudrum wet: ${ns[gd_wet_$t]} ns/particle-step"
    ns[lig_wet_$t]=$(run_liggghts wet "$t" "wet_$t");        echo "   LIGGGHTS  wet: ${ns[lig_wet_$t]} ns/particle-step"
  fi
done

cpu() { cat "$work/cpu_$1" 2>/dev/null || echo nan; }
echo "-- CPU seconds of each whole process (same steps; set-up included), a load-insensitive cross-check"
for t in $threads; do
  line="   $t thread(s): granudrum dry $(cpu "granudrum_dry_$t"), LIGGGHTS dry $(cpu "liggghts_dry_$t"), LAMMPS dry $(cpu "lammps_dry_$t")"
  [[ $wet -eq 1 ]] && line+=", granudrum wet $(cpu "granudrum_wet_$t"), LIGGGHTS wet $(cpu "liggghts_wet_$t")"
  echo "$line"
  echo "   CPU-time ratios $t thread(s): LIGGGHTS/granudrum dry $(ratio "$(cpu "liggghts_dry_$t")" "$(cpu "granudrum_dry_$t")")x, LAMMPS/granudrum dry $(ratio "$(cpu "lammps_dry_$t")" "$(cpu "granudrum_dry_$t")")x$([[ $wet -eq 1 ]] && echo ", LIGGGHTS/granudrum wet $(ratio "$(cpu "liggghts_wet_$t")" "$(cpu "granudrum_wet_$t")")x")"
done
echo "-- throughput ratios (peer ns per particle-step / granudrum ns per particle-step; > 1: granudrum is faster)"
for t in $threads; do
  label="$t-thread"; [[ "$t" -gt 1 ]] && label="$t-thread (granudrum $t OpenMP threads, peers $t MPI ranks)"
  echo "granudrum/LIGGGHTS dry $label: $(ratio "${ns[lig_dry_$t]}" "${ns[gd_dry_$t]}")x"
  echo "granudrum/LAMMPS dry $label: $(ratio "${ns[lmp_dry_$t]}" "${ns[gd_dry_$t]}")x"
  if [[ $wet -eq 1 ]]; then
    echo "granudrum/LIGGGHTS wet $label: $(ratio "${ns[lig_wet_$t]}" "${ns[gd_wet_$t]}")x (approximate match: LIGGGHTS easo capillary/viscous vs granudrum Richefeu capillary + lubrication, same 300 wet particles)"
  fi
done
