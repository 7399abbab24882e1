#!/usr/bin/env python3
# Plots a granudrum sweep folder: growth curves per point, k+ and k- against the swept
# parameter, the population's kernels, and the phase diagram of granule survival.
"""Plot a granudrum parameter study (granudrum sweep).

  plot_sweep.py DIR [-o OUTDIR]

Reads DIR/sweep.json (the expanded sweep), DIR/results.csv, DIR/points.csv and each finished
run's DIR/runs/<id>/timeseries.csv, and writes into DIR/plots (or OUTDIR):

  curves.png         N_g, N_g+ and N_g- against N_r, one colour per point, one line per bed
  rates.png          k+ and k- (per rotation) against the first swept key, one line per value
                     of the second key; error bars: the spread across beds (sample standard
                     deviation), or the fits' standard errors where a point has one bed
  kernels.png        population runs (granulation.mode = "population"): the three aggregation
                     kernels' fitted beta0 (constant, sum, equipartition), the granules and
                     their d50 at the end, and the breakage rate, against the first swept key;
                     error bars as for rates.png
  phase_diagram.png  when <d> and alpha both vary: each point in the (<d>, alpha) plane marked
                     grows (k+ > k-) or disappears, and the frontier between the two drawn at the
                     geometric middle of neighbouring <d> of different class
docs/sweeps.md describes the files and the plots. Needs matplotlib and numpy (Debian:
python3-matplotlib, python3-numpy).
"""

import argparse
import csv
import json
import math
import os
import sys

from plot_env import require_matplotlib  # noqa: E402 (tools/ is on sys.path: this script's folder)

require_matplotlib("plot_sweep.py")

import numpy as np  # noqa: E402
import matplotlib  # noqa: E402,F401
import matplotlib.pyplot as plt

C_GROWS = "#2ca02c"
C_DIES = "#d62728"
C_PLUS = "#2ca02c"
C_MINUS = "#9467bd"
MICRO = 1e6  # m -> um


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def label_of(key):
    return key.split(".")[-1]


def axis_values(manifest, key):
    for axis in manifest["axes"]:
        if axis["keys"][0] == key:
            return axis["labels"]
    return []


