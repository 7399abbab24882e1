#!/usr/bin/env python3
# Plots a granudrum run folder: cross-sections, granule growth and volume, flow, velocity profile.
"""Plot a granudrum run.

  plot_drum.py OUTDIR [--snapshot FILE] [-o PNG]   drum cross-section -> OUTDIR/cross_section.png
  plot_drum.py OUTDIR --timeseries [-o PNG]        timeseries.csv panels -> OUTDIR/timeseries.png
  plot_drum.py OUTDIR --all [--snapshot FILE] [--compare OTHER ...]
                                                   every picture that applies to the run (below)
  plot_drum.py OUTDIR --compare OTHER [...] [-o PNG]
                                                   runs overlaid -> OUTDIR/compare.png

--all writes into OUTDIR: cross_section.png, flow.png, velocity_profile.png and timeseries.png
for any run, and for runs with a seed granule (granulation.mode "seed") also granule.png,
growth.png and volume.png (with --compare also compare.png). It goes on after a picture fails and exits 1 if any failed.
docs/outputs.md describes the files read and every picture.

The cross-sections read OUTDIR/summary.json ("drum": diameter_m, n_facets, omega_rad_s,
angle_rad; "snapshots": N_r and the drum angle of each frame) and the latest
OUTDIR/snapshots/frame_*.csv (columns id,x,y,z,radius,vx,vy,vz,speed,wet,label). Particles are
projected along the drum axis (z) as discs of their true radius. Needs matplotlib and numpy
(Debian: python3-matplotlib, python3-numpy).
"""

import argparse
import csv
import json
import math
import os
import re
import sys

from plot_env import require_matplotlib  # noqa: E402 (tools/ is on sys.path: this script's folder)

require_matplotlib("plot_drum.py")

import numpy as np  # noqa: E402
import matplotlib  # noqa: E402,F401
import matplotlib.pyplot as plt
from matplotlib.collections import EllipseCollection
from matplotlib.colors import Normalize
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon

WET_EDGE = "#ff00ff"  # magenta outline: wet particles
GRANULE_FILL = "#ff7f0e"  # orange fill: members of the granule
DRUM_EDGE = "0.15"
# granule.png: three classes that stay apart in colour and in lightness.
CLASS_GRANULE = "#d62728"  # red
CLASS_FREE_WET = "#1f77b4"  # blue
CLASS_DRY = "#d4d4d4"  # light grey
# Series colours of the line plots.
C_DATA = "#1f77b4"
C_FIT = "#d62728"
C_PLUS = "#2ca02c"
C_MINUS = "#9467bd"
C_SPEED = "#ff7f0e"
# Viridis without its yellow end, so that no speed looks like the orange of the granule.
SPEED_CMAP = matplotlib.colors.ListedColormap(
    matplotlib.colormaps["viridis"](np.linspace(0.0, 0.85, 256)), name="viridis_to_green")
MICRO = 1e6  # m -> um
MILLI = 1e3  # m/s -> mm/s


class PlotError(Exception):
    """A problem with the input files, reported as one line without a traceback."""


# ---------------------------------------------------------------------------------------------
# Reading a run folder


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


def finite_number(value):
    """float(value) when it is a finite number, else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


class Run:
    """One output folder; its files are read when first needed."""

    def __init__(self, outdir):
        self.outdir = outdir
        self._summary = None
        self._series = None
        self._profile = None

    @property
    def name(self):
        return os.path.basename(os.path.normpath(os.path.abspath(self.outdir)))

    def path(self, *parts):
        return os.path.join(self.outdir, *parts)

    @property
    def summary(self):
        if self._summary is None:
            self._summary = read_json(self.path("summary.json"))
        return self._summary

    @property
    def series(self):
        """timeseries.csv as dict column -> array; at least one row."""
        if self._series is None:
            path = self.path("timeseries.csv")
            _, self._series = read_csv(path, required=("N_r",))
            if self._series["N_r"].size == 0:
                raise PlotError(f"'{path}' has no rows yet")
        return self._series

    def column(self, name):
        if name not in self.series:
            raise PlotError(f"'{self.path('timeseries.csv')}' lacks the column {name}")
        return self.series[name]

    @property
    def profile(self):
        if self._profile is None:
            path = self.path("velocity_profile.csv")
            _, self._profile = read_csv(
                path, required=("distance_from_axis_m", "v_along_surface_m_s", "speed_m_s"))
        return self._profile  # may have no rows: no sample in the run's second half

    @property
    def granulation(self):
        enabled = get(self.summary, "granulation_enabled")
        if enabled is None:
            enabled = get(self.summary, "config", "granulation", "enabled")
        return bool(enabled)

    @property
    def seed_granule(self):
        """Whether the run follows the study's seed granule (granulation.mode "seed", the only
        mode before "population" existed): the granule pictures describe it alone."""
        mode = get(self.summary, "config", "granulation", "mode")
        return self.granulation and mode in (None, "seed")

    def granulation_number(self, key, default=None):
        value = finite_number(get(self.summary, "config", "granulation", key))
        if value is None:
            if default is not None:
                return default
            raise PlotError(f"'{self.path('summary.json')}' lacks config.granulation.{key}")
        return value

    @property
    def wet_after(self):
        return self.granulation_number("wet_after_rotations", 0.0)

    @property
    def fit(self):
        """The kinetic fit (summary "fit", else fit.json), or None when the run has none."""
        fit = get(self.summary, "fit")
        if not isinstance(fit, dict) and os.path.isfile(self.path("fit.json")):
            fit = read_json(self.path("fit.json"))
        return fit if isinstance(fit, dict) else None

    def drum(self):
        drum = get(self.summary, "drum")
        if not isinstance(drum, dict) or "diameter_m" not in drum or "n_facets" not in drum:
            raise PlotError(f"'{self.path('summary.json')}' lacks drum.diameter_m or drum.n_facets")
        return drum

    def snapshot_entry(self, snapshot_path):
        """The summary's "snapshots" entry of a frame file, or None."""
        name = os.path.basename(snapshot_path)
        for entry in get(self.summary, "snapshots") or []:
            if isinstance(entry, dict) and os.path.basename(str(entry.get("file", ""))) == name:
                return entry
        return None


