#!/usr/bin/env python3
# Renders a granudrum drum in 3-D: its wall and its particles coloured by speed, wet state or granule.
"""Render a frame of a granudrum run in 3-D.

  render_drum_3d.py OUTDIR [--snapshot FILE] [--color auto|speed|wet|granule|all] [-o PNG]

Reads the latest OUTDIR/snapshots/frame_*.csv (or FILE), the drum from OUTDIR/summary.json
("drum") or the header of OUTDIR/bed.txt, and the frame's drum angle from summary.json
("snapshots"), and writes OUTDIR/drum_3d.png. The drum's axis is drawn horizontal and gravity
points down. --color: speed (m/s, the top 0.5 % clipped), wet (dry / wet) or granule (the seed
granule, each granule of mode "population" in its own colour, no granule); all: the three side by
side; auto (the default): speed for a dry frame, all three when the frame has wet particles.
Particles are matplotlib's 3-D markers sized by their radius, drawn back to front; the drum is its
faceted wall as a wireframe (an STL drum, drum.stl_file, as its bounding cylinder). A frame of more
than --max-particles particles shows a random subset of that many (the title says so).
matplotlib's 3-D rather than VTK's offscreen rendering: Debian's VTK renders through X only, and
this runs where no display is (CI, a cluster). Needs matplotlib and numpy (Debian:
python3-matplotlib, python3-numpy). The Python package calls render() with a live run's arrays.
"""

import argparse
import csv
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from plot_env import require_matplotlib  # noqa: E402

require_matplotlib("render_drum_3d.py")

import numpy as np  # noqa: E402
import matplotlib  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import ListedColormap, Normalize  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

DRY = "#c8c8c8"
WET = "#1f77b4"
SEED_GRANULE = "#d62728"
SPEED_CMAP = ListedColormap(matplotlib.colormaps["viridis"](np.linspace(0.0, 0.85, 256)))
COLORS = ("speed", "wet", "granule")


def _drum_frame(drum, angle):
    """The wall's wireframe: the end polygons and the edges along the axis, turned by `angle`."""
    n = int(drum.get("n_facets") or 96)
    r = 0.5 * drum["diameter_m"]
    phi = angle + 2.0 * math.pi * np.arange(n + 1) / n
    return r * np.cos(phi), r * np.sin(phi), drum["length_m"]


def _panel(ax, particles, drum, color, marker_scale):
    x, r = particles["position"], particles["radius"]
    # Plot axes: the drum axis z horizontal, x across, y (against gravity) up.
    px, py, pz = x[:, 2], x[:, 0], x[:, 1]
    sizes = (2.0 * r * marker_scale) ** 2
    legend = None
    if color == "speed":
        speed = particles["speed"]
        top = float(np.quantile(speed, 0.995)) if len(speed) else 1.0
        norm = Normalize(0.0, top if top > 0 else 1.0)
        art = ax.scatter(px, py, pz, s=sizes, c=np.minimum(speed, norm.vmax), cmap=SPEED_CMAP,
                         norm=norm, edgecolors="none", depthshade=True)
        plt.colorbar(art, ax=ax, shrink=0.6, pad=0.12, label="speed (m/s)")
    elif color == "wet":
        wet = particles["wet"].astype(bool)
        ax.scatter(px, py, pz, s=sizes, c=np.where(wet, WET, DRY), edgecolors="none",
                   depthshade=True)
        legend = [Line2D([], [], ls="", marker="o", color=WET, label=f"wet ({wet.sum()})"),
                  Line2D([], [], ls="", marker="o", color=DRY, label=f"dry ({(~wet).sum()})")]
    else:
        label = particles["label"]
        ids = np.unique(label[label > 0])
        palette = matplotlib.colormaps["tab20"](np.arange(20) % 20)
        colors = np.tile(matplotlib.colors.to_rgba(DRY), (len(label), 1))
        colors[label == 0] = matplotlib.colors.to_rgba(SEED_GRANULE)
        for k, g in enumerate(ids):
            colors[label == g] = palette[k % 20]
        in_granule = label >= 0
        ax.scatter(px, py, pz, s=sizes, c=colors, edgecolors="none", depthshade=True)
        legend = [Line2D([], [], ls="", marker="o", color=DRY,
                         label=f"no granule ({(~in_granule).sum()})")]
        if (label == 0).any():
            legend.append(Line2D([], [], ls="", marker="o", color=SEED_GRANULE,
                                 label=f"seed granule ({(label == 0).sum()})"))
        if len(ids):
            legend.append(Line2D([], [], ls="", marker="o", color=palette[0],
                                 label=f"{len(ids)} granules ({(label > 0).sum()})"))
    cx, cy, length = _drum_frame(drum, drum.get("angle_rad") or 0.0)
    for z in (0.0, length):
        ax.plot(np.full_like(cx, z), cx, cy, color="0.3", lw=0.6)
    for k in range(len(cx) - 1):
        if len(cx) <= 40 or k % max(1, (len(cx) - 1) // 24) == 0:
            ax.plot([0.0, length], [cx[k]] * 2, [cy[k]] * 2, color="0.55", lw=0.3)
    radius = 0.5 * drum["diameter_m"]
    ax.set_xlim(0.0, length)
    ax.set_ylim(-radius, radius)
    ax.set_zlim(-radius, radius)
    ax.set_box_aspect((length, 2 * radius, 2 * radius))
    ax.view_init(elev=18, azim=-58)
    ax.set_xlabel("z (mm)")
    ax.set_ylabel("x (mm)")
    ax.set_zlabel("y (mm)")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v * 1e3:.3g}"))
    ax.set_title(color)
    if legend:
        ax.legend(handles=legend, loc="upper left", fontsize=8, frameon=False)


