"""Readers of every file of a run folder (docs/outputs.md) and of a sweep folder (docs/sweeps.md),
into pandas DataFrames, numpy arrays or dicts. Each takes the file or the folder that holds it.
Numbers are read exactly (float_precision="round_trip"): the values are the program's bits."""

import json
import xml.etree.ElementTree as ET
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from . import _granudrum


def _file(path, name):
    path = Path(path)
    return path / name if path.is_dir() else path


def _csv(path, name):
    return pd.read_csv(_file(path, name), float_precision="round_trip")


def read_timeseries(path):
    """timeseries.csv: one row per sample (step, t_s, N_r, kinetic_energy_J, ..., clusters)."""
    return _csv(path, "timeseries.csv")


def read_velocity_profile(path):
    """velocity_profile.csv: distance_from_axis_m, v_along_surface_m_s, speed_m_s, samples."""
    return _csv(path, "velocity_profile.csv")


def read_granules(path):
    """granules.csv (mode "population"): one row per granule per sample."""
    return _csv(path, "granules.csv")


def read_events(path):
    """events.csv (mode "population"): the events between samples, one row per event part."""
    return _csv(path, "events.csv")


def read_granule_psd(path):
    """granule_psd.csv (mode "population"): the granule size distribution per sample."""
    return _csv(path, "granule_psd.csv")


def read_snapshot_csv(path):
    """snapshots/frame_NNNNNN.csv: id, x, y, z, radius, vx, vy, vz, speed, wet, label."""
    return pd.read_csv(path, float_precision="round_trip")


def read_sweep_results(path):
    """A sweep's results.csv: one row per run."""
    return _csv(path, "results.csv")


def read_sweep_points(path):
    """A sweep's points.csv: the mean and spread over the beds of each point."""
    return _csv(path, "points.csv")


def read_json(path):
    """Any JSON file of a run (diagnostic.json, a bench's results) as a dict."""
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def read_summary(path):
    """summary.json as a dict."""
    return read_json(_file(path, "summary.json"))


def read_fit(path):
    """fit.json as a dict (k_plus, k_minus, their errors, R², the start, ...)."""
    return read_json(_file(path, "fit.json"))


def read_population(path):
    """population.json (mode "population") as a dict: the kernel per class pair, its fits."""
    return read_json(_file(path, "population.json"))


def read_config(path):
    """config.toml (the resolved configuration) as a granudrum.Config, checked as a resume does."""
    return _granudrum.load_config(_file(path, "config.toml"))


def read_checkpoint(path):
    """checkpoint.bin's state as a read-only granudrum.Run (Run.open): the particles' arrays,
    pairs and bridges, granule labels, step and time; the folder is neither locked nor changed."""
    path = Path(path)
    return _granudrum.Run.open(path.parent if path.name == "checkpoint.bin" else path)


def read_wall_time(path):
    """.granudrum-wall-time: the wall-clock seconds of the run up to its last checkpoint."""
    return float(_file(path, ".granudrum-wall-time").read_text().strip())


def bed_frame(bed):
    """A bed's particles (granudrum.Bed, or a bed file's path) as a DataFrame: id, x, y, z, radius,
    mass, vx, vy, vz, wx, wy, wz; a copy (Bed.arrays() gives views)."""
    if not isinstance(bed, _granudrum.Bed):
        bed = _granudrum.read_bed(bed)
    a = bed.arrays()
    columns = {"id": a["id"]}
    for prefix, key in (("", "position"), ("v", "velocity"), ("w", "angular_velocity")):
        for k, axis in enumerate("xyz"):
            columns[prefix + axis] = a[key][:, k]
    columns["radius"] = a["radius"]
    columns["mass"] = a["mass"]
    return pd.DataFrame(columns)[["id", "x", "y", "z", "radius", "mass", "vx", "vy", "vz", "wx",
                                  "wy", "wz"]]