def snapshot_rotations(summary, snapshot_path, entry=None):
    """N_r of a snapshot: from summary "snapshots" entries when present, else frame index times
    config.run.snapshot_every_rotations; None when neither is known."""
    if entry is not None and finite_number(entry.get("N_r")) is not None:
        return float(entry["N_r"])
    k = frame_index(snapshot_path)
    every = get(summary, "config", "run", "snapshot_every_rotations")
    if k is None or not every:
        return None
    n_r = k * float(every)
    total = get(summary, "rotations")
    return min(n_r, float(total)) if total is not None else n_r


def drum_angle(summary, n_r, entry=None):
    """Drum angle (rad) of a frame: the summary's "snapshots" entry when it gives one. Else
    drum.angle_rad (the angle at the end of the run, after summary "rotations") turned back by
    the rotations between, in the sense of drum.omega_rad_s. 0 when angle_rad is absent."""
    if entry is not None and finite_number(entry.get("angle_rad")) is not None:
        return float(entry["angle_rad"])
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


def rotations_label(run_or_offset=0.0):
    offset = run_or_offset.wet_after if isinstance(run_or_offset, Run) else run_or_offset
    if offset > 0.0:
        return "$N_r$ since wetting (rotations)"
    return "$N_r$ (rotations)"


def fmt_value(value, err=None):
    """'75.7 ± 1.2' with the value given to the precision of its error."""
    if err is None or not err > 0.0:
        return f"{value:.3g}"
    digits = max(0, 1 - int(math.floor(math.log10(err)))) if err < 10 else 0
    return f"{value:.{digits}f} ± {err:.{digits}f}"


def sci(value, digits=3):
    """'9.05×10⁴' (mathtext) for numbers outside [0.01, 1e4), else '%.3g'."""
    if value == 0.0 or not math.isfinite(value) or 1e-2 <= abs(value) < 1e4:
        return f"{value:.{digits}g}"
    exponent = int(math.floor(math.log10(abs(value))))
    mantissa = value / 10.0 ** exponent
    return f"{mantissa:.{digits - 1}f}$\\times10^{{{exponent}}}$"


