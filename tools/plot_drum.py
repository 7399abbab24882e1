#!/usr/bin/env python3
# Plots a granudrum run folder: the drum cross-section of a snapshot (default) or the time series.
"""Plot a granudrum run.

  plot_drum.py OUTDIR [--snapshot FILE] [-o PNG]   drum cross-section -> OUTDIR/cross_section.png
  plot_drum.py OUTDIR --timeseries [-o PNG]        timeseries.csv panels -> OUTDIR/timeseries.png

The cross-section reads OUTDIR/summary.json ("drum": diameter_m, n_facets and, if present,
angle_rad) and the latest OUTDIR/snapshots/frame_*.csv (columns id,x,y,z,radius,vx,vy,vz,speed,
wet,label as written by granudrum's write_snapshot_csv). Particles are projected along the drum
axis (z) as discs of their true radius, drawn back to front (the largest z, nearest the viewer,
on top) and coloured by speed; wet particles are outlined and granule members (label >= 0) are
filled in their own colour. Needs matplotlib and numpy (Debian: python3-matplotlib,
python3-numpy).
"""

import argparse
import csv
import json
import math
import os
import re
import sys

_DEBIAN_PYTHON = "/usr/bin/python3"
_REEXEC_FLAG = "GRANUDRUM_PLOT_REEXEC"

try:
    import numpy as np
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D
    from matplotlib.patches import Polygon
except ImportError as missing:
    # A python3 first on PATH (pyenv, a venv) may lack Debian's packages: retry with Debian's.
    if (
        os.environ.get(_REEXEC_FLAG) is None
        and os.path.realpath(sys.executable) != os.path.realpath(_DEBIAN_PYTHON)
        and os.access(_DEBIAN_PYTHON, os.X_OK)
    ):
        os.environ[_REEXEC_FLAG] = "1"
        os.execv(_DEBIAN_PYTHON, [_DEBIAN_PYTHON] + sys.argv)
    sys.exit(
        f"plot_drum.py: error: {missing}; install matplotlib and numpy "
        "(Debian: apt-get install python3-matplotlib python3-numpy)"
    )

WET_EDGE = "#ff00ff"  # magenta outline: wet particles
GRANULE_FILL = "#ff7f0e"  # orange fill: members of the granule
DRUM_EDGE = "0.15"
# Viridis without its yellow end, so that no speed looks like the orange of the granule.
SPEED_CMAP = matplotlib.colors.ListedColormap(
    matplotlib.colormaps["viridis"](np.linspace(0.0, 0.85, 256)), name="viridis_to_green")
MICRO = 1e6  # m -> um


class PlotError(Exception):
    """A problem with the input files, reported as one line without a traceback."""


def read_json(path):
    if not os.path.isfile(path):
        raise PlotError(f"'{path}' not found (is this a granudrum output folder?)")
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        raise PlotError(f"cannot read '{path}': {e}") from None


def read_csv(path, required=()):
    """Returns (header, dict column -> numpy array) of a numeric CSV file with a header line."""
    if not os.path.isfile(path):
        raise PlotError(f"'{path}' not found")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = [name.strip() for name in next(reader, [])]
            rows = []
            for line_number, fields in enumerate(reader, start=2):
                if not fields or all(not field.strip() for field in fields):
                    continue
                if len(fields) != len(header):
                    raise PlotError(
                        f"'{path}' line {line_number}: {len(fields)} fields, "
                        f"but the header has {len(header)} columns"
                    )
                try:
                    rows.append([float(field) for field in fields])
                except ValueError as e:
                    raise PlotError(f"'{path}' line {line_number}: {e}") from None
    except OSError as e:
        raise PlotError(f"cannot read '{path}': {e}") from None
    if not header:
        raise PlotError(f"'{path}' is empty: expected a header line")
    missing = [name for name in required if name not in header]
    if missing:
        raise PlotError(f"'{path}' lacks the column(s) {', '.join(missing)}")
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    return header, {name: data[:, k] for k, name in enumerate(header)}


def frame_index(path):
    match = re.search(r"frame_(\d+)\.csv$", os.path.basename(path))
    return int(match.group(1)) if match else None


def latest_snapshot(outdir):
    folder = os.path.join(outdir, "snapshots")
    if not os.path.isdir(folder):
        raise PlotError(f"'{folder}' not found: the run wrote no snapshot (or pass --snapshot FILE)")
    frames = [name for name in os.listdir(folder) if frame_index(name) is not None]
    if not frames:
        raise PlotError(f"no snapshots/frame_*.csv in '{outdir}' (or pass --snapshot FILE)")
    return os.path.join(folder, max(frames, key=frame_index))


def get(mapping, *keys):
    """mapping[k0][k1]... or None when any level is missing."""
    for key in keys:
        if not isinstance(mapping, dict) or key not in mapping:
            return None
        mapping = mapping[key]
    return mapping