def read_pvd(path):
    """particles.pvd or drum.pvd: the frames' times (s) and files (absolute paths), in order."""
    path = Path(path)
    if path.is_dir():
        path = path / "particles.pvd"
    rows = [(float(d.get("timestep")), path.parent / d.get("file"))
            for d in ET.parse(path).getroot().iter("DataSet")]
    return pd.DataFrame(rows, columns=["time_s", "file"])


def read_frames(path):
    """The frames of a run: frame number, time_s, and, once summary.json is written, N_r and the
    drum's angle_rad; csv is the CSV snapshot and vtu the particles' .vtu (when written)."""
    path = Path(path)
    csvs = sorted((path / "snapshots").glob("frame_*.csv"))
    frames = pd.DataFrame({"frame": [int(c.stem[6:]) for c in csvs], "csv": csvs})
    frames["vtu"] = [c.with_suffix(".vtu") if c.with_suffix(".vtu").is_file() else None
                     for c in csvs]
    if (path / "particles.pvd").is_file():
        times = read_pvd(path / "particles.pvd")
        frames["time_s"] = times["time_s"].reindex(range(len(frames))).to_numpy()
    if (path / "summary.json").is_file():
        snaps = read_summary(path).get("snapshots", [])
        by_file = {Path(s["file"]).name: s for s in snaps}
        frames["N_r"] = [by_file.get(c.name, {}).get("N_r") for c in csvs]
        frames["angle_rad"] = [by_file.get(c.name, {}).get("angle_rad") for c in csvs]
    return frames


def read_frame(path, frame=-1):
    """One frame's particles as a DataFrame (its CSV snapshot): frame -1 is the last."""
    frames = read_frames(path)
    if frames.empty:
        raise FileNotFoundError(f"no snapshots/frame_*.csv in '{path}'")
    row = frames.iloc[frame] if frame < 0 else frames[frames["frame"] == frame].iloc[0]
    return read_snapshot_csv(row["csv"])


@dataclass
class VtuData:
    """A VTK XML UnstructuredGrid file: the points (N, 3), the point and cell arrays by name
    (a vector array is (N, components)), and the cells as VTK stores them."""
    points: np.ndarray
    point_data: dict = field(default_factory=dict)
    cell_data: dict = field(default_factory=dict)
    connectivity: np.ndarray = None
    offsets: np.ndarray = None
    types: np.ndarray = None

    def cells(self):
        """Each cell's point indices, as a list of arrays."""
        start = np.concatenate([[0], self.offsets[:-1]])
        return [self.connectivity[a:b] for a, b in zip(start, self.offsets)]


_VTK_TYPES = {"Float32": "<f4", "Float64": "<f8", "Int8": "<i1", "UInt8": "<u1", "Int16": "<i2",
              "UInt16": "<u2", "Int32": "<i4", "UInt32": "<u4", "Int64": "<i8", "UInt64": "<u8"}


