#!/usr/bin/env python3
"""Reference series of a drum: record them from runs on several beds, or check a run against them.

The regression tier's physics references (docs/testing.md, "References"): the window means of a
run's time series (timeseries.csv, docs/outputs.md) over fixed windows of N_r, with the mean and
the spread across independent beds. A run on another bed must fall within the spread; a change of
the physics (a force law, the integrator, the liquid) moves the means and shows up here, where a
test comparing a run with itself would not see it.

  reference_series.py make -o REF.csv RUN_DIR RUN_DIR ...   # from runs on different beds
  reference_series.py check REF.csv RUN_DIR                  # exit 1 (and say why) if outside

Only the Python standard library is used (no numpy), so the check runs wherever the tests run.
"""

import argparse
import csv
import math
import sys
from pathlib import Path

# The quantities compared, and the smallest tolerance each gets: a window's mean of a count can
# differ by one between beds even where the beds happen to agree, and beta is measured to a
# degree or so on a small bed (docs/outputs.md).
QUANTITIES = {
    "kinetic_energy_J": ("relative", 0.05),
    "mean_speed_m_s": ("relative", 0.05),
    "beta_deg": ("absolute", 1.0),
    "contacts": ("absolute", 2.0),
    "wall_contacts": ("absolute", 2.0),
    "bridges": ("absolute", 2.0),
    "N_g_plus": ("absolute", 2.0),
    "N_g_minus": ("absolute", 2.0),
}
# The window of N_r each mean covers; the first window starts after the spin-up of the flow.
WINDOW = 0.1
START = 0.2
# Tolerance: K times the bed-to-bed standard deviation, widened by sqrt(1 + 1/beds) for a run on
# a bed that is not among the references. Three beds give each window's deviation with two
# degrees of freedom only (one window in ten comes out below a third of the true spread), so the
# check pools each quantity's spread over the windows: relative to the mean for energy and speed,
# which fall by a factor of two as the flow settles, absolute for the others.
K = 4.0


def read_series(run_dir):
    path = Path(run_dir) / "timeseries.csv"
    if not path.is_file():
        sys.exit(f"reference_series: {path} does not exist (is {run_dir} a run folder?)")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"reference_series: {path} holds no samples")
    return rows


def window_means(rows):
    """{(window index): {quantity: mean}} over the windows that hold at least one sample."""
    sums = {}
    for row in rows:
        n_r = float(row["N_r"])
        if n_r < START:
            continue
        w = int((n_r - START) // WINDOW)
        acc = sums.setdefault(w, {"n": 0})
        acc["n"] += 1
        for q in QUANTITIES:
            if q in row and row[q] != "":
                acc[q] = acc.get(q, 0.0) + float(row[q])
    out = {}
    for w, acc in sums.items():
        out[w] = {q: acc[q] / acc["n"] for q in QUANTITIES if q in acc}
    return out


def make(args):
    if len(args.runs) < 2:
        sys.exit("reference_series make: give runs on at least two beds (the spread needs them)")
    per_run = [window_means(read_series(r)) for r in args.runs]
    windows = sorted(set.intersection(*(set(m) for m in per_run)))
    if not windows:
        sys.exit("reference_series make: the runs share no window of N_r")
    fields = ["window", "N_r_from", "N_r_to", "beds"]
    for q in QUANTITIES:
        fields += [f"{q}_mean", f"{q}_std"]
    with open(args.output, "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(fields)
        for w in windows:
            row = [w, f"{START + w * WINDOW:.3f}", f"{START + (w + 1) * WINDOW:.3f}", len(per_run)]
            for q in QUANTITIES:
                values = [m[w][q] for m in per_run if q in m[w]]
                mean = sum(values) / len(values)
                var = sum((v - mean) ** 2 for v in values) / (len(values) - 1)
                row += [repr(mean), repr(math.sqrt(var))]
            out.writerow(row)
    print(f"reference_series: {len(windows)} windows from {len(per_run)} runs -> {args.output}")


def check(args):
    with open(args.reference, newline="") as f:
        reference = list(csv.DictReader(f))
    got = window_means(read_series(args.run))
    pooled = {}
    for q, (kind, _) in QUANTITIES.items():
        terms = []
        for ref in reference:
            mean, std = float(ref[f"{q}_mean"]), float(ref[f"{q}_std"])
            if kind == "relative":
                if mean != 0.0:
                    terms.append((std / mean) ** 2)
            else:
                terms.append(std**2)
        pooled[q] = math.sqrt(sum(terms) / len(terms)) if terms else 0.0
    failures = []
    compared = 0
    for ref in reference:
        w = int(ref["window"])
        if w not in got:
            failures.append(f"window {w} (N_r {ref['N_r_from']}..{ref['N_r_to']}): no samples in the run")
            continue
        beds = int(ref["beds"])
        for q, (kind, floor) in QUANTITIES.items():
            if q not in got[w]:
                continue
            mean = float(ref[f"{q}_mean"])
            std = pooled[q] * abs(mean) if kind == "relative" else pooled[q]
            least = floor * abs(mean) if kind == "relative" else floor
            tolerance = max(K * std * math.sqrt(1.0 + 1.0 / beds), least)
            value = got[w][q]
            compared += 1
            if abs(value - mean) > tolerance:
                failures.append(
                    f"window {w} (N_r {ref['N_r_from']}..{ref['N_r_to']}): {q} = {value:.6g}, "
                    f"reference {mean:.6g} +- {tolerance:.3g} (pooled bed spread {std:.3g})")
    if failures:
        print(f"reference_series: {len(failures)} of {compared} window means outside the beds' spread:")
        for line in failures:
            print("  " + line)
        return 1
    print(f"reference_series: all {compared} window means within the beds' spread")
    return 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    m = sub.add_parser("make", help="record a reference from runs on different beds")
    m.add_argument("-o", "--output", required=True)
    m.add_argument("runs", nargs="+")
    c = sub.add_parser("check", help="check a run against a reference")
    c.add_argument("reference")
    c.add_argument("run")
    args = parser.parse_args()
    if args.command == "make":
        make(args)
        return 0
    return check(args)


if __name__ == "__main__":
    sys.exit(main())
