#!/usr/bin/env python3
"""VTK's own readers open what granudrum writes, in every output.vtk_format.

One short wet run (1500 particles of examples/quick-wet.toml, a few hundred steps, three
frames) is made three times from the same bed, with output.vtk_format = "binary",
"binary_zlib" and "ascii". For each run, particles.pvd and drum.pvd are read (VTK has no
vtkPVDReader, that is ParaView's: the collection is parsed here and each DataSet opened with
vtkXMLUnstructuredGridReader, the reader behind ParaView's .vtu and .pvd readers) and checked:

- every frame of the .pvd is read without a VTK error or warning, at the times of the frames;
- particles: as many points and VTK_VERTEX cells as rows in the frame's CSV, the point arrays
  by name and VTK type, positions, radius, velocity, speed, id, wet and granule against the CSV
  (its 9 significant digits), the granule and wet particles as the run wetted them;
- drum: the drum's side facets and two end caps as VTK_POLYGON cells, unit normals, facet
  numbers 0..n-1, the points turned by the drum's angle of that frame (summary.json);
- binary and binary_zlib hold the same values bit for bit; ascii holds them to 9 digits
  (angular_velocity and liquid_volume, which no CSV holds, are checked this way).

The arrays of 1500 particles span two zlib blocks of 32 KiB, so the block layout is read too.
Usage: check_vtu_with_vtk.py GRANUDRUM_EXECUTABLE QUICK_WET_TOML. Exit status 0: passed,
1: failed, 77: skipped because python3-vtk9 is not installed (scripts/install-deps.sh
installs it).
"""

import csv
import json
import math
import pathlib
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET

SKIP = 77

try:
    import numpy as np
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.util.misc import calldata_type
    from vtkmodules.vtkCommonCore import vtkCommand, VTK_DOUBLE, VTK_INT, VTK_STRING, \
        VTK_UNSIGNED_CHAR, VTK_UNSIGNED_INT
    from vtkmodules.vtkCommonCore import vtkVersion
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
except ImportError as e:  # the test is skipped only here
    print(f"SKIP: {sys.executable} has no VTK for Python ({e}); apt-get install python3-vtk9")
    sys.exit(SKIP)

FORMATS = ("binary", "binary_zlib", "ascii")
PARTICLES = 1500
WET = 100
GRANULE = 8
# The run: the bed is filled once, then each format turns it for 0.002 rotations.
COMMON = [
    f"particles.count={PARTICLES}", f"granulation.n_granule={GRANULE}",
    f"granulation.n_wet={WET}", "granulation.disappear_threshold=2",
    "fill.ke_per_particle_J=1e-13", "fill.max_time_s=0.02", "run.threads=1",
    "output.picture=false", "run.rotations=0.002", "run.sample_every_steps=50",
    "run.snapshot_every_rotations=0.001", "run.checkpoint_every_rotations=0",
]
POINT_ARRAYS = {  # name: (VTK type, components)
    "radius": (VTK_DOUBLE, 1), "velocity": (VTK_DOUBLE, 3), "speed": (VTK_DOUBLE, 1),
    "angular_velocity": (VTK_DOUBLE, 3), "wet": (VTK_UNSIGNED_CHAR, 1),
    "id": (VTK_UNSIGNED_INT, 1), "liquid_volume": (VTK_DOUBLE, 1), "granule": (VTK_INT, 1),
}
VTK_VERTEX, VTK_POLYGON = 1, 7
# %.9g in the CSV and the ascii format: a relative error of at most 5e-9.
DIGITS9 = 5.1e-9

failures = []


def check(ok, what):
    if not ok:
        failures.append(what)
        print(f"FAIL: {what}")
    return ok