def snapshot_rotations(summary, snapshot_path):
    """N_r of a snapshot: from summary "snapshots" entries when present, else frame index times
    config.run.snapshot_every_rotations; None when neither is known."""
    name = os.path.basename(snapshot_path)
    for entry in get(summary, "snapshots") or []:
        if isinstance(entry, dict) and os.path.basename(str(entry.get("file", ""))) == name:
            if entry.get("N_r") is not None:
                return float(entry["N_r"])
    k = frame_index(snapshot_path)
    every = get(summary, "config", "run", "snapshot_every_rotations")
    if k is None or not every:
        return None
    n_r = k * float(every)
    total = get(summary, "rotations")
    return min(n_r, float(total)) if total is not None else n_r


def drum_angle(summary, n_r):
    """Drum angle (rad) at N_r rotations. summary.json's drum.angle_rad is the angle at the end of
    the run (after summary "rotations"); an earlier frame is turned back by the rotations between,
    in the sense of drum.omega_rad_s (N_r counts |omega| t / 2 pi). 0 when angle_rad is absent."""
    angle = get(summary, "drum", "angle_rad")
    if angle is None:
        return 0.0
    total, omega = get(summary, "rotations"), get(summary, "drum", "omega_rad_s")
    if n_r is None or total is None or not omega:
        return float(angle)
    return float(angle) - math.copysign(2.0 * math.pi, float(omega)) * (float(total) - n_r)


def drum_polygon(diameter_m, n_facets, angle_rad):
    """Vertices of the drum's cross-section: n_facets points on the circle of diameter d_c at
    angles 2 pi k / n + angle (as make_drum_mesh builds it, turned by the drum's angle)."""
    k = np.arange(n_facets)
    phi = 2.0 * math.pi * k / n_facets + angle_rad
    return 0.5 * diameter_m * np.column_stack([np.cos(phi), np.sin(phi)])


def plot_cross_section(outdir, snapshot_path, png_path):
    summary = read_json(os.path.join(outdir, "summary.json"))
    drum = get(summary, "drum")
    if not isinstance(drum, dict) or "diameter_m" not in drum or "n_facets" not in drum:
        raise PlotError(f"'{os.path.join(outdir, 'summary.json')}' lacks drum.diameter_m or drum.n_facets")
    diameter = float(drum["diameter_m"])
    n_facets = int(drum["n_facets"])
    snapshot_path = snapshot_path or latest_snapshot(outdir)
    n_r = snapshot_rotations(summary, snapshot_path)
    angle = drum_angle(summary, n_r)
    _, p = read_csv(snapshot_path, required=("x", "y", "z", "radius", "speed"))
    n = len(p["x"])
    wet = p["wet"] > 0.5 if "wet" in p else np.zeros(n, dtype=bool)
    granule = p["label"] >= 0 if "label" in p else np.zeros(n, dtype=bool)

    order = np.argsort(p["z"], kind="stable")  # back (small z) first, front slice on top
    x, y = p["x"][order] * MICRO, p["y"][order] * MICRO
    d = 2.0 * p["radius"][order] * MICRO
    speed = p["speed"][order]
    wet, granule = wet[order], granule[order]

    finite = speed[np.isfinite(speed)]
    vmax = float(np.percentile(finite, 99.5)) if finite.size else 1.0
    norm = Normalize(vmin=0.0, vmax=vmax if vmax > 0.0 else 1.0)
    cmap = SPEED_CMAP
    face = cmap(norm(speed))
    face[granule] = matplotlib.colors.to_rgba(GRANULE_FILL)
    edge = np.tile(matplotlib.colors.to_rgba("0.2", 0.35), (n, 1))
    edge[wet] = matplotlib.colors.to_rgba(WET_EDGE)
    width = np.where(wet, 0.9, 0.25)

    fig, ax = plt.subplots(figsize=(7.0, 6.0), dpi=150, layout="constrained")
    ax.add_patch(
        Polygon(drum_polygon(diameter, n_facets, angle) * MICRO, closed=True, fill=True,
                facecolor="0.97", edgecolor=DRUM_EDGE, linewidth=1.4, zorder=0)
    )
    discs = EllipseCollection(d, d, np.zeros(n), units="xy", offsets=np.column_stack([x, y]),
                              offset_transform=ax.transData, facecolors=face, edgecolors=edge,
                              linewidths=width, zorder=2)
    ax.add_collection(discs)
    ax.plot([0.0], [0.0], marker="+", color=DRUM_EDGE, markersize=8, zorder=3)

    half = 0.5 * diameter * MICRO * 1.04
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_aspect("equal")
    ax.set_xlabel("x (µm)")
    ax.set_ylabel("y (µm)")

    mappable = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    bar = fig.colorbar(mappable, ax=ax, fraction=0.046, pad=0.03,
                       extend="max" if finite.size and finite.max() > norm.vmax else "neither")
    bar.set_label("speed (m/s)")

    handles = []
    if wet.any():
        handles.append(Line2D([], [], marker="o", linestyle="none", markerfacecolor="none",
                              markeredgecolor=WET_EDGE, markeredgewidth=1.5, markersize=8,
                              label=f"wet ({int(wet.sum())})"))
    if granule.any():
        handles.append(Line2D([], [], marker="o", linestyle="none", markerfacecolor=GRANULE_FILL,
                              markeredgecolor=WET_EDGE, markeredgewidth=1.0, markersize=8,
                              label=f"granule ({int(granule.sum())})"))
    if handles:
        ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.9)

    title = f"N = {n} particle{'s' if n != 1 else ''}"
    if n_r is not None:
        title += f",  $N_r$ = {n_r:.3g}"
    beta = get(summary, "beta_deg")
    if beta is not None:
        title += f",  run-mean β = {float(beta):.1f}°"
    ax.set_title(title, fontsize=11)
    fig.text(0.01, 0.01, os.path.relpath(snapshot_path, outdir) if snapshot_path.startswith(outdir)
             else snapshot_path, fontsize=7, color="0.45")
    save(fig, png_path)


