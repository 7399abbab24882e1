"""The readers of every output file against what they read: the CSV files value for value, the
.vtu files of the three formats against the CSV snapshots, the checkpoint against the last frame,
the population files and a sweep's tables."""

import csv
import json

import numpy as np
import pytest

import granudrum as gd
from conftest import small_wet


@pytest.fixture(scope="module")
def wet_out(tmp_path_factory, wet_config_path, bed_path):
    out = tmp_path_factory.mktemp("wet") / "out"
    gd.run(gd.load_config(wet_config_path, set=small_wet()), out, gd.read_bed(bed_path), log=False)
    return out


def csv_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_csv_readers_read_every_value_exactly(wet_out):
    for reader, name in ((gd.read_timeseries, "timeseries.csv"),
                         (gd.read_velocity_profile, "velocity_profile.csv")):
        frame = reader(wet_out)
        rows = csv_rows(wet_out / name)
        assert list(frame.columns) == list(rows[0].keys()) and len(frame) == len(rows)
        for k, row in enumerate(rows):
            assert [float(v) for v in row.values()] == list(frame.iloc[k].astype(float))
        assert reader(wet_out / name).equals(frame)  # the file or its folder
    assert gd.read_timeseries(wet_out)["step"].is_monotonic_increasing


def test_json_and_configuration_readers(wet_out, wet_config_path):
    summary = gd.read_summary(wet_out)
    assert summary == json.loads((wet_out / "summary.json").read_text())
    assert gd.read_fit(wet_out)["N_g_final"] == summary["N_g_final"]
    assert gd.read_config(wet_out) == gd.load_config(wet_config_path, set=small_wet())
    assert gd.read_wall_time(wet_out) > 0.0
    assert gd.read_json(wet_out / "fit.json") == gd.read_fit(wet_out)


def test_bed_reader_and_frame(wet_out, bed_path):
    bed = gd.read_bed(wet_out / "bed.txt")
    frame = gd.bed_frame(bed)
    assert len(frame) == len(bed) == 200
    a = bed.arrays()
    np.testing.assert_array_equal(frame[["x", "y", "z"]].to_numpy(), a["position"])
    assert not a["position"].flags.writeable
    assert gd.bed_frame(bed_path).equals(frame)  # the copy in the folder is the bed itself
    assert bed.fill_level > 0 and bed.drum_n_facets == 48


def test_frames_pvd_and_checkpoint_agree_with_the_last_snapshot(wet_out):
    frames = gd.read_frames(wet_out)
    pvd = gd.read_pvd(wet_out / "particles.pvd")
    assert len(frames) == len(pvd) == len(gd.read_summary(wet_out)["snapshots"])
    assert list(frames["time_s"]) == list(pvd["time_s"]) and frames["N_r"].is_monotonic_increasing
    last = gd.read_frame(wet_out, -1)
    assert last.equals(gd.read_snapshot_csv(frames["csv"].iloc[-1]))
    state = gd.read_checkpoint(wet_out)
    assert state.read_only and state.step_count == state.total_steps
    a = state.arrays()
    order = np.argsort(a["id"])
    by_id = last.sort_values("id")
    # The CSV snapshot holds 9 significant digits; the binary .vtu the exact values.
    np.testing.assert_allclose(by_id[["x", "y", "z"]].to_numpy(), a["position"][order],
                               rtol=5e-9, atol=0)
    vtu = gd.read_vtu(frames["vtu"].iloc[-1])
    np.testing.assert_array_equal(vtu.points[np.argsort(vtu.point_data["id"])],
                                  a["position"][order])
    np.testing.assert_array_equal(by_id["wet"].to_numpy(), a["wet"][order].astype(int))
    np.testing.assert_array_equal(by_id["label"].to_numpy(), state.granule_labels()[order])
    with pytest.raises(gd.Error, match="opened for reading"):
        state.step(1)
    # Reading took no lock: a resume of the same folder may run beside it.
    gd.Run.resume(wet_out, log=False)


