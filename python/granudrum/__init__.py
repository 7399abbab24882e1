"""granudrum from Python: configurations, beds, drum runs (whole or step by step, with the state as
numpy arrays), sweeps, readers of every output file and the pictures (docs/python.md).

    import granudrum as gd
    config = gd.load_config("examples/quick-wet.toml", set=["run.rotations=0.2"])
    run = gd.Run(config, "out", bed=gd.fill(config))
    while not run.finished:
        run.step(1000)
        x = run.arrays()["position"]       # a view of the engine's positions (no copy)
    series = gd.read_timeseries("out")     # pandas
"""

from . import _granudrum, _locate
from ._granudrum import (
    Bed,
    Config,
    Error,
    OutputError,
    Progress,
    Run,
    RunResult,
    SimulationError,
    Stopped,
    __version__,
    config_from_dict,
    config_from_toml,
    config_keys,
    default_config,
    fill,
    load_config,
    read_bed,
    resume,
    run,
)
from .readers import (
    RunFolder,
    VtuData,
    bed_frame,
    read_checkpoint,
    read_config,
    read_events,
    read_fit,
    read_frame,
    read_frames,
    read_granule_psd,
    read_granules,
    read_json,
    read_population,
    read_pvd,
    read_snapshot_csv,
    read_summary,
    read_sweep_points,
    read_sweep_results,
    read_timeseries,
    read_velocity_profile,
    read_vtu,
    read_wall_time,
)
from .render import render_drum_3d


def sweep(sweep_file, outdir, *, jobs=1, set=(), part="1/1", threads_per_run=None, force=False,
          retry_failed=False, plots=True, log=None, executable=None):
    """granudrum sweep SWEEP -o OUTDIR: each run a process of the granudrum program (`executable`,
    by default the one built or installed with this package). Returns the outcome as a dict
    (runs, already_done, done, failed, unfinished, stopped, problems). Ctrl-C stops the running
    runs with their checkpoints (a rerun resumes them) and then raises KeyboardInterrupt."""
    return _granudrum.sweep(sweep_file, outdir, jobs=jobs, set=list(set), part=part,
                            threads_per_run=threads_per_run, force=force,
                            retry_failed=retry_failed, plots=plots,
                            executable=executable or _locate.executable(), log=log)


def sweep_runs(sweep_file, set=(), part="1/1"):
    """The runs of a sweep (granudrum sweep --list) as a pandas DataFrame; nothing is run."""
    import pandas as pd
    return pd.DataFrame(_granudrum.sweep_runs(sweep_file, list(set), part))


def sweep_collect(dir, *, plots=True, log=None):
    """granudrum sweep --collect DIR: rebuilds results.csv, points.csv and the plots; returns the
    counts (runs, done, failed, unfinished, not_started)."""
    return _granudrum.sweep_collect(dir, plots=plots, log=log)