def close9(a, b):
    """Equal to 9 significant digits, elementwise (zero only as zero)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(
        np.all(np.abs(a - b) <= DIGITS9 * np.maximum(np.abs(a), np.abs(b))))


def read_vtu(path):
    reader = vtkXMLUnstructuredGridReader()
    # VTK reports a bad file through error and warning events, and raises nothing.
    messages = []

    @calldata_type(VTK_STRING)
    def collect(caller, event, text):
        messages.append(f"{event}: {text.strip()}")

    for event in (vtkCommand.ErrorEvent, vtkCommand.WarningEvent):
        reader.AddObserver(event, collect)
    reader.GetExecutive().AddObserver(vtkCommand.ErrorEvent, collect)
    reader.SetFileName(str(path))
    reader.Update()
    check(not messages, f"{path}: VTK reported {messages}")
    check(reader.GetErrorCode() == 0, f"{path}: reader error code {reader.GetErrorCode()}")
    return reader.GetOutput()


def arrays(data):
    out = {}
    for k in range(data.GetNumberOfArrays()):
        a = data.GetArray(k)
        out[a.GetName()] = a
    return out


def pvd_frames(path):
    """(time, file) of each DataSet of a .pvd, in order."""
    root = ET.parse(path).getroot()
    check(root.get("type") == "Collection", f"{path}: not a Collection")
    return [(float(d.get("timestep")), path.parent / d.get("file"))
            for d in root.iter("DataSet")]


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]} if rows else {}


def check_particles(grid, frame_csv, name, exact):
    n = grid.GetNumberOfPoints()
    table = read_csv(frame_csv)
    check(n == PARTICLES and n == len(table["id"]), f"{name}: {n} points, CSV {len(table['id'])}")
    check(grid.GetNumberOfCells() == n, f"{name}: {grid.GetNumberOfCells()} cells")
    types = vtk_to_numpy(grid.GetCellTypesArray())
    check(bool(np.all(types == VTK_VERTEX)), f"{name}: cells other than VTK_VERTEX")
    got = arrays(grid.GetPointData())
    check(set(got) == set(POINT_ARRAYS), f"{name}: point arrays {sorted(got)}")
    for array_name, (vtk_type, components) in POINT_ARRAYS.items():
        a = got.get(array_name)
        if check(a is not None, f"{name}: no array {array_name}"):
            check(a.GetDataType() == vtk_type and a.GetNumberOfComponents() == components and
                  a.GetNumberOfTuples() == n, f"{name}: {array_name} type {a.GetDataTypeAsString()}"
                  f" x {a.GetNumberOfComponents()}, {a.GetNumberOfTuples()} tuples")
    if failures:
        return
    v = {k: vtk_to_numpy(a) for k, a in got.items()}
    x = vtk_to_numpy(grid.GetPoints().GetData())
    check(np.array_equal(v["id"], table["id"]), f"{name}: id differs from the CSV")
    check(close9(x, np.column_stack([table["x"], table["y"], table["z"]])),
          f"{name}: positions differ from the CSV")
    check(close9(v["velocity"], np.column_stack([table["vx"], table["vy"], table["vz"]])),
          f"{name}: velocity differs from the CSV")
    check(close9(v["radius"], table["radius"]), f"{name}: radius differs from the CSV")
    check(close9(v["speed"], table["speed"]), f"{name}: speed differs from the CSV")
    check(np.array_equal(v["wet"], table["wet"]), f"{name}: wet differs from the CSV")
    check(np.array_equal(v["granule"], table["label"]), f"{name}: granule differs from the CSV")
    # What the run did: N_w wet particles, each carrying liquid; the granule among them.
    check(int(v["wet"].sum()) == WET, f"{name}: {int(v['wet'].sum())} wet particles")
    check(bool(np.all((v["liquid_volume"] > 0) == (v["wet"] == 1))),
          f"{name}: liquid on a dry particle or none on a wet one")
    # The seed granule may take in free wet particles it touches within the first frames: its
    # members are wet, at most all N_w of them.
    members = v["granule"] == 0
    check(0 < members.sum() <= WET and bool(np.all(v["wet"][members] == 1)),
          f"{name}: granule of {members.sum()} particles")
    # |velocity| to round-off, or to the 9 digits of each component in ascii.
    tolerance = 1e-14 if exact else 4 * DIGITS9
    check(bool(np.all(np.abs(np.linalg.norm(v["velocity"], axis=1) - v["speed"]) <=
                      tolerance * v["speed"])), f"{name}: speed is not |velocity|")


def check_drum(grid, n_facets, angle, reference, name, exact):
    n_cells = grid.GetNumberOfCells()
    check(n_cells == n_facets + 2, f"{name}: {n_cells} cells for {n_facets} side facets + 2 caps")
    types = vtk_to_numpy(grid.GetCellTypesArray())
    check(bool(np.all(types == VTK_POLYGON)), f"{name}: cells other than VTK_POLYGON")
    got = arrays(grid.GetCellData())
    check(set(got) == {"normal", "facet"}, f"{name}: cell arrays {sorted(got)}")
    if failures:
        return
    normal = vtk_to_numpy(got["normal"])
    # Round-off, or the 9 digits of ascii.
    tolerance = 1e-12 if exact else 4 * DIGITS9
    check(np.array_equal(vtk_to_numpy(got["facet"]), np.arange(n_cells)), f"{name}: facet numbers")
    check(bool(np.all(np.abs(np.linalg.norm(normal, axis=1) - 1.0) < tolerance)),
          f"{name}: normals not of unit length")
    # The drum turns about the z axis: each point is the first frame's point turned by `angle`.
    x = vtk_to_numpy(grid.GetPoints().GetData())
    if reference is not None:
        c, s = math.cos(angle), math.sin(angle)
        turned = np.column_stack([c * reference[:, 0] - s * reference[:, 1],
                                  s * reference[:, 0] + c * reference[:, 1], reference[:, 2]])
        scale = np.abs(reference).max()
        check(bool(np.all(np.abs(x - turned) <= tolerance * scale)),
              f"{name}: points not turned by the drum's angle {angle}")


def same_values(a, b, exact, name):
    """The point or cell data and points of two grids: bit for bit, or to 9 digits."""
    pairs = [("points", vtk_to_numpy(a.GetPoints().GetData()),
              vtk_to_numpy(b.GetPoints().GetData()))]
    for data_a, data_b in ((a.GetPointData(), b.GetPointData()), (a.GetCellData(), b.GetCellData())):
        arrays_b = arrays(data_b)
        for key, array in arrays(data_a).items():
            if check(key in arrays_b, f"{name}: {key} missing"):
                pairs.append((key, vtk_to_numpy(array), vtk_to_numpy(arrays_b[key])))
    for key, va, vb in pairs:
        ok = np.array_equal(va, vb) if exact or va.dtype.kind in "iu" else close9(va, vb)
        check(ok, f"{name}: {key} differs")


def main():
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    granudrum, config = sys.argv[1], sys.argv[2]
    print(f"VTK {vtkVersion.GetVTKVersion()}")
    work = pathlib.Path(tempfile.mkdtemp(prefix="granudrum-vtu-vtk-"))
    sets = [a for kv in COMMON for a in ("--set", kv)]

    def granudrum_run(*args):
        done = subprocess.run([granudrum, *args], capture_output=True, text=True)
        if done.returncode != 0:
            print(done.stdout, done.stderr)
            raise SystemExit(f"FAIL: granudrum {' '.join(args[:3])} exited {done.returncode}")

    granudrum_run("fill", config, "-o", str(work / "bed.txt"), *sets)
    grids = {}
    for fmt in FORMATS:
        out = work / fmt
        granudrum_run("run", config, "--bed", str(work / "bed.txt"), "-o", str(out), *sets,
                      "--set", f"output.vtk_format={fmt}")
        summary = json.loads((out / "summary.json").read_text())
        snapshots = summary["snapshots"]
        n_facets = summary["drum"]["n_facets"]
        particles = pvd_frames(out / "particles.pvd")
        drums = pvd_frames(out / "drum.pvd")
        check(len(particles) == len(snapshots) == len(drums) >= 3,
              f"{fmt}: {len(particles)} particle and {len(drums)} drum frames, "
              f"{len(snapshots)} snapshots")
        check([t for t, _ in particles] == [t for t, _ in drums], f"{fmt}: frame times differ")
        check(all(b > a for (a, _), (b, _) in zip(particles, particles[1:])),
              f"{fmt}: frame times not increasing")
        # The file says which format it is.
        marker = {"binary": 'format="appended"', "binary_zlib": 'compressor="vtkZLibDataCompressor"',
                  "ascii": 'format="ascii"'}[fmt]
        head = particles[0][1].read_bytes()[:2000].decode("ascii", "replace")
        check(marker in head, f"{fmt}: {particles[0][1].name} has no {marker}")
        reference = None
        for k, ((_, pfile), (_, dfile), snap) in enumerate(zip(particles, drums, snapshots)):
            grid = read_vtu(pfile)
            check_particles(grid, out / snap["file"], f"{fmt} {pfile.name}", fmt != "ascii")
            drum = read_vtu(dfile)
            if k == 0:
                reference = vtk_to_numpy(drum.GetPoints().GetData()).copy()
            check_drum(drum, n_facets, snap["angle_rad"] - snapshots[0]["angle_rad"],
                       reference if k > 0 else None,
                       f"{fmt} {dfile.name}", fmt != "ascii")
            grids[(fmt, k, "particles")] = grid
            grids[(fmt, k, "drum")] = drum
        size = sum(f.stat().st_size for _, f in particles)
        print(f"{fmt}: {len(particles)} frames, {size / len(particles) / PARTICLES:.1f} bytes "
              f"per particle")
    for (fmt, k, kind), grid in grids.items():
        if fmt != "binary":
            same_values(grids[("binary", k, kind)], grid, fmt == "binary_zlib",
                        f"binary against {fmt}, frame {k} {kind}")
    if failures:
        print(f"check_vtu_with_vtk: {len(failures)} failures; files kept in {work}")
        return 1
    shutil.rmtree(work)
    print(f"check_vtu_with_vtk: {', '.join(FORMATS)} read by VTK, every check passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
