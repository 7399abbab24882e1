"""Runs from Python against the program: the same run from the command line, from granudrum.run
and from a granudrum.Run stepped in uneven pieces gives byte-identical files; the state between
steps as views; progress callbacks, stops and resumes through checkpoints; the GIL released."""

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import granudrum as gd
from conftest import run_program, set_args, small_wet

SAME_FILES = ["timeseries.csv", "checkpoint.bin", "velocity_profile.csv", "config.toml",
              "particles.pvd", "snapshots/frame_000002.csv", "snapshots/frame_000002.vtu"]


def cli_run(out, config, bed, *extra):
    run_program("run", config, "--bed", bed, "-o", out, "-q", *set_args(small_wet(*extra)))


def assert_same_files(a, b, names=SAME_FILES):
    for name in names:
        assert (Path(a) / name).read_bytes() == (Path(b) / name).read_bytes(), name


@pytest.fixture(scope="module")
def cli_out(tmp_path_factory, wet_config_path, bed_path):
    out = tmp_path_factory.mktemp("cli") / "out"
    cli_run(out, wet_config_path, bed_path)
    return out


def test_run_from_python_is_the_program_byte_for_byte(tmp_path, cli_out, wet_config_path,
                                                      bed_path):
    config = gd.load_config(wet_config_path, set=small_wet())
    result = gd.run(config, tmp_path / "out", gd.read_bed(bed_path), log=False)
    assert result.completed and result.steps > 0
    assert_same_files(cli_out, tmp_path / "out")


def test_stepped_run_with_analysis_between_steps_is_the_program_byte_for_byte(
        tmp_path, cli_out, wet_config_path, bed_path):
    config = gd.load_config(wet_config_path, set=small_wet())
    run = gd.Run(config, tmp_path / "out", gd.read_bed(bed_path), log=False)
    assert run.step_count == 0 and not run.finished
    total = run.total_steps
    steps, centres = 0, []
    while not run.finished:
        # 37 steps: pauses inside sample intervals, never on the program's chunk boundaries.
        result = run.step(37)
        steps += 1
        a = run.arrays()
        wet = a["wet"]
        centres.append(a["position"][wet].mean(axis=0))
    assert result.completed and run.step_count == total
    assert steps == -(-total // 37)
    assert np.isfinite(np.array(centres)).all()
    assert_same_files(cli_out, tmp_path / "out")
    with pytest.raises(gd.Error, match="is over at step"):
        run.step(1)


def test_arrays_are_views_of_the_engine_that_follow_the_run(tmp_path, wet_config_path, bed_path):
    config = gd.load_config(wet_config_path, set=small_wet("run.rotations=0.02"))
    run = gd.Run(config, tmp_path / "out", gd.read_bed(bed_path), log=False)
    a = run.arrays()
    x = a["position"]
    assert x.shape == (run.particle_count, 3) and x.dtype == np.float64
    assert not x.flags.writeable and not x.flags.owndata
    with pytest.raises(ValueError):
        x[0, 0] = 1.0
    address = x.__array_interface__["data"][0]
    before, ids_before = x.copy(), a["id"].copy()
    # Far enough for rebuilds and a spatial re-sort of the storage (every 20 rebuilds).
    run.step(2000)
    b = run.arrays()
    assert b["position"].__array_interface__["data"][0] == address
    assert np.shares_memory(x, b["position"])
    assert not np.array_equal(before, x)  # the same memory, now the later state
    # Rows in storage order: the ids say which particle each row is, the views agree row by row.
    ids = b["id"]
    assert not np.array_equal(ids, ids_before)  # re-sorted in place
    assert sorted(ids) == list(range(run.particle_count))
    bed = gd.read_bed(bed_path).arrays()
    radius_of = dict(zip(bed["id"], bed["radius"]))
    assert [radius_of[i] for i in ids] == list(b["radius"])
    del run, a, b  # the views keep the run alive until here
    assert x.shape[1] == 3 and np.isfinite(x).all()


def test_pairs_and_labels_match_the_series_at_a_sample(tmp_path, wet_config_path, bed_path):
    config = gd.load_config(wet_config_path, set=small_wet())
    run = gd.Run(config, tmp_path / "out", gd.read_bed(bed_path), log=False)
    run.step(3 * run.sample_every)  # exactly at a sample
    pairs = run.pairs()
    labels = run.granule_labels()
    last = gd.read_timeseries(tmp_path / "out").iloc[-1]
    assert last["step"] == run.step_count
    assert pairs["bridged"].sum() == last["bridges"]
    assert pairs["touching"].sum() == last["contacts"]
    assert (labels == 0).sum() == last["N_g"]
    bridged = pairs["bridged"]
    assert (pairs["bridge_volume_m3"][bridged] > 0).all()
    assert (pairs["bridge_volume_m3"][~bridged] == 0).all()
    assert (pairs["overlap_m"][pairs["touching"]] > 0).all()
    a = run.arrays()
    assert a["wet"][pairs["i"][bridged]].all() and a["wet"][pairs["j"][bridged]].all()
    np.testing.assert_array_equal(a["id"][pairs["i"]], pairs["id_i"])
    # The liquid on the particles and in the bridges is the series' total.
    total = a["liquid_volume"].sum() + pairs["bridge_volume_m3"].sum()
    assert total == pytest.approx(last["liquid_total_m3"], rel=1e-12)


def test_progress_false_stops_with_a_checkpoint_and_resume_continues_bit_identically(
        tmp_path, wet_config_path, bed_path):
    # Long enough for the progress callback, called every 0.25 s or so: 0.05 rotations ran out
    # before its first call on an idle machine; 0.2 take about a second there.
    config = gd.load_config(wet_config_path, set=small_wet("run.rotations=0.2"))
    bed = gd.read_bed(bed_path)
    gd.run(config, tmp_path / "whole", bed, log=False)
    seen = []

    def progress(p):
        seen.append(p)
        return p.done < 0.01  # False from then on: stop

    out = tmp_path / "out"
    result = gd.run(config, out, bed, progress=progress, log=False)
    assert not result.completed and seen and seen[0].stage == "run"
    assert seen[-1].total == pytest.approx(0.2) and seen[-1].done >= 0.01
    assert (out / "checkpoint.bin").is_file()
    assert gd.read_timeseries(out)["N_r"].iloc[-1] < 0.2
    # The stepped run resumes it part of the way, the function to the end.
    run = gd.Run.resume(out, log=False)
    assert run.step_count == result.steps
    run.step(41)
    del run  # releases the folder's lock
    result = gd.resume(out, log=False)
    assert result.completed
    assert_same_files(tmp_path / "whole", out, SAME_FILES[:5])


def test_stop_at_rotations_as_the_program(tmp_path, wet_config_path, bed_path):
    config = gd.load_config(wet_config_path, set=small_wet())
    result = gd.run(config, tmp_path / "py", gd.read_bed(bed_path), stop_at_rotations=0.002,
                    log=False)
    run_program("run", wet_config_path, "--bed", bed_path, "-o", tmp_path / "cli", "-q",
                "--stop-at-rotations", "0.002", *set_args(small_wet()), check=False)
    assert not result.completed
    assert_same_files(tmp_path / "cli", tmp_path / "py", ["timeseries.csv", "checkpoint.bin"])
    with pytest.raises(gd.Error, match="must be positive"):
        gd.resume(tmp_path / "py", stop_at_rotations=-1.0)


def test_a_callback_exception_stops_the_run_and_is_raised(tmp_path, wet_config_path, bed_path):
    # A whole rotation, so that the first progress call (after about 0.25 s) comes before the end
    # on a fast machine too; the callback stops the run there. (0.05 rotations ran out before
    # it on an idle machine, where the exception then comes after the completed run.)
    config = gd.load_config(wet_config_path, set=small_wet("run.rotations=1"))

    def progress(p):
        raise RuntimeError("from the callback")

    with pytest.raises(RuntimeError, match="from the callback"):
        gd.run(config, tmp_path / "out", gd.read_bed(bed_path), progress=progress, log=False)
    run = gd.Run.open(tmp_path / "out")
    assert run.read_only and 0 < run.step_count < run.total_steps


def test_ctrl_c_stops_with_a_checkpoint_then_raises_keyboard_interrupt(tmp_path, wet_config_path,
                                                                       bed_path):
    config = gd.load_config(wet_config_path, set=small_wet("run.rotations=1"))
    run = gd.Run(config, tmp_path / "out", gd.read_bed(bed_path), log=False)
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        run.finish()
    assert time.monotonic() - started < 30
    assert run.stopped and run.finished and run.step_count < run.total_steps
    step = run.step_count
    del run
    assert gd.Run.open(tmp_path / "out").step_count == step
    # Python's own handler is back.
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_the_gil_is_released_while_stepping(tmp_path, wet_config_path, bed_path):
    config = gd.load_config(wet_config_path, set=small_wet("run.rotations=1"))
    run = gd.Run(config, tmp_path / "out", gd.read_bed(bed_path), log=False)
    ticks = []
    done = threading.Event()

    def tick():
        while not done.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.005)

    ticker = threading.Thread(target=tick)
    ticker.start()
    try:
        started = time.monotonic()
        run.step(10000)
        took = time.monotonic() - started
    finally:
        done.set()
        ticker.join()
    # With the GIL held the ticker could not run at all during the step; a rate would depend on
    # the machine's load (ctest runs other tests beside this one), a handful of ticks does not.
    during = [t for t in ticks if started < t < started + took]
    assert took > 0.2 and len(during) >= 5
    # Another thread may not read the state while a step runs.
    errors = []
    stepping = threading.Thread(target=lambda: run.step(3000))
    stepping.start()
    while stepping.is_alive():
        try:
            run.pairs()
        except gd.Error as e:
            errors.append(str(e))
            break
        time.sleep(0.001)
    stepping.join()
    assert errors and "another thread" in errors[0]


