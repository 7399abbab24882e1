"""The sweep's plots (tools/plot_sweep.py) from a sweep folder's tables: the rates of every
sweep, and the population's kernels only where the points have population runs."""

import csv
import json
import struct
import subprocess
import sys


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24]) + (len(data),)


POINT_COLUMNS = ["point", "beds", "beds_done", "beds_failed", "k_plus_mean", "k_plus_std",
                 "k_plus_err_mean", "k_minus_mean", "k_minus_std", "k_minus_err_mean",
                 "N_g_final_mean", "N_g_final_std", "survived_fraction", "grows_fraction",
                 "grows", "d_min_m", "mean_diameter_m", "alpha", "drum_diameter_m_mean",
                 "wall_time_s_total"]
POPULATION = ["granules_final", "d50_final_m", "beta0_constant", "beta0_sum",
              "beta0_equipartition", "breakage_rate_per_s"]


def sweep_folder(root, population):
    """A two-point sweep over particles.alpha as `granudrum sweep --collect` leaves it."""
    root.mkdir()
    (root / "runs").mkdir()
    manifest = {"axes": [{"keys": ["particles.alpha"], "labels": ["alpha1", "alpha2"]}],
                "points": [], "runs": [], "beds": 2}
    (root / "sweep.json").write_text(json.dumps(manifest))
    (root / "results.csv").write_text("run,point,seed,status\n")
    # As sweep_results.cpp writes it: the swept keys after "point", the population's columns
    # always (empty for a point without population runs).
    columns = (POINT_COLUMNS[:1] + ["particles.alpha"] + POINT_COLUMNS[1:]
               + [f"{c}_{s}" for c in POPULATION for s in ("mean", "std")])
    with open(root / "points.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for k, alpha in enumerate((1.0, 2.0)):
            row = {c: "" for c in columns}
            row.update(point=f"p0{k}", beds=2, beds_done=2, beds_failed=0,
                       k_plus_mean=30 + k, k_plus_std=3, k_plus_err_mean=5, k_minus_mean=0,
                       k_minus_std=0, k_minus_err_mean=0.2, grows=1, alpha=alpha,
                       **{"particles.alpha": alpha},
                       mean_diameter_m=1e-5 * 2 * alpha / (1 + alpha))
            if population:
                row.update({f"{c}_mean": v for c, v in zip(POPULATION,
                            (150 + k, 4e-5, 216 + k, 0.18, 5.3, 0.01))})
                row.update({f"{c}_std": v for c, v in zip(POPULATION,
                            (5, 2e-6, 19, 0.02, 0.5, 0.002))})
            w.writerow(row)
    return root


def plot(repo, folder):
    return subprocess.run([sys.executable, str(repo / "tools" / "plot_sweep.py"), str(folder)],
                          capture_output=True, text=True)


def test_population_sweeps_get_the_kernels_figure(tmp_path, repo):
    folder = sweep_folder(tmp_path / "population", population=True)
    done = plot(repo, folder)
    assert done.returncode == 0, done.stderr
    assert str(folder / "plots" / "kernels.png") in done.stdout
    width, height, size = png_size(folder / "plots" / "kernels.png")
    assert width > height and size > 20000  # four panels with their lines
    assert (folder / "plots" / "rates.png").exists()


def test_seed_sweeps_get_no_kernels_figure(tmp_path, repo):
    folder = sweep_folder(tmp_path / "seed", population=False)
    done = plot(repo, folder)
    assert done.returncode == 0, done.stderr
    assert (folder / "plots" / "rates.png").exists()
    assert not (folder / "plots" / "kernels.png").exists()
    assert "kernels.png" not in done.stdout


def test_rate_bars_stop_at_zero(repo):
    # k+ and k- are fitted >= 0: a bar is cut at zero, and a rate held at its bound (k- = 0,
    # bound 0.2) shows only its upper bound.
    import importlib.util
    sys.path.insert(0, str(repo / "tools"))  # the tool imports its neighbour plot_env
    spec = importlib.util.spec_from_file_location("plot_sweep", repo / "tools" / "plot_sweep.py")
    plot_sweep = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(plot_sweep)
    bars = plot_sweep.rate_error_bars([0.0, 0.1, 30.0], [0.2, 0.3, 5.0])
    assert bars.shape == (2, 3)
    assert list(bars[0]) == [0.0, 0.1, 5.0]  # lower: to zero at most
    assert list(bars[1]) == [0.2, 0.3, 5.0]  # upper: the error as it is
