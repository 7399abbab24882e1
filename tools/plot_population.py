#!/usr/bin/env python3
# Plots the granule population of a run of granulation.mode = "population": the size
# distribution against N_r, d10/d50/d90 against N_r, and the measured aggregation kernel and
# breakage rate against the fitted kernels (docs/population.md, docs/outputs.md).
"""Plot a granule population run (granulation.mode = "population").

  plot_population.py OUTDIR [-o DIR]

Reads OUTDIR/granule_psd.csv, OUTDIR/population.json (or summary.json -> population),
OUTDIR/timeseries.csv and OUTDIR/summary.json, and writes into OUTDIR (or DIR):

  psd.png     the size distribution against N_r: granules per count class (top) and the share
              of the granules' solid volume in each class (bottom)
  d50.png     d10, d50, d90 (volume-weighted equivalent-sphere diameters) against N_r (top);
              the granules, the wet particles in no granule and the liquid added (bottom)
  kernel.png  left: the measured kernel beta_uv = C_uv / E_uv of every class pair with exposure
              (Poisson errors; a pair without events is drawn at its 1-event bound, open), and
              each fitted kernel's beta0 F_uv / E_uv, with beta0, its error and the deviance
              over dof in the legend; right: the breakage selection rate S(u) per class

and prints the numbers (fits, breakage rates, the population at the end) and, from
OUTDIR/events.csv, how much the sample interval may hide: the share of the granules in a
coalescence or breakage per interval, and how soon the parts of a breakage merge again. Needs
matplotlib and numpy (Debian: python3-matplotlib, python3-numpy).
"""

import argparse
import csv
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from plot_env import require_matplotlib  # noqa: E402

require_matplotlib("plot_population.py")

import numpy as np  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

MICRO = 1e6  # m -> um
FIT_STYLE = {
    "constant": ("#1f77b4", "s", "constant"),
    "sum": ("#d62728", "^", "sum (Golovin)"),
    "equipartition": ("#2ca02c", "D", "EKE"),
}


def fail(message):
    sys.exit(f"plot_population.py: error: {message}")


def read_csv(path):
    if not os.path.exists(path):
        fail(f"'{path}' is missing (is this a run of granulation.mode = \"population\"?)")
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def read_population(outdir):
    path = os.path.join(outdir, "population.json")
    if os.path.exists(path):
        with open(path) as f:
            return json.load(f)
    summary = read_summary(outdir)
    if "population" not in summary:
        fail(f"'{outdir}' has neither population.json nor summary.json -> population "
             "(run granudrum fit OUTDIR)")
    return summary["population"]


def read_summary(outdir):
    path = os.path.join(outdir, "summary.json")
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


def class_columns(header, prefix):
    """The columns number_A_B / volume_m3_A_B, with their lower edges A, in order."""
    cols = []
    for name in header:
        if name.startswith(prefix):
            rest = name[len(prefix):]
            low = rest.split("_")[0]
            try:
                cols.append((name, float(low), rest))
            except ValueError:
                continue
    return cols


def spray_window(summary):
    """The spray's start and stop in N_r (stop None: to the end), or None without a spray."""
    spray = summary.get("config", {}).get("spray", {})
    if not spray or not spray.get("rate_m3_s", 0.0) > 0.0:
        return None
    stop = spray.get("stop_rotations", 0.0)
    return spray.get("start_rotations", 0.0), (stop if stop > spray.get("start_rotations", 0.0)
                                                else None)


def mark_spray(ax, window):
    if window is None:
        return
    start, stop = window
    ax.axvline(start, color="0.4", ls=":", lw=1)
    if stop is not None:
        ax.axvline(stop, color="0.4", ls=":", lw=1)


