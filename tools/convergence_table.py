#!/usr/bin/env python3
"""Time-step convergence table of a drum sweep over run.dt_s (examples/sweeps/convergence-*.toml).

For each run of the sweep folder: the means over the last rotation (N_r from rotations - 1 to
rotations) of the mean speed, beta, contacts and bridges, and N_g+ and N_g- at the last sample.
For each time step: the mean over its beds and their range. The smallest step is the reference,
and each larger step gets a table against it (largest first): a quantity converges when the
difference of the two means lies within the larger of the two ranges of the beds (docs/models.md,
"Convergence of the drum"). Prints Markdown tables.

    python3 tools/convergence_table.py SWEEP_DIR [--rotations R] [--runs-csv FILE]

--runs-csv writes each finished run's values (run, dt_s, then the quantities) to FILE, a record
small enough to keep with the results.
"""
import argparse
import csv
import json
import pathlib
import sys

QUANTITIES = [
    ("mean speed (mm/s)", "mean_speed_m_s", "window", 1e3),
    ("beta (deg)", "beta_deg", "window", 1.0),
    ("contacts", "contacts", "window", 1.0),
    ("wall contacts", "wall_contacts", "window", 1.0),
    ("bridges", "bridges", "window", 1.0),
    ("N_g+", "N_g_plus", "last", 1.0),
    ("N_g-", "N_g_minus", "last", 1.0),
]


def run_values(run_dir, rotations):
    with open(run_dir / "timeseries.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{run_dir}: timeseries.csv has no rows")
    last_nr = float(rows[-1]["N_r"])
    if last_nr < rotations - 1e-6:
        return None  # not finished
    window = [r for r in rows if rotations - 1.0 <= float(r["N_r"]) <= rotations + 1e-9]
    out = {}
    for _, column, kind, scale in QUANTITIES:
        if kind == "window":
            out[column] = scale * sum(float(r[column]) for r in window) / len(window)
        else:
            out[column] = scale * float(rows[-1][column])
    return out


def print_table(dt_a, runs_a, dt_b, runs_b):
    """One Markdown table: the step dt_a against the reference dt_b."""
    print(f"| quantity | dt = {dt_a:g} s ({len(runs_a)} beds) | dt = {dt_b:g} s ({len(runs_b)} beds)"
          " | difference | bed range | within |")
    print("|---|---|---|---|---|---|")
    for label, column, _, _ in QUANTITIES:
        a = [r[column] for r in runs_a]
        b = [r[column] for r in runs_b]
        mean_a, mean_b = sum(a) / len(a), sum(b) / len(b)
        spread = max(max(a) - min(a), max(b) - min(b))
        diff = mean_a - mean_b
        verdict = "yes" if abs(diff) <= spread else "**no**"
        print(f"| {label} | {mean_a:.4g} [{min(a):.4g}, {max(a):.4g}] | {mean_b:.4g} "
              f"[{min(b):.4g}, {max(b):.4g}] | {diff:+.3g} | {spread:.3g} | {verdict} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=pathlib.Path, help="the sweep folder (granudrum sweep -o)")
    parser.add_argument("--rotations", type=float, default=2.0,
                        help="the runs' length in rotations (default 2)")
    parser.add_argument("--runs-csv", type=pathlib.Path,
                        help="also write each finished run's values to this CSV file")
    args = parser.parse_args()
    runs_dir = args.sweep / "runs"
    if not runs_dir.is_dir():
        raise SystemExit(f"{args.sweep}: no runs/ folder: is it a granudrum sweep folder?")
    by_dt = {}
    unfinished = []
    records = []
    for run in sorted(p for p in runs_dir.iterdir() if p.is_dir()):
        summary = run / "summary.json"
        if not summary.is_file():
            unfinished.append(run.name)
            continue
        dt = json.loads(summary.read_text())["dt_s"]
        values = run_values(run, args.rotations)
        if values is None:
            unfinished.append(run.name)
            continue
        by_dt.setdefault(dt, []).append(values)
        # In the units of timeseries.csv (the table scales the speed to mm/s).
        records.append({"run": run.name, "dt_s": dt,
                        **{q[1]: values[q[1]] / q[3] for q in QUANTITIES}})
    if args.runs_csv is not None:
        if args.runs_csv.exists() and not args.runs_csv.is_file():
            raise SystemExit(f"{args.runs_csv}: not a regular file; give a file path")
        with open(args.runs_csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=["run", "dt_s"] + [q[1] for q in QUANTITIES])
            writer.writeheader()
            writer.writerows(records)
    if len(by_dt) < 2:
        raise SystemExit(f"{args.sweep}: finished runs at {len(by_dt)} time steps, 2 or more needed"
                         f" (unfinished: {', '.join(unfinished) or 'none'})")
    # The smallest step is the reference; each larger one is compared with it, in a table of
    # its own (largest first).
    steps = sorted(by_dt.items(), reverse=True)
    dt_ref, runs_ref = steps[-1]
    for index, (dt, runs) in enumerate(steps[:-1]):
        if index > 0:
            print()
        print_table(dt, runs, dt_ref, runs_ref)
    if unfinished:
        print(f"\nunfinished runs left out: {', '.join(unfinished)}", file=sys.stderr)


if __name__ == "__main__":
    main()