def centre_note(ax, text):
    """A message in the middle of an axes that has no data to show."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=9,
            color="0.25", bbox=dict(boxstyle="round,pad=0.4", facecolor="white", edgecolor="0.6"),
            zorder=10)


def style(ax):
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.tick_params(labelsize=8)


# ---------------------------------------------------------------------------------------------
# Cross-sections


class Frame:
    """A snapshot with its N_r and drum angle."""

    def __init__(self, run, snapshot_path=None):
        self.run = run
        self.path = snapshot_path or latest_snapshot(run.outdir)
        summary = run.summary
        entry = run.snapshot_entry(self.path)
        self.n_r = snapshot_rotations(summary, self.path, entry)
        self.angle = drum_angle(summary, self.n_r, entry)
        _, p = read_csv(self.path, required=("x", "y", "z", "radius", "speed"))
        self.p = p
        self.n = n = len(p["x"])
        self.wet = p["wet"] > 0.5 if "wet" in p else np.zeros(n, dtype=bool)
        self.granule = p["label"] >= 0 if "label" in p else np.zeros(n, dtype=bool)

    def shown_path(self):
        outdir = os.path.abspath(self.run.outdir)
        path = os.path.abspath(self.path)
        return os.path.relpath(path, outdir) if path.startswith(outdir + os.sep) else self.path


def drum_axes(run, frame, figsize=(7.0, 6.0)):
    drum = run.drum()
    diameter = float(drum["diameter_m"])
    fig, ax = plt.subplots(figsize=figsize, dpi=150, layout="constrained")
    ax.add_patch(
        Polygon(drum_polygon(diameter, int(drum["n_facets"]), frame.angle) * MICRO, closed=True,
                fill=True, facecolor="0.97", edgecolor=DRUM_EDGE, linewidth=1.4, zorder=0)
    )
    ax.plot([0.0], [0.0], marker="+", color=DRUM_EDGE, markersize=8, zorder=5)
    half = 0.5 * diameter * MICRO * 1.04
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_aspect("equal")
    ax.set_xlabel("x (µm)")
    ax.set_ylabel("y (µm)")
    fig.text(0.01, 0.01, frame.shown_path(), fontsize=7, color="0.45")
    return fig, ax


def add_discs(ax, frame, select, face, edge, width, zorder):
    """Discs of the selected particles, back (small z) first, so the front slice is on top."""
    p = frame.p
    idx = np.flatnonzero(select)
    idx = idx[np.argsort(p["z"][idx], kind="stable")]
    d = 2.0 * p["radius"][idx] * MICRO
    pick = (lambda c: c[idx]) if np.ndim(face) == 2 else (lambda c: c)
    discs = EllipseCollection(d, d, np.zeros(idx.size), units="xy",
                              offsets=np.column_stack([p["x"][idx] * MICRO, p["y"][idx] * MICRO]),
                              offset_transform=ax.transData, facecolors=pick(face),
                              edgecolors=edge[idx] if np.ndim(edge) == 2 else edge,
                              linewidths=width[idx] if np.ndim(width) == 1 else width,
                              zorder=zorder)
    ax.add_collection(discs)


def frame_title(frame, extra=""):
    n = frame.n
    title = f"N = {n} particle{'s' if n != 1 else ''}"
    if frame.n_r is not None:
        title += f",  $N_r$ = {frame.n_r:.3g}"
    return title + extra


def plot_cross_section(outdir, snapshot_path, png_path, run=None):
    run = run or Run(outdir)
    frame = Frame(run, snapshot_path)
    p, n, wet, granule = frame.p, frame.n, frame.wet, frame.granule
    speed = p["speed"]
    finite = speed[np.isfinite(speed)]
    vmax = float(np.percentile(finite, 99.5)) if finite.size else 1.0
    norm = Normalize(vmin=0.0, vmax=vmax if vmax > 0.0 else 1.0)
    cmap = SPEED_CMAP
    face = cmap(norm(speed))
    face[granule] = matplotlib.colors.to_rgba(GRANULE_FILL)
    edge = np.tile(matplotlib.colors.to_rgba("0.2", 0.35), (n, 1))
    edge[wet] = matplotlib.colors.to_rgba(WET_EDGE)
    width = np.where(wet, 0.9, 0.25)

    fig, ax = drum_axes(run, frame)
    add_discs(ax, frame, np.ones(n, dtype=bool), face, edge, width, zorder=2)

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

    beta = finite_number(get(run.summary, "beta_deg"))
    ax.set_title(frame_title(frame, f",  run-mean β = {beta:.1f}°" if beta is not None else ""),
                 fontsize=11)
    save(fig, png_path)


def nearest_sample(run, n_r):
    """Index of the timeseries row nearest to N_r (None without a time series)."""
    try:
        rotations = run.series["N_r"]
    except PlotError:
        return None
    if n_r is None:
        return rotations.size - 1
    return int(np.argmin(np.abs(rotations - n_r)))


def plot_granule(run, snapshot_path, png_path):
    """Cross-section with the granule, the free wet and the dry particles in three colours."""
    frame = Frame(run, snapshot_path)
    wet, granule = frame.wet, frame.granule
    free_wet = wet & ~granule
    dry = ~wet & ~granule
    fig, ax = drum_axes(run, frame, figsize=(6.6, 6.4))
    # Wet particles are drawn over the dry ones (whatever their depth), the granule last.
    add_discs(ax, frame, dry, CLASS_DRY, "0.55", 0.3, zorder=2)
    add_discs(ax, frame, free_wet, CLASS_FREE_WET, "#0b3c63", 0.5, zorder=3)
    add_discs(ax, frame, granule, CLASS_GRANULE, "#5c0f0f", 0.5, zorder=4)

    def disc(colour, edge, label):
        return Line2D([], [], marker="o", linestyle="none", markerfacecolor=colour,
                      markeredgecolor=edge, markersize=9, label=label)

    handles = [disc(CLASS_GRANULE, "#5c0f0f", f"granule ({int(granule.sum())})"),
               disc(CLASS_FREE_WET, "#0b3c63", f"free wet ({int(free_wet.sum())})"),
               disc(CLASS_DRY, "0.55", f"dry ({int(dry.sum())})")]
    # The granule's centre of mass and radius of gyration from the nearest sample, when known.
    k = nearest_sample(run, frame.n_r)
    series = run.series if k is not None else {}
    if k is not None and granule.any() and all(
            c in series for c in ("granule_x_m", "granule_y_m", "granule_rg_m")):
        cx, cy = series["granule_x_m"][k] * MICRO, series["granule_y_m"][k] * MICRO
        rg = series["granule_rg_m"][k] * MICRO
        if rg > 0.0 and math.isfinite(cx + cy + rg):
            ax.add_patch(Circle((cx, cy), rg, fill=False, edgecolor="black", linestyle="--",
                                linewidth=1.0, zorder=6))
            ax.plot([cx], [cy], marker="x", color="black", markersize=7, zorder=6)
            handles.append(Line2D([], [], color="black", linestyle="--", marker="x",
                                  markersize=6, linewidth=1.0,
                                  label=f"centre, $r_g$ = {rg:.0f} µm"))
    ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.92,
              title="wet drawn over dry", title_fontsize=7)
    extra = ""
    if granule.any():
        extra = f",  $N_g$ = {int(granule.sum())}"
    elif wet.any():
        extra = ",  no granule"
    ax.set_title(frame_title(frame, extra), fontsize=11)
    save(fig, png_path)


# ---------------------------------------------------------------------------------------------
# Granulation: growth and volume


def kinetic_model(n_r, k_plus, k_minus, n_wet, n_g0):
    """(N_g, N_g+, N_g-) of the kinetic model (docs/study.md §7) at N_r rotations after wetting:
      N_g+ = {N_w (1 - k-/k+) - N_g0}(1 - exp(-k+ N_r/N_w)) + k- N_r,  N_g- = k- N_r,
      N_g = N_g0 + N_g+ - N_g-,
    written as (N_w - N_g0) E(x) + k- N_r (1 - E(x)/x), x = k+ N_r/N_w, which is the same and
    stays finite as k+ -> 0."""
    n_r = np.asarray(n_r, dtype=float)
    x = k_plus * n_r / n_wet
    e = -np.expm1(-x)
    small = np.abs(x) < 1e-3
    safe = np.where(small, 1.0, x)
    one_minus_phi = np.where(small, x * (0.5 - x * (1.0 / 6.0 - x / 24.0)), 1.0 - e / safe)
    plus = (n_wet - n_g0) * e + k_minus * n_r * one_minus_phi
    minus = k_minus * n_r
    return n_g0 + plus - minus, plus, minus


def usable_fit(fit):
    """(k+, k-, k+ err, k- err) of a converged fit, else (None, reason)."""
    if fit is None:
        return None, "no kinetic fit in summary.json or fit.json"
    message = str(fit.get("message") or "").strip()
    if fit.get("converged") is not True:
        return None, "fit not converged" + (f": {message}" if message else "")
    k_plus, k_minus = finite_number(fit.get("k_plus")), finite_number(fit.get("k_minus"))
    if k_plus is None or k_minus is None or k_plus < 0.0 or k_minus < 0.0:
        return None, "the fit gives no finite k+ and k-"
    errs = [finite_number(fit.get(k)) for k in ("k_plus_err", "k_minus_err")]
    return (k_plus, k_minus, errs[0], errs[1]), message


def granulation_series(run):
    """Samples from wetting on: (N_r since wetting, columns dict restricted to them)."""
    rotations = run.series["N_r"]
    keep = rotations >= run.wet_after - 1e-12
    if not keep.any():
        raise PlotError(f"'{run.path('timeseries.csv')}' has no sample after wetting "
                        f"(N_r >= {run.wet_after:g})")
    return rotations[keep] - run.wet_after, {name: col[keep] for name, col in run.series.items()}


def data_style(count):
    return dict(marker="o", markersize=2.6 if count < 400 else 1.5, linestyle="none", alpha=0.8)


def plot_growth(run, png_path):
    n_r, s = granulation_series(run)
    for name in ("N_g", "N_g_plus", "N_g_minus"):
        run.column(name)
    n_wet = run.granulation_number("n_wet")
    n_g0 = run.granulation_number("n_granule")
    threshold = run.granulation_number("disappear_threshold", 0.0)
    fit = run.fit
    params, message = usable_fit(fit)

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.0, 7.2), dpi=150, sharex=True,
                                      layout="constrained")
    marker = data_style(n_r.size)
    top.plot(n_r, s["N_g"], color=C_DATA, label="$N_g$ (simulation)", **marker)
    bottom.plot(n_r, s["N_g_plus"], color=C_PLUS, label="$N_g^+$ accreted (simulation)", **marker)
    bottom.plot(n_r, s["N_g_minus"], color=C_MINUS, label="$N_g^-$ eroded (simulation)", **marker)
    top.axhline(n_g0, color="0.45", linestyle=":", linewidth=1.0, label=f"$N_{{g0}}$ = {n_g0:g}")
    gone = np.flatnonzero(s["N_g"] <= threshold) if threshold > 0.0 else np.array([], dtype=int)
    if gone.size:
        top.axvline(n_r[gone[0]], color="0.3", linestyle="-.", linewidth=0.9,
                    label=f"$N_g$ ≤ {threshold:g}: disappeared (the fit stops here)")

    if params is not None:
        k_plus, k_minus, k_plus_err, k_minus_err = params
        last = n_r.max() if n_r.size else 1.0
        start = [finite_number(fit.get(k)) for k in
                 ("start_rotations", "start_size", "start_accreted", "start_eroded")]
        if None not in start:
            # The fit starts after the wetting's sample (whose counts are bookkeeping) from the
            # state there; its N_r counts from the wetting's sample, the first one kept here.
            r0 = start[0] + (n_r[0] if n_r.size else 0.0)
            grid = np.linspace(r0, max(last, r0), 400)
            size, plus, minus = kinetic_model(grid - r0, k_plus, k_minus, n_wet, start[1])
            plus, minus = plus + start[2], minus + start[3]
        else:  # a fit.json written before the fit reported its start
            grid = np.linspace(0.0, last if last > 0.0 else 1.0, 400)
            size, plus, minus = kinetic_model(grid, k_plus, k_minus, n_wet, n_g0)
        r2 = {k: finite_number(fit.get(k)) for k in ("r2_size", "r2_accreted", "r2_eroded")}

        constant = {key: np.ptp(s[col]) == 0 if s[col].size else True for key, col in
                    (("r2_size", "N_g"), ("r2_accreted", "N_g_plus"), ("r2_eroded", "N_g_minus"))}

        def r2_text(key):
            if r2[key] is None:
                return ""
            if constant[key]:  # R^2 of a constant series is 0/0: the fit reports 1 or 0
                return ", $R^2$ n/a (constant data)"
            return f", $R^2$ = {r2[key]:.3f}"

        top.plot(grid, size, color=C_FIT, linewidth=1.6, label="kinetic model" + r2_text("r2_size"))
        asymptote = finite_number(fit.get("asymptote"))
        if asymptote is None and k_plus > 0.0:
            asymptote = n_wet * (1.0 - k_minus / k_plus)
        if asymptote is not None:
            top.axhline(asymptote, color=C_FIT, linestyle="--", linewidth=1.1,
                        label=f"asymptote $N_w(1-k^-/k^+)$ = {asymptote:.1f}")
        bottom.plot(grid, plus, color=C_PLUS, linewidth=1.6,
                    label="model $N_g^+$" + r2_text("r2_accreted"))
        bottom.plot(grid, minus, color=C_MINUS, linewidth=1.6,
                    label="model $N_g^- = k^- N_r$" + r2_text("r2_eroded"))
        verdict = "survives" if k_plus > k_minus else "dies ($k^- > k^+$)"
        title = (f"$k^+$ = {fmt_value(k_plus, k_plus_err)},  "
                 f"$k^-$ = {fmt_value(k_minus, k_minus_err)} per rotation;  granule {verdict}")
    else:
        title = f"data only, no fitted curve: {message}"
    top.set_ylabel("granule size $N_g$ (particles)")
    bottom.set_ylabel("cumulative count (particles)")
    bottom.set_xlabel(rotations_label(run))
    for ax in (top, bottom):
        style(ax)
        ax.legend(fontsize=7.5, loc="best", framealpha=0.9)
    top.set_title(title, fontsize=10, wrap=True)
    fig.suptitle(f"{run.name}: granule growth ($N_w$ = {n_wet:g}, $N_{{g0}}$ = {n_g0:g})",
                 fontsize=11)
    save(fig, png_path)


def volume_unit(values_um3):
    """(scale, label) so that values_um3 / scale reads well: 10^(3k) um^3 (with the same in m^3)."""
    finite = np.abs(values_um3[np.isfinite(values_um3)])
    largest = float(finite.max()) if finite.size else 0.0
    if largest <= 0.0:
        return 1.0, "µm³"
    exponent = 3 * int(math.floor(math.log10(largest) / 3.0))
    if exponent == 0:
        return 1.0, "µm³"
    return 10.0 ** exponent, f"$10^{{{exponent}}}$ µm³ = $10^{{{exponent - 18}}}$ m³"


def mean_particle_volume_um3(run):
    """Mean particle volume (um^3) of the latest snapshot, or None."""
    try:
        _, p = read_csv(latest_snapshot(run.outdir), required=("radius",))
    except PlotError:
        return None
    if p["radius"].size == 0:
        return None
    return float(np.mean(4.0 / 3.0 * math.pi * (p["radius"] * MICRO) ** 3))


def plot_volume(run, png_path):
    n_r, s = granulation_series(run)
    run.column("N_g")
    run.column("granule_volume_m3")
    size = s["N_g"]
    volume_um3 = s["granule_volume_m3"] * MICRO ** 3
    alive = size > 0
    if not alive.any():
        fig, ax = plt.subplots(figsize=(6.6, 4.8), dpi=150, layout="constrained")
        centre_note(ax, "the granule is empty in every sample after wetting: no volume to plot")
        ax.set_xlabel("granule size $N_g$ (particles)")
        ax.set_ylabel("ΔV, change of the granule's particle volume")
        ax.set_title(f"{run.name}: granule volume against size", fontsize=9.5)
        ax.set_xticks([])
        ax.set_yticks([])
        save(fig, png_path)
        return
    delta = volume_um3 - volume_um3[np.flatnonzero(alive)[0]]
    size0 = size[np.flatnonzero(alive)[0]]
    scale, unit = volume_unit(delta)

    fig, ax = plt.subplots(figsize=(6.6, 4.8), dpi=150, layout="constrained")
    ax.plot(size, delta / scale, color="0.75", linewidth=0.7, zorder=1)
    points = ax.scatter(size, delta / scale, c=n_r, cmap="viridis", s=12, zorder=3,
                        edgecolors="none", label="simulation (colour: rotations)")
    bar = fig.colorbar(points, ax=ax, pad=0.02)
    bar.set_label(rotations_label(run))
    span = np.array([size.min(), size.max()], dtype=float)
    mean_v = mean_particle_volume_um3(run)
    if mean_v is not None:
        ax.plot(span, (span - size0) * mean_v / scale, color="0.2", linestyle="--", linewidth=1.0,
                zorder=2,
                label=f"($N_g$ − {size0:g}) × mean particle volume ({sci(mean_v)} µm³)")
    if np.unique(size).size >= 2:
        slope, intercept = np.polyfit(size, delta, 1)
        ax.plot(span, (slope * span + intercept) / scale, color=C_FIT, linewidth=1.2, zorder=2,
                label=f"least squares: slope {sci(slope)} µm³ per particle")
    ax.set_xlabel("granule size $N_g$ (particles)")
    ax.set_ylabel(f"ΔV, change of the granule's particle volume ({unit})")
    style(ax)
    ax.legend(fontsize=7.5, loc="upper left", framealpha=0.9)
    v0 = volume_um3[np.flatnonzero(alive)[0]]
    ax.set_title(f"{run.name}: granule volume against size\n"
                 f"ΔV counted from V = {sci(v0)} µm³ at $N_g$ = {size0:g} "
                 "(first sample after wetting)",
                 fontsize=9.5)
    save(fig, png_path)


# ---------------------------------------------------------------------------------------------
# Flow: mean speed, surface inclination and the velocity profile


def late_window(run):
    """(N_r from, N_r to) of the samples behind summary beta_deg and mean_speed_m_s."""
    total = finite_number(get(run.summary, "config", "run", "rotations")) \
        or finite_number(get(run.summary, "rotations"))
    if total is None:
        return None
    return 0.5 * total, total


def flow_axes(run, speed_ax, beta_ax, colour=C_DATA, label=None, means=True):
    n_r = run.series["N_r"]
    speed = run.column("mean_speed_m_s") * MILLI
    beta = run.column("beta_deg")
    kwargs = dict(color=colour, linewidth=1.1, label=label)
    speed_ax.plot(n_r, speed, **kwargs)
    beta_ax.plot(n_r, beta, **kwargs)
    if means:
        window = late_window(run)
        mean_speed = finite_number(get(run.summary, "mean_speed_m_s"))
        mean_beta = finite_number(get(run.summary, "beta_deg"))
        if window is not None and mean_speed is not None:
            speed_ax.hlines(mean_speed * MILLI, *window, colors="black", linestyles="--",
                            linewidth=1.1, zorder=4,
                            label=f"run mean {mean_speed * MILLI:.3g} mm/s "
                                  f"($N_r$ ≥ {window[0]:g})")
        if window is not None and mean_beta is not None:
            beta_ax.hlines(mean_beta, *window, colors="black", linestyles="--", linewidth=1.1,
                           zorder=4, label=f"run mean {mean_beta:.1f}° ($N_r$ ≥ {window[0]:g})")
        if run.granulation and run.wet_after > 0.0:
            for ax in (speed_ax, beta_ax):
                ax.axvline(run.wet_after, color="0.4", linestyle=":", linewidth=1.0,
                           label=f"wetting ($N_r$ = {run.wet_after:g})")


def plot_flow(run, png_path):
    fig, (speed_ax, beta_ax) = plt.subplots(2, 1, figsize=(7.0, 6.0), dpi=150, sharex=True,
                                            layout="constrained")
    flow_axes(run, speed_ax, beta_ax, label="simulation")
    speed_ax.set_ylabel("mean particle speed $v$ (mm/s)")
    beta_ax.set_ylabel("free-surface inclination β (°)")
    beta_ax.set_xlabel("$N_r$ (rotations)")
    for ax in (speed_ax, beta_ax):
        style(ax)
        ax.legend(fontsize=8, loc="best", framealpha=0.9)
    kind = "wet (granulation)" if run.granulation else "dry"
    fig.suptitle(f"{run.name}: flow of the bed, {kind} run", fontsize=11)
    save(fig, png_path)


def profile_curves(run, ax, colour=None, label=None):
    """v_t and |v| of the run's profile; returns the distances (um)."""
    prof = run.profile
    dist = prof["distance_from_axis_m"] * MICRO
    along = prof["v_along_surface_m_s"] * MILLI
    speed = prof["speed_m_s"] * MILLI
    if colour is None:
        ax.plot(dist, along, color=C_DATA, marker="o", markersize=3, linewidth=1.2,
                label="$v_t$, velocity along the surface")
        ax.plot(dist, speed, color=C_SPEED, marker="s", markersize=3, linewidth=1.2,
                label="speed $|v|$")
    else:
        ax.plot(dist, along, color=colour, marker="o", markersize=2.5, linewidth=1.2, label=label)
        ax.plot(dist, speed, color=colour, linestyle="--", linewidth=1.0)
    return dist