def plot_psd(psd, summary, out):
    header = list(psd[0].keys())
    n_r = np.array([float(r["N_r"]) for r in psd])
    numbers = class_columns(header, "number_")
    volumes = class_columns(header, "volume_m3_")
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    cmap = plt.get_cmap("viridis", max(2, len(numbers)))
    shown = []
    for k, (name, _, label) in enumerate(numbers):
        y = np.array([float(r[name]) for r in psd])
        if not np.any(y > 0):
            continue
        top.plot(n_r, y, color=cmap(k), lw=1.2, label=label.replace("_inf", "+").replace("_", "-"))
        shown.append(k)
    top.set_yscale("symlog", linthresh=1)
    top.set_ylabel("granules per class")
    top.legend(title="particles", fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    total = np.zeros_like(n_r)
    vol = []
    for name, _, _ in volumes:
        v = np.array([float(r[name]) for r in psd])
        vol.append(v)
        total += v
    share = [np.divide(v, total, out=np.zeros_like(v), where=total > 0) for v in vol]
    bottom.stackplot(n_r, share, colors=[cmap(k) for k in range(len(share))])
    bottom.set_ylim(0, 1)
    bottom.set_ylabel("share of granule volume")
    bottom.set_xlabel("N_r (rotations)")
    window = spray_window(summary)
    for ax in (top, bottom):
        mark_spray(ax, window)
    top.set_title("granule size distribution in count classes"
                  + ("; dotted: the spray's start and stop" if window else ""))
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_d50(psd, series, summary, out):
    n_r = np.array([float(r["N_r"]) for r in psd])
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True, constrained_layout=True)
    for key, style in (("d10_m", ":"), ("d50_m", "-"), ("d90_m", "--")):
        d = np.array([float(r[key]) for r in psd]) * MICRO
        d[d <= 0] = np.nan
        top.plot(n_r, d, "k" + style, lw=1.3, label=key[:-2])
    top.set_ylabel("equivalent-sphere diameter (um)")
    top.legend(loc="upper left")
    top.set_title("volume-weighted percentiles of the granule size")
    granules = np.array([float(r["granules"]) for r in psd])
    free = np.array([float(r["free_wet"]) for r in psd])
    bottom.plot(n_r, granules, color="#1f77b4", label="granules")
    bottom.plot(n_r, free, color="#ff7f0e", label="wet particles in no granule")
    bottom.set_ylabel("count")
    bottom.set_xlabel("N_r (rotations)")
    if series and "liquid_added_m3" in series[0] and any(
            float(r["liquid_added_m3"]) > 0 for r in series):
        twin = bottom.twinx()
        twin.plot([float(r["N_r"]) for r in series],
                  [float(r["liquid_added_m3"]) * 1e12 for r in series], color="0.5", ls="--",
                  label="liquid added")
        twin.set_ylabel("liquid added (nL = 1e-12 m^3)", color="0.4")
        lines = bottom.get_lines() + twin.get_lines()
        bottom.legend(lines, [ln.get_label() for ln in lines], loc="upper left", fontsize=8)
    else:
        bottom.legend(loc="upper left", fontsize=8)
    window = spray_window(summary)
    for ax in (top, bottom):
        mark_spray(ax, window)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_kernel(pop, out):
    edges = pop["class_edges"]
    n = len(edges) - 1
    exposure = np.array(pop["exposure_pair_s"], dtype=float)
    counts = np.array(pop["coalescences"], dtype=float)
    pairs = [(u, v) for u in range(n) for v in range(u, n) if exposure[u][v] > 0]

    def label(k):
        return f"{edges[k]:g}+" if k == n - 1 else f"{edges[k]:g}"

    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 5), constrained_layout=True,
                                      gridspec_kw={"width_ratios": [2.2, 1]})
    x = np.arange(len(pairs))
    measured = np.array([counts[u][v] / exposure[u][v] for u, v in pairs])
    err = np.array([math.sqrt(counts[u][v]) / exposure[u][v] for u, v in pairs])
    seen = np.array([counts[u][v] > 0 for u, v in pairs])
    bound = np.array([1.0 / exposure[u][v] for u, v in pairs])
    if len(pairs):
        left.errorbar(x[seen], measured[seen], yerr=err[seen], fmt="ko", ms=4, capsize=2,
                      label="measured C/E (+- sqrt(C)/E)")
        left.plot(x[~seen], bound[~seen], "o", mfc="none", mec="0.5", ms=4,
                  label="no event: 1/E")
    fits = pop.get("fits", {})
    for name, (color, marker, text) in FIT_STYLE.items():
        f = fits.get(name)
        if not f or "shape_exposure_pair_s" not in f:
            continue
        shape = np.array(f["shape_exposure_pair_s"], dtype=float)
        model = np.array([f["beta0"] * shape[u][v] / exposure[u][v] for u, v in pairs])
        left.plot(x, model, marker=marker, color=color, ls="none", ms=5, mfc="none",
                  label=f"{text}: beta0 = {f['beta0']:.3g} +- {f['beta0_err']:.2g}, "
                        f"deviance {f['deviance']:.1f} / {f['dof']} dof")
    left.set_yscale("log")
    left.set_xticks(x)
    left.set_xticklabels([f"{label(u)},{label(v)}" for u, v in pairs], rotation=70, fontsize=7)
    left.set_xlabel("class pair (u, v): lower edges in particles")
    left.set_ylabel("beta_uv (per granule pair per second)")
    best = pop.get("best_fit", "")
    multi = pop.get("multiway_coalescences", 0)
    left.set_title(f"aggregation kernel: {int(counts[np.triu_indices(n)].sum())} binary "
                   f"coalescences ({multi} multi-way); best fit: {best or 'none'}")
    left.legend(fontsize=7, loc="best")

    rate = np.array(pop.get("selection_rate_per_s", []), dtype=float)
    rate_err = np.array(pop.get("selection_rate_err_per_s", []), dtype=float)
    breaks = np.array(pop.get("breakages", []), dtype=float)
    exposed = np.array(pop.get("breakage_exposure_s", []), dtype=float)
    classes = [k for k in range(len(rate)) if exposed[k] > 0]
    xs = np.arange(len(classes))
    if classes:
        hit = np.array([breaks[k] > 0 for k in classes])
        rs = np.array([rate[k] for k in classes])
        es = np.array([rate_err[k] for k in classes])
        bs = np.array([1.0 / exposed[k] for k in classes])
        right.errorbar(xs[hit], rs[hit], yerr=es[hit], fmt="ko", ms=4, capsize=2,
                       label="S(u) = B/X (+- sqrt(B)/X)")
        right.plot(xs[~hit], bs[~hit], "o", mfc="none", mec="0.5", ms=4, label="no event: 1/X")
        s_all = pop.get("selection_rate_all_per_s", 0.0)
        if s_all > 0:
            right.axhline(s_all, color="#9467bd", ls="--",
                          label=f"all classes: {s_all:.3g} +- "
                                f"{pop.get('selection_rate_all_err_per_s', 0.0):.2g} /s")
        right.set_yscale("log")
        right.set_xticks(xs)
        right.set_xticklabels([label(k) for k in classes], rotation=70, fontsize=7)
        right.legend(fontsize=7, loc="best")
    right.set_xlabel("parent class (lower edge, particles)")
    right.set_ylabel("breakage selection rate S(u) (per second)")
    right.set_title(f"breakage: {int(breaks.sum())} in the classes")
    fig.savefig(out, dpi=110)
    plt.close(fig)