def test_run_refuses_what_the_program_refuses(tmp_path, wet_config_path, bed_path):
    config = gd.load_config(wet_config_path, set=small_wet())
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "x").write_text("mine")
    with pytest.raises(gd.Error) as e:
        gd.run(config, tmp_path / "taken", gd.read_bed(bed_path), log=False)
    cli = run_program("run", wet_config_path, "--bed", bed_path, "-o", tmp_path / "taken",
                      *set_args(small_wet()), check=False)
    assert cli.returncode == 1
    assert cli.stderr.strip() == f"granudrum: error: {e.value}"
    with pytest.raises(gd.Error, match="no config.toml and bed.txt"):
        gd.Run.resume(tmp_path / "taken")
    assert (tmp_path / "taken" / "x").read_text() == "mine"


def test_run_without_a_bed_fills_first_as_the_program(tmp_path, wet_config_path):
    extra = ["particles.count=60", "granulation.n_granule=6", "granulation.n_wet=15",
             "granulation.disappear_threshold=2"]
    config = gd.load_config(wet_config_path, set=small_wet(*extra))
    messages = []
    gd.run(config, tmp_path / "py", log=messages.append)
    assert any(m.startswith("drum: d_c =") for m in messages)
    run_program("run", wet_config_path, "-o", tmp_path / "cli", "-q", *set_args(small_wet(*extra)))
    assert_same_files(tmp_path / "cli", tmp_path / "py",
                      ["bed.txt", "timeseries.csv", "checkpoint.bin"])