def render(particles, drum, png, color="auto", title=None, max_particles=200000, seed=1):
    """Writes `png`: `particles` a dict of numpy arrays (position (N, 3) in m, radius, speed, wet,
    label) and `drum` one of diameter_m, length_m, n_facets, angle_rad. Returns the path."""
    n = len(particles["radius"])
    if n == 0:
        raise ValueError("the frame has no particles")
    if color == "auto":
        colors = COLORS if np.asarray(particles["wet"]).any() else ("speed",)
    elif color == "all":
        colors = COLORS
    elif color in COLORS:
        colors = (color,)
    else:
        raise ValueError(f"--color {color}: give auto, all, speed, wet or granule")
    shown = n
    if n > max_particles:
        keep = np.sort(np.random.default_rng(seed).choice(n, max_particles, replace=False))
        particles = {k: np.asarray(v)[keep] for k, v in particles.items()}
        shown = max_particles
    width = 6.4 * len(colors)
    fig = plt.figure(figsize=(width, 5.2), dpi=110)
    # The markers' size in points: the drum's diameter spans about 0.38 of a panel's width.
    marker_scale = 0.38 * 6.4 * 72.0 / (drum["diameter_m"] * max(1.0, drum["length_m"] /
                                                                   drum["diameter_m"]))
    for k, c in enumerate(colors):
        ax = fig.add_subplot(1, len(colors), k + 1, projection="3d")
        _panel(ax, particles, drum, c, marker_scale)
    heading = title or f"{n} particles"
    if shown < n:
        heading += f" ({shown} shown)"
    fig.suptitle(heading)
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    return png


def read_frame_csv(path):
    """A snapshot CSV as the arrays render() takes."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"'{path}' holds no particles")
    col = lambda name, kind=float: np.array([kind(r[name]) for r in rows])  # noqa: E731
    return {"position": np.column_stack([col("x"), col("y"), col("z")]),
            "radius": col("radius"), "speed": col("speed"), "wet": col("wet", int) != 0,
            "label": col("label", int), "id": col("id", int)}


def read_drum(outdir, snapshot):
    """The drum of a run folder and its angle at `snapshot`."""
    summary_path = os.path.join(outdir, "summary.json")
    drum, angle = None, 0.0
    if os.path.isfile(summary_path):
        with open(summary_path) as f:
            summary = json.load(f)
        drum = dict(summary["drum"])
        for s in summary.get("snapshots", []):
            if os.path.basename(s["file"]) == os.path.basename(snapshot):
                angle = s.get("angle_rad", 0.0)
    else:
        with open(os.path.join(outdir, "bed.txt")) as f:
            header = dict(line.split(None, 1) for line in (next(f) for _ in range(9))
                          if " " in line)
        drum = {"diameter_m": float(header["drum_diameter_m"]),
                "length_m": float(header["drum_length_m"]),
                "n_facets": int(header["drum_n_facets"])}
    drum["angle_rad"] = angle
    return drum


def latest_snapshot(outdir):
    folder = os.path.join(outdir, "snapshots")
    frames = sorted(f for f in os.listdir(folder) if f.startswith("frame_") and f.endswith(".csv"))
    if not frames:
        raise FileNotFoundError(f"no snapshots/frame_*.csv in '{outdir}'")
    return os.path.join(folder, frames[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("outdir")
    p.add_argument("--snapshot", help="the frame's CSV (default: the latest)")
    p.add_argument("--color", default="auto", choices=("auto", "all") + COLORS)
    p.add_argument("--max-particles", type=int, default=200000)
    p.add_argument("-o", "--output", help="PNG (default: OUTDIR/drum_3d.png)")
    a = p.parse_args(argv)
    try:
        snapshot = a.snapshot or latest_snapshot(a.outdir)
        drum = read_drum(a.outdir, snapshot)
        png = a.output or os.path.join(a.outdir, "drum_3d.png")
        frame = os.path.splitext(os.path.basename(snapshot))[0]
        particles = read_frame_csv(snapshot)
        render(particles, drum, png, a.color,
               title=f"{os.path.basename(os.path.normpath(a.outdir))} {frame}: "
                     f"{len(particles['radius'])} particles", max_particles=a.max_particles)
    except (OSError, ValueError, KeyError) as e:
        sys.exit(f"render_drum_3d.py: error: {e}")
    print(png)


if __name__ == "__main__":
    main()