_UNITS = [
    ("_m_s2", "m/s²"), ("_m_s", "m/s"), ("_rad_s", "rad/s"), ("_deg", "°"), ("_J", "J"),
    ("_m3", "m³"), ("_m", "m"), ("_s", "s"), ("_N", "N"), ("_kg", "kg"),
]


def column_label(name):
    """'mean_speed_m_s' -> 'mean speed (m/s)'."""
    for suffix, unit in _UNITS:
        if name.endswith(suffix) and len(name) > len(suffix):
            return f"{name[: -len(suffix)].replace('_', ' ')} ({unit})"
    return name.replace("_", " ")


def pretty(text):
    """Greek letters and subscripts for the names the runs use (beta, N_g, ...)."""
    text = re.sub(r"\bbeta\b", "β", text)
    return re.sub(r"\bN ([a-z]+[+-]?)(?![A-Za-z])", r"$N_{\1}$", text)


def plot_timeseries(outdir, png_path):
    path = os.path.join(outdir, "timeseries.csv")
    header, series = read_csv(path, required=("N_r",))
    n_r = series["N_r"]
    if n_r.size == 0:
        raise PlotError(f"'{path}' has no rows yet")
    # The time axes themselves (step count, time) are not worth a panel.
    columns = [name for name in header if name not in ("N_r", "step", "t_s")]
    if not columns:
        raise PlotError(f"'{path}' has no column to plot besides N_r")
    ncols = min(3, len(columns))
    nrows = math.ceil(len(columns) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.4 * ncols, 2.5 * nrows), dpi=150,
                             sharex=True, squeeze=False, layout="constrained")
    for ax, name in zip(axes.flat, columns):
        ax.plot(n_r, series[name], color="#1f77b4", linewidth=1.0,
                marker="." if n_r.size < 60 else None, markersize=3)
        ax.set_title(pretty(column_label(name)), fontsize=9)
        ax.grid(True, linewidth=0.4, alpha=0.5)
        ax.tick_params(labelsize=8)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useMathText=True)
        ax.yaxis.get_offset_text().set_fontsize(7)
    for ax in axes.flat[len(columns):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("$N_r$ (rotations)", fontsize=9)
    # A hidden last-row panel leaves the one above it without an x label.
    for k in range(len(columns), nrows * ncols):
        axes.flat[k - ncols].set_xlabel("$N_r$ (rotations)", fontsize=9)
        axes.flat[k - ncols].xaxis.set_tick_params(labelbottom=True)
    fig.suptitle(f"{os.path.basename(os.path.normpath(outdir))}: time series", fontsize=10)
    save(fig, png_path)


def save(fig, png_path):
    try:
        fig.savefig(png_path, bbox_inches="tight", pad_inches=0.08)
    except OSError as e:
        raise PlotError(f"cannot write '{png_path}': {e}") from None
    finally:
        plt.close(fig)
    print(png_path)


def main(argv=None):
    parser = argparse.ArgumentParser(
        description="Plot a granudrum run folder: drum cross-section or time series.")
    parser.add_argument("outdir", help="the run's output folder")
    parser.add_argument("--snapshot", metavar="FILE",
                        help="snapshot CSV to draw (default: the latest OUTDIR/snapshots/frame_*.csv)")
    parser.add_argument("--timeseries", action="store_true",
                        help="plot OUTDIR/timeseries.csv against N_r instead of the cross-section")
    parser.add_argument("-o", "--output", metavar="PNG",
                        help="output file (default OUTDIR/cross_section.png or OUTDIR/timeseries.png)")
    args = parser.parse_args(argv)
    if not os.path.isdir(args.outdir):
        parser.exit(1, f"plot_drum.py: error: '{args.outdir}' is not a folder\n")
    try:
        if args.timeseries:
            plot_timeseries(args.outdir, args.output or os.path.join(args.outdir, "timeseries.png"))
        else:
            plot_cross_section(args.outdir, args.snapshot,
                               args.output or os.path.join(args.outdir, "cross_section.png"))
    except PlotError as e:
        parser.exit(1, f"plot_drum.py: error: {e}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