def plot_curves(sweep_dir, manifest, results, out):
    """N_g, N_g+, N_g- against N_r for every finished run, one colour per point."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5), constrained_layout=True)
    names = [p["name"] for p in manifest["points"]]
    cmap = plt.get_cmap("viridis", max(2, len(names)))
    seen = set()
    drawn = 0
    for row in results:
        if row["status"] != "done":
            continue
        path = os.path.join(sweep_dir, "runs", row["run"], "timeseries.csv")
        if not os.path.exists(path):
            continue
        series = read_csv(path)
        if not series:
            continue
        n_r = np.array([number(s["N_r"]) for s in series])
        colour = cmap(names.index(row["point"]) if row["point"] in names else 0)
        label = row["point"] if row["point"] not in seen else None
        seen.add(row["point"])
        for ax, column in zip(axes, ("N_g", "N_g_plus", "N_g_minus")):
            ax.plot(n_r, [number(s[column]) for s in series], color=colour, lw=1.0, label=label)
        drawn += 1
    for ax, title in zip(axes, ("granule size $N_g$", "accretion $N_g^+$", "erosion $N_g^-$")):
        ax.set_xlabel("rotations $N_r$")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("particles")
    if drawn:
        axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{manifest.get('source', '')}: {drawn} runs (one line per bed)")
    fig.savefig(os.path.join(out, "curves.png"), dpi=120)
    plt.close(fig)


def swept_groups(manifest, points):
    """The first swept key, the second (or None), and the done points grouped by the second."""
    axes_keys = [a["keys"][0] for a in manifest["axes"] if len(a["labels"]) > 1]
    if not axes_keys:
        axes_keys = [a["keys"][0] for a in manifest["axes"]]
    if not axes_keys:
        return None, None, {}
    x_key = axes_keys[0]
    group_key = axes_keys[1] if len(axes_keys) > 1 else None
    groups = {}
    for p in points:
        if p["beds_done"] in ("", "0"):
            continue
        g = p[group_key] if group_key else ""
        groups.setdefault(g, []).append(p)
    return x_key, group_key, groups


def x_of(rows, x_key):
    x = np.array([number(r[x_key]) for r in rows])
    if np.all(np.isnan(x)):  # a string-valued key: its position in the grid
        x = np.arange(len(rows), dtype=float)
    return x


def rate_error_bars(y, yerr):
    """The (lower, upper) bars of rates that cannot be negative: k+ and k- are fitted >= 0
    (k- = 0 where the fit holds it at its bound), so a bar reaching below zero is cut at zero and
    the one of a rate at zero shows only its upper bound."""
    y = np.asarray(y, dtype=float)
    yerr = np.asarray(yerr, dtype=float)
    return np.vstack([np.minimum(yerr, np.maximum(y, 0.0)), yerr])


def plot_rates(manifest, points, out):
    """k+ and k- against the first swept key, one line per value of the second."""
    x_key, group_key, groups = swept_groups(manifest, points)
    if not groups:
        return False
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
    x_all = []
    for gi, (g, rows) in enumerate(groups.items()):
        x = x_of(rows, x_key)
        x_all.extend(x)
        for ax, name, colour in ((axes[0], "k_plus", C_PLUS), (axes[1], "k_minus", C_MINUS)):
            y = np.array([number(r[f"{name}_mean"]) for r in rows])
            spread = np.array([number(r[f"{name}_std"]) for r in rows])
            err = np.array([number(r[f"{name}_err_mean"]) for r in rows])
            yerr = rate_error_bars(y, np.where(np.isnan(spread), err, spread))
            label = f"{label_of(group_key)} = {g}" if group_key else None
            ax.errorbar(x, y, yerr=yerr, marker="o", capsize=3, lw=1.2, label=label,
                        color=None if group_key else colour)
    for ax, title in zip(axes, ("accretion rate $k^+$", "erosion rate $k^-$")):
        ax.set_xlabel(x_key)
        ax.set_ylabel("particles per rotation")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        finite = [v for v in x_all if v > 0 and math.isfinite(v)]
        if finite and max(finite) / min(finite) > 20:
            ax.set_xscale("log")
        if group_key:
            ax.legend(fontsize=8)
    fig.suptitle("mean over beds; error bars: spread across beds (or the fit's error for one bed), "
                 "cut at zero")
    fig.savefig(os.path.join(out, "rates.png"), dpi=120)
    plt.close(fig)
    return True


KERNEL_PANELS = (
    ("aggregation kernels' fitted $\\beta_0$",
     (("beta0_constant", "constant"), ("beta0_sum", "sum (Golovin)"),
      ("beta0_equipartition", "equipartition (EKE)")), "beta0 (each kernel's unit, docs/population.md)"),
    ("granules at the end", (("granules_final", None),), "granules"),
    ("granules' d50 at the end", (("d50_final_m", None),), "d50 (µm)"),
    ("breakage selection rate, all classes", (("breakage_rate_per_s", None),), "S (1/s)"),
)


def plot_kernels(manifest, points, out):
    """The population's kernels and sizes against the first swept key (population runs only)."""
    if not points or "beta0_constant_mean" not in points[0]:
        return False
    x_key, group_key, groups = swept_groups(manifest, points)
    # The points with a population run among their beds (the columns are empty for the others).
    rows_with = {}
    for g, rows in groups.items():
        kept = [r for r in rows if not math.isnan(number(r["beta0_constant_mean"]))]
        if kept:
            rows_with[g] = kept
    if not rows_with:
        return False
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    for ax, (title, series, ylabel) in zip(axes.flat, KERNEL_PANELS):
        for g, rows in rows_with.items():
            x = x_of(rows, x_key)
            for column, name in series:
                scale = MICRO if column.endswith("_m") else 1.0
                y = np.array([number(r[f"{column}_mean"]) for r in rows]) * scale
                spread = np.array([number(r[f"{column}_std"]) for r in rows]) * scale
                parts = [f"{label_of(group_key)} = {g}" if group_key else None, name]
                label = ", ".join(p for p in parts if p) or None
                ax.errorbar(x, y, yerr=np.where(np.isnan(spread), 0.0, spread), marker="o",
                            capsize=3, lw=1.2, label=label)
        ax.set_xlabel(x_key)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(alpha=0.3, which="both")
        if len(series) > 1:  # three kernels, each in its own unit: a log axis shows each trend
            values = [v for line in ax.get_lines() for v in line.get_ydata() if v > 0]
            if values:
                ax.set_yscale("log")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle("population runs: mean over beds; error bars: spread across beds")
    fig.savefig(os.path.join(out, "kernels.png"), dpi=120)
    plt.close(fig)
    return True