def report(pop, psd, summary):
    omega = summary.get("drum", {}).get("omega_rad_s", 0.0)
    period = 2 * math.pi / abs(omega) if omega else 0.0
    print(f"samples {pop.get('samples')}, observed {pop.get('observed_s', 0):.4g} s; events "
          + ", ".join(f"{k} {v}" for k, v in pop.get("events", {}).items()))
    for name, f in pop.get("fits", {}).items():
        rel = f["beta0_err"] / f["beta0"] if f["beta0"] > 0 else float("nan")
        print(f"fit {name}: beta0 = {f['beta0']:.4g} +- {f['beta0_err']:.3g} /s ({rel:.1%}); "
              f"deviance {f['deviance']:.2f} on {f['dof']} dof")
    print(f"best fit: {pop.get('best_fit') or 'none'}; multi-way coalescences "
          f"{pop.get('multiway_coalescences')}, events below the classes "
          f"{pop.get('events_below_classes')}")
    s_all = pop.get("selection_rate_all_per_s", 0.0)
    print(f"breakage rate, all classes: {s_all:.4g} +- "
          f"{pop.get('selection_rate_all_err_per_s', 0.0):.3g} /s"
          + (f" ({s_all * period:.3g} per granule per rotation)" if period else ""))
    edges = pop.get("class_edges", [])
    for k, (b, x) in enumerate(zip(pop.get("breakages", []), pop.get("breakage_exposure_s", []))):
        if x > 0:
            print(f"  class {edges[k]:g}: {b} breakages over {x:.4g} granule-s: "
                  f"S = {pop['selection_rate_per_s'][k]:.4g} +- "
                  f"{pop['selection_rate_err_per_s'][k]:.3g} /s")
    last = psd[-1]
    print(f"at the end (N_r = {float(last['N_r']):.4g}): {last['granules']} granules, largest "
          f"{last['largest']}, {last['free_wet']} wet particles in no granule; d10/d50/d90 = "
          f"{float(last['d10_m']) * MICRO:.1f} / {float(last['d50_m']) * MICRO:.1f} / "
          f"{float(last['d90_m']) * MICRO:.1f} um")