def read_vtu(path):
    """snapshots/frame_NNNNNN.vtu or drum_frame_NNNNNN.vtu in any output.vtk_format (binary,
    binary_zlib, ascii), read with numpy alone (VTK is not needed): a VtuData."""
    raw = Path(path).read_bytes()
    marker = raw.find(b"<AppendedData")
    appended = b""
    if marker >= 0:
        start = raw.index(b"_", raw.index(b">", marker)) + 1
        appended = raw[start:]
        # The XML before the block is the whole file but its end: the raw bytes are no XML.
        head = raw[:marker] + b"</VTKFile>"
    else:
        head = raw
    root = ET.fromstring(head)
    if root.get("type") != "UnstructuredGrid":
        raise ValueError(f"'{path}' is not a VTK UnstructuredGrid file")
    if root.get("byte_order", "LittleEndian") != "LittleEndian":
        raise ValueError(f"'{path}' is big-endian; granudrum writes little-endian files")
    header = np.dtype(_VTK_TYPES[root.get("header_type", "UInt32")])
    zlib_blocks = root.get("compressor") == "vtkZLibDataCompressor"

    def array(element):
        dtype = np.dtype(_VTK_TYPES[element.get("type")])
        components = int(element.get("NumberOfComponents", "1"))
        fmt = element.get("format", "ascii")
        if fmt == "ascii":
            values = np.array((element.text or "").split(), dtype=dtype)
        elif fmt == "appended":
            at = int(element.get("offset"))
            if zlib_blocks:
                words = np.frombuffer(appended, header, 3, at)
                blocks = int(words[0])
                sizes = np.frombuffer(appended, header, blocks, at + 3 * header.itemsize)
                at += (3 + blocks) * header.itemsize
                data = bytearray()
                for size in sizes:
                    data += zlib.decompress(appended[at:at + int(size)])
                    at += int(size)
                values = np.frombuffer(bytes(data), dtype)
            else:
                size = int(np.frombuffer(appended, header, 1, at)[0])
                values = np.frombuffer(appended, dtype, size // dtype.itemsize,
                                       at + header.itemsize)
        else:
            raise ValueError(f"'{path}': DataArray format '{fmt}' is not read here")
        values = values.astype(dtype.newbyteorder("="), copy=True)
        return values.reshape(-1, components) if components != 1 else values

    piece = root.find("UnstructuredGrid/Piece")
    data = VtuData(points=array(piece.find("Points/DataArray")))
    for name, target in (("PointData", data.point_data), ("CellData", data.cell_data)):
        node = piece.find(name)
        for element in node.iter("DataArray") if node is not None else ():
            target[element.get("Name")] = array(element)
    cells = {e.get("Name"): array(e) for e in piece.find("Cells").iter("DataArray")}
    data.connectivity, data.offsets, data.types = (cells.get("connectivity"),
                                                   cells.get("offsets"), cells.get("types"))
    return data


class RunFolder:
    """A run folder, each file read when asked for: RunFolder("out").timeseries, .summary,
    .frame(-1), .vtu(-1), .drum_vtu(-1), .checkpoint() ..."""

    def __init__(self, path):
        self.path = Path(path)
        if not (self.path / "config.toml").is_file():
            raise FileNotFoundError(f"'{path}' holds no config.toml of a granudrum run")

    timeseries = property(lambda self: read_timeseries(self.path))
    velocity_profile = property(lambda self: read_velocity_profile(self.path))
    summary = property(lambda self: read_summary(self.path))
    fit = property(lambda self: read_fit(self.path))
    config = property(lambda self: read_config(self.path))
    bed = property(lambda self: _granudrum.read_bed(self.path / "bed.txt"))
    frames = property(lambda self: read_frames(self.path))
    granules = property(lambda self: read_granules(self.path))
    events = property(lambda self: read_events(self.path))
    granule_psd = property(lambda self: read_granule_psd(self.path))
    population = property(lambda self: read_population(self.path))

    def frame(self, frame=-1):
        """The particles of a frame (CSV snapshot) as a DataFrame."""
        return read_frame(self.path, frame)

    def vtu(self, frame=-1):
        """The particles' .vtu of a frame."""
        return read_vtu(self.frames.iloc[frame]["vtu"] if frame < 0
                        else self.path / "snapshots" / f"frame_{frame:06d}.vtu")

    def drum_vtu(self, frame=-1):
        """The drum's .vtu of a frame."""
        vtu = Path(self.frames.iloc[frame]["vtu"] if frame < 0
                   else self.path / "snapshots" / f"frame_{frame:06d}.vtu")
        return read_vtu(vtu.with_name("drum_" + vtu.name))

    def checkpoint(self):
        """The checkpoint's state (read_checkpoint)."""
        return read_checkpoint(self.path)

    def __repr__(self):
        return f"<granudrum.RunFolder {self.path}>"