def plot_phase_diagram(points, out):
    """Grows / disappears in the (<d>, alpha) plane with the frontier."""
    rows = [p for p in points if p["grows"] in ("0", "1")]
    d = np.array([number(p["mean_diameter_m"]) for p in rows])
    a = np.array([number(p["alpha"]) for p in rows])
    if len(rows) < 2 or len(set(d)) < 2 or len(set(a)) < 2:
        return False
    grows = np.array([p["grows"] == "1" for p in rows])
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    ax.scatter(d[grows] * MICRO, a[grows], s=80, marker="o", color=C_GROWS, label="granule grows ($k^+ > k^-$)")
    ax.scatter(d[~grows] * MICRO, a[~grows], s=80, marker="x", color=C_DIES, label="granule disappears")
    # The frontier: for each alpha, between neighbouring <d> of different class.
    frontier = []
    for alpha in sorted(set(a)):
        sel = np.where(a == alpha)[0]
        order = sel[np.argsort(d[sel])]
        for i, j in zip(order[:-1], order[1:]):
            if grows[i] != grows[j]:
                frontier.append((math.sqrt(d[i] * d[j]) * MICRO, alpha))
    if frontier:
        fx, fy = zip(*sorted(frontier, key=lambda t: t[1]))
        ax.plot(fx, fy, "k--", lw=1.5, label="frontier")
    ax.set_xscale("log")
    ax.set_xlabel(r"mean diameter $\langle d \rangle$ (µm)")
    ax.set_ylabel(r"size ratio $\alpha$")
    ax.set_title("granule survival")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="best")
    fig.savefig(os.path.join(out, "phase_diagram.png"), dpi=120)
    plt.close(fig)
    return True


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dir", help="sweep folder (granudrum sweep -o DIR)")
    parser.add_argument("-o", "--output", help="folder for the plots (default DIR/plots)")
    args = parser.parse_args()
    manifest_path = os.path.join(args.dir, "sweep.json")
    if not os.path.exists(manifest_path):
        sys.exit(f"plot_sweep.py: error: {args.dir} is not a sweep folder (no sweep.json)")
    for table in ("results.csv", "points.csv"):
        if not os.path.exists(os.path.join(args.dir, table)):
            sys.exit(f"plot_sweep.py: error: no {table} in {args.dir}; run granudrum sweep --collect {args.dir}")
    with open(manifest_path) as f:
        manifest = json.load(f)
    results = read_csv(os.path.join(args.dir, "results.csv"))
    points = read_csv(os.path.join(args.dir, "points.csv"))
    out = args.output or os.path.join(args.dir, "plots")
    os.makedirs(out, exist_ok=True)
    failed = 0
    for name, job in (
        ("curves.png", lambda: plot_curves(args.dir, manifest, results, out)),
        ("rates.png", lambda: plot_rates(manifest, points, out)),
        ("kernels.png", lambda: plot_kernels(manifest, points, out)),
        ("phase_diagram.png", lambda: plot_phase_diagram(points, out)),
    ):
        try:
            made = job()
            if made is not False:
                print(f"wrote {os.path.join(out, name)}")
        except Exception as e:  # one failed plot does not stop the others
            failed += 1
            print(f"plot_sweep.py: {name} failed: {e}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