def sampling_report(outdir, psd):
    """Whether the sample interval hides coalescences and breakages behind each other.

    Two checks from events.csv: the share of the granules in a coalescence or breakage per
    interval (the validation, docs/population.md, samples at most 1 % changing), and how soon
    the parts of a breakage merge again (a breakage undone within one interval, or a merger
    broken within one, is invisible at that interval: the share undone after one interval is
    what doubling the interval would hide)."""
    path = os.path.join(outdir, "events.csv")
    if not os.path.exists(path):
        return
    rows = read_csv(path)
    steps = [int(float(r["step"])) for r in psd]
    index = {s: k for k, s in enumerate(steps)}
    granules = {int(float(r["step"])): float(r["granules"]) for r in psd}
    events = {}
    for r in rows:
        key = (int(float(r["step"])), int(float(r["event"])))
        e = events.setdefault(key, {"kind": int(float(r["kind"])),
                                    "granule": int(float(r["granule"])), "parts": []})
        if int(float(r["part_granule"])) >= 0:
            e["parts"].append(int(float(r["part_granule"])))
    structural = {}
    for (step, _), e in events.items():
        if e["kind"] in (1, 2):
            structural[step] = structural.get(step, 0) + 1
    shares = []
    for k in range(1, len(steps)):
        before = granules[steps[k - 1]]
        if before > 0:
            shares.append(structural.get(steps[k], 0) / before)
    if shares:
        shares = np.array(shares)
        print(f"sampling: {len(shares)} intervals with granules; coalescences + breakages per "
              f"granule and interval: mean {shares.mean():.3%}, max {shares.max():.3%}; "
              f"intervals above 1 %: {np.mean(shares > 0.01):.1%}")
    breakages = [(step, set(e["parts"]), e["granule"]) for (step, _), e in sorted(events.items())
                 if e["kind"] == 2]
    mergers = [(step, set(e["parts"]), e["granule"]) for (step, _), e in sorted(events.items())
               if e["kind"] == 1]
    gaps = []
    for step, parts, _ in breakages:
        later = [index[m] - index[step] for m, merged, _ in mergers
                 if m > step and len(parts & merged) >= 2]
        gaps.append(min(later) if later else None)
    undone = [g for g in gaps if g is not None]
    if breakages:
        within = {n: sum(1 for g in undone if g <= n) / len(breakages) for n in (1, 2, 5, 20)}
        print(f"breakages whose parts merge again: {len(undone)} of {len(breakages)}; within "
              + ", ".join(f"{n} interval(s) {v:.1%}" for n, v in within.items()))
    # A merger whose result breaks again (the breakage's parent is the merger's result).
    broken_again = 0
    soon = 0
    for m, merged, result in mergers:
        for step, _, parent in breakages:
            if step > m and parent == result:
                broken_again += 1
                soon += index[step] - index[m] <= 1
                break
    if mergers:
        print(f"coalescences: {len(mergers)}; broken again later {broken_again}, of them within "
              f"one interval {soon}")


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("outdir", help="a run folder of granulation.mode = \"population\"")
    ap.add_argument("-o", "--output", help="folder for the pictures (default: OUTDIR)")
    args = ap.parse_args()
    psd = read_csv(os.path.join(args.outdir, "granule_psd.csv"))
    if not psd:
        fail(f"'{os.path.join(args.outdir, 'granule_psd.csv')}' has no samples")
    series_path = os.path.join(args.outdir, "timeseries.csv")
    series = read_csv(series_path) if os.path.exists(series_path) else []
    summary = read_summary(args.outdir)
    pop = read_population(args.outdir)
    out = args.output or args.outdir
    os.makedirs(out, exist_ok=True)
    plot_psd(psd, summary, os.path.join(out, "psd.png"))
    plot_d50(psd, series, summary, os.path.join(out, "d50.png"))
    plot_kernel(pop, os.path.join(out, "kernel.png"))
    report(pop, psd, summary)
    sampling_report(args.outdir, psd)
    for name in ("psd.png", "d50.png", "kernel.png"):
        print(os.path.join(out, name))


if __name__ == "__main__":
    main()