def profile_references(run, ax, lo_um, hi_um, label="rigid rotation $\\omega d$"):
    """Zero lines, the drum wall (d = R) and rigid rotation v_t = omega d over [lo, hi] um."""
    omega = finite_number(get(run.summary, "drum", "omega_rad_s"))
    diameter = finite_number(get(run.summary, "drum", "diameter_m"))
    if omega is not None:
        reach = np.array([min(lo_um, 0.0), hi_um])
        ax.plot(reach, omega * reach / MICRO * MILLI, color="0.45", linestyle=":", linewidth=1.1,
                label=label)
    if diameter is not None:
        ax.axvline(0.5 * diameter * MICRO, color=DRUM_EDGE, linewidth=1.4, label="drum wall")
    ax.axhline(0.0, color="0.3", linewidth=0.6)
    ax.axvline(0.0, color="0.6", linewidth=0.6)


def plot_velocity_profile(run, png_path):
    prof = run.profile
    fig, (ax, count_ax) = plt.subplots(2, 1, figsize=(7.0, 6.0), dpi=150, sharex=True,
                                       height_ratios=(3.2, 1.0), layout="constrained")
    dist = profile_curves(run, ax)
    if dist.size:
        profile_references(run, ax, dist.min(), dist.max())
    else:
        diameter = finite_number(get(run.summary, "drum", "diameter_m")) or 0.0
        profile_references(run, ax, -0.5 * diameter * MICRO, 0.5 * diameter * MICRO)
        centre_note(ax, "no profile: velocity_profile.csv has no rows\n"
                        "(no sample in the second half of the run)")
    ax.set_ylabel("velocity (mm/s)")
    style(ax)
    ax.legend(fontsize=8, loc="best", framealpha=0.9)
    if "samples" in prof and dist.size:
        width = np.min(np.diff(np.sort(dist))) if dist.size > 1 else 10.0
        count_ax.bar(dist, prof["samples"], width=0.85 * width, color="0.6")
        count_ax.set_ylabel("samples", fontsize=9)
    else:
        centre_note(count_ax, "no samples")
    style(count_ax)
    count_ax.set_xlabel("distance $d$ from the drum axis, normal to the free surface "
                        "(µm; > 0 into the bed)")
    window = late_window(run)
    when = f", averaged over $N_r$ ≥ {window[0]:g}" if window else ""
    fig.suptitle(f"{run.name}: velocity profile across the bed{when}", fontsize=10.5)
    save(fig, png_path)