@pytest.mark.parametrize("fmt", ["binary", "binary_zlib", "ascii"])
def test_vtu_reader_reads_each_format_as_the_csv_snapshot(tmp_path, wet_config_path, bed_path,
                                                          fmt):
    out = tmp_path / "out"
    config = gd.load_config(wet_config_path, set=small_wet(f"output.vtk_format=\"{fmt}\""))
    gd.run(config, out, gd.read_bed(bed_path), log=False)
    folder = gd.RunFolder(out)
    snapshot = folder.frame(-1)
    vtu = folder.vtu(-1)
    # Both text files hold 9 significant digits (docs/outputs.md); binary .vtu the exact values,
    # the state of the checkpoint at the last frame.
    def compare(a, b):
        np.testing.assert_allclose(a, b, rtol=1e-8, atol=0)

    if fmt != "ascii":
        state = gd.read_checkpoint(out).arrays()
        np.testing.assert_array_equal(vtu.points, state["position"][
            np.argsort(state["id"])][np.argsort(np.argsort(vtu.point_data["id"]))])
    compare(vtu.points, snapshot[["x", "y", "z"]].to_numpy())
    compare(vtu.point_data["radius"], snapshot["radius"].to_numpy())
    compare(vtu.point_data["velocity"], snapshot[["vx", "vy", "vz"]].to_numpy())
    np.testing.assert_array_equal(vtu.point_data["id"], snapshot["id"].to_numpy())
    np.testing.assert_array_equal(vtu.point_data["wet"], snapshot["wet"].to_numpy())
    np.testing.assert_array_equal(vtu.point_data["granule"], snapshot["label"].to_numpy())
    assert vtu.point_data["velocity"].shape == (200, 3) and (vtu.types == 1).all()
    drum = folder.drum_vtu(-1)
    cells = drum.cells()
    assert len(cells) == 48 + 2 and all(len(c) == 4 for c in cells[:48]) and len(cells[48]) == 48
    assert drum.cell_data["normal"].shape == (50, 3)
    np.testing.assert_allclose(np.hypot(drum.points[:, 0], drum.points[:, 1]),
                               0.5 * gd.read_summary(out)["drum"]["diameter_m"],
                               rtol=1e-8 if fmt == "ascii" else 1e-12)


def test_population_readers(tmp_path, repo, bed_path):
    config = gd.load_config(repo / "examples" / "quick-population.toml", set=[
        "particles.count=200", "run.rotations=0.004", "run.sample_every_steps=50",
        "output.picture=false", "output.vtk=false", "granulation.min_granule_size=3",
        "run.threads=1"])
    out = tmp_path / "pop"
    gd.run(config, out, gd.read_bed(bed_path), log=False)
    granules, events, psd = gd.read_granules(out), gd.read_events(out), gd.read_granule_psd(out)
    series = gd.read_timeseries(out)
    assert list(psd["step"]) == list(series["step"])
    assert len(granules) > 0 and set(granules["step"]) <= set(psd["step"])
    assert set(events["kind"]) <= {0, 1, 2, 3, 4, 5} and len(events) > 0
    counts = granules.groupby("step")["granule"].count()
    assert (psd.set_index("step")["granules"].loc[counts.index] == counts).all()
    population = gd.read_population(out)
    assert population["samples"] == len(psd)
    assert gd.read_summary(out)["population"] == population


def test_sweep_and_its_tables(tmp_path, repo):
    sweep_file = tmp_path / "tiny.toml"
    sweep_file.write_text(f"""
description = "two frictions on one bed"
beds = 1
seed = 1
[base]
file = "{repo / 'examples' / 'quick-wet.toml'}"
particles.count = 60
granulation.n_granule = 6
granulation.n_wet = 15
granulation.disappear_threshold = 2
run.rotations = 0.003
run.sample_every_steps = 50
output.picture = false
output.vtk = false
[grid]
"contact.friction" = [0.3, 0.5]
""")
    runs = gd.sweep_runs(sweep_file)
    assert len(runs) == 2 and runs["bed_id"].nunique() == 1
    outcome = gd.sweep(sweep_file, tmp_path / "sw", jobs=2, plots=False, log=False)
    assert outcome["done"] == outcome["runs"] == 2 and not outcome["problems"]
    results = gd.read_sweep_results(tmp_path / "sw")
    assert sorted(results["contact.friction"]) == [0.3, 0.5]
    assert len(gd.read_sweep_points(tmp_path / "sw")) == 2
    assert gd.sweep_collect(tmp_path / "sw", plots=False, log=False)["done"] == 2
    # A rerun finds every run done.
    assert gd.sweep(sweep_file, tmp_path / "sw", plots=False, log=False)["already_done"] == 2