def run_labels(runs):
    """The folder names, or as many trailing path components as make them unique."""
    parts = [os.path.normpath(os.path.abspath(run.outdir)).split(os.sep) for run in runs]
    for depth in range(1, max(len(p) for p in parts) + 1):
        labels = [os.sep.join(p[-depth:]) for p in parts]
        if len(set(labels)) == len(labels):
            return labels
    return [f"{label} ({k + 1})" for k, label in enumerate(labels)]


def plot_compare(runs, png_path):
    for run in runs:  # fail early, with the file that is missing
        run.profile, run.series, run.summary  # noqa: B018
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fig = plt.figure(figsize=(11.0, 6.4), dpi=150, layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(1.15, 1.0))
    prof_ax = fig.add_subplot(grid[:, 0])
    speed_ax = fig.add_subplot(grid[0, 1])
    beta_ax = fig.add_subplot(grid[1, 1], sharex=speed_ax)
    labels = run_labels(runs)
    lo, hi = math.inf, -math.inf
    for k, (run, label) in enumerate(zip(runs, labels)):
        colour = colours[k % len(colours)]
        dist = profile_curves(run, prof_ax, colour=colour, label=label)
        if dist.size:
            lo, hi = min(lo, dist.min()), max(hi, dist.max())
        flow_axes(run, speed_ax, beta_ax, colour=colour, label=label, means=False)
        mean_speed = finite_number(get(run.summary, "mean_speed_m_s"))
        mean_beta = finite_number(get(run.summary, "beta_deg"))
        window = late_window(run)
        if window is not None and mean_speed is not None:
            speed_ax.hlines(mean_speed * MILLI, *window, colors=colour, linestyles="--",
                            linewidth=1.0)
        if window is not None and mean_beta is not None:
            beta_ax.hlines(mean_beta, *window, colors=colour, linestyles="--", linewidth=1.0)
    omegas = {round(finite_number(get(r.summary, "drum", "omega_rad_s")) or 0.0, 6) for r in runs}
    rigid = "rigid rotation $\\omega d$" + ("" if len(omegas) == 1 else f" ({labels[0]})")
    if hi >= lo:
        profile_references(runs[0], prof_ax, lo, hi, label=rigid)
    # Colour names the run (legend of the flow panels); line style names the quantity.
    run_handles, _ = prof_ax.get_legend_handles_labels()
    styles = [Line2D([], [], color="0.2", marker="o", markersize=2.5, linewidth=1.2,
                     label="$v_t$, along the surface"),
              Line2D([], [], color="0.2", linestyle="--", linewidth=1.0, label="speed $|v|$")]
    prof_ax.legend(handles=run_handles + styles, fontsize=7.5, loc="best", framealpha=0.9)
    prof_ax.set_xlabel("distance $d$ from the axis, normal to the surface (µm; > 0 into the bed)")
    prof_ax.set_ylabel("velocity (mm/s)")
    prof_ax.set_title("velocity profile ($v_t$ solid, $|v|$ dashed)", fontsize=9.5)
    speed_ax.set_ylabel("mean speed $v$ (mm/s)")
    beta_ax.set_ylabel("inclination β (°)")
    beta_ax.set_xlabel("$N_r$ (rotations)")
    speed_ax.set_title("flow (dashed: run means)", fontsize=9.5)
    plt.setp(speed_ax.get_xticklabels(), visible=False)
    for ax in (prof_ax, speed_ax, beta_ax):
        style(ax)
    speed_ax.legend(fontsize=7.5, loc="best", framealpha=0.9)
    fig.suptitle("comparison: " + ", ".join(labels), fontsize=11)
    save(fig, png_path)


# ---------------------------------------------------------------------------------------------
# All time series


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


# ---------------------------------------------------------------------------------------------


def plot_all(run, snapshot_path, compare):
    """Every picture that applies; returns the list of one-line errors."""
    out = run.path
    jobs = [
        ("cross_section.png", lambda: plot_cross_section(run.outdir, snapshot_path,
                                                         out("cross_section.png"), run)),
        ("flow.png", lambda: plot_flow(run, out("flow.png"))),
        ("velocity_profile.png", lambda: plot_velocity_profile(run, out("velocity_profile.png"))),
        ("timeseries.png", lambda: plot_timeseries(run.outdir, out("timeseries.png"))),
    ]
    errors = []
    run.summary  # noqa: B018  (every picture but timeseries.png needs it: one error, not six)
    if run.seed_granule:
        jobs += [
            ("granule.png", lambda: plot_granule(run, snapshot_path, out("granule.png"))),
            ("growth.png", lambda: plot_growth(run, out("growth.png"))),
            ("volume.png", lambda: plot_volume(run, out("volume.png"))),
        ]
    if compare:
        jobs.append(("compare.png",
                     lambda: plot_compare([run] + [Run(d) for d in compare], out("compare.png"))))
    for name, job in jobs:
        try:
            job()
        except PlotError as e:
            errors.append(f"{name}: {e}")
        except Exception as e:  # a bug or odd data: one line, and the other pictures still come
            errors.append(f"{name}: {type(e).__name__}: {e}")
    return errors


def main(argv=None):
    parser = argparse.ArgumentParser(
        description="Plot a granudrum run folder: drum cross-section, time series or every picture "
                    "(--all); see docs/outputs.md.")
    parser.add_argument("outdir", help="the run's output folder")
    parser.add_argument("--snapshot", metavar="FILE",
                        help="snapshot CSV to draw (default: the latest OUTDIR/snapshots/frame_*.csv)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--timeseries", action="store_true",
                      help="plot OUTDIR/timeseries.csv against N_r instead of the cross-section")
    mode.add_argument("--all", action="store_true",
                      help="write every picture that applies to the run into OUTDIR")
    parser.add_argument("--compare", nargs="+", metavar="OTHER_OUTDIR",
                        help="overlay the velocity profiles and flow curves of these runs on "
                             "OUTDIR's -> OUTDIR/compare.png")
    parser.add_argument("-o", "--output", metavar="PNG",
                        help="output file (default OUTDIR/cross_section.png, timeseries.png or "
                             "compare.png); not with --all")
    args = parser.parse_args(argv)

    def fail(message):
        parser.exit(1, f"plot_drum.py: error: {message}\n")

    for folder in [args.outdir] + (args.compare or []):
        if not os.path.isdir(folder):
            fail(f"'{folder}' is not a folder")
    if args.all and args.output:
        fail("-o/--output cannot be used with --all (it writes several files into OUTDIR)")
    if args.timeseries and args.compare:
        fail("--compare cannot be used with --timeseries")
    run = Run(args.outdir)
    try:
        if args.all:
            errors = plot_all(run, args.snapshot, args.compare)
            for message in errors:
                print(f"plot_drum.py: error: {message}", file=sys.stderr)
            return 1 if errors else 0
        if args.compare:
            plot_compare([run] + [Run(d) for d in args.compare],
                         args.output or run.path("compare.png"))
        elif args.timeseries:
            plot_timeseries(args.outdir, args.output or run.path("timeseries.png"))
        else:
            plot_cross_section(args.outdir, args.snapshot,
                               args.output or run.path("cross_section.png"), run)
    except PlotError as e:
        fail(str(e))
    return 0


if __name__ == "__main__":
    sys.exit(main())
