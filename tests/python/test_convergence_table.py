"""The time-step convergence tables (tools/convergence_table.py) from a sweep folder's runs: the
smallest step is the reference, each larger step is compared with it, and a quantity converges
only when the difference of the means lies within the beds' range."""

import json
import subprocess
import sys

COLUMNS = ["N_r", "mean_speed_m_s", "beta_deg", "contacts", "wall_contacts", "bridges",
           "N_g_plus", "N_g_minus"]


def write_run(runs, name, dt, contacts, speed=0.01):
    """A finished 2-rotation run: summary.json with its step, a time series whose last rotation
    holds `contacts` contacts throughout."""
    folder = runs / name
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"dt_s": dt}))
    rows = [",".join(COLUMNS)]
    for k in range(5):
        n_r = 0.5 * k
        rows.append(",".join(str(v) for v in (n_r, speed, 33.0, contacts, 270, 460, 30, 2)))
    (folder / "timeseries.csv").write_text("\n".join(rows) + "\n")


def tables(tmp_path, repo, *runs):
    sweep = tmp_path / "sweep"
    (sweep / "runs").mkdir(parents=True)
    for run in runs:
        write_run(sweep / "runs", *run)
    return subprocess.run([sys.executable, str(repo / "tools" / "convergence_table.py"),
                           str(sweep)], capture_output=True, text=True)


def contacts_line(table):
    return next(line for line in table.splitlines() if line.startswith("| contacts |"))


def test_each_larger_step_is_compared_with_the_smallest(tmp_path, repo):
    # Three beds per step; the reference's contacts spread over 10. 1e-7 is 5 below the
    # reference (within), 1.5e-7 is 30 below it (outside).
    runs = []
    for bed, offset in enumerate((0, 5, 10)):
        runs.append((f"p00-s{bed}", 1.5e-7, 830 + offset))
        runs.append((f"p01-s{bed}", 1e-7, 855 + offset))
        runs.append((f"p02-s{bed}", 2.5e-8, 860 + offset))
    result = tables(tmp_path, repo, *runs)
    assert result.returncode == 0, result.stderr
    parts = result.stdout.strip().split("\n\n")
    assert len(parts) == 2, result.stdout
    assert parts[0].startswith("| quantity | dt = 1.5e-07 s (3 beds) | dt = 2.5e-08 s (3 beds)")
    assert parts[1].startswith("| quantity | dt = 1e-07 s (3 beds) | dt = 2.5e-08 s (3 beds)")
    assert contacts_line(parts[0]).endswith("| -30 | 10 | **no** |"), parts[0]
    assert contacts_line(parts[1]).endswith("| -5 | 10 | yes |"), parts[1]


def test_two_steps_give_one_table_and_one_step_is_refused(tmp_path, repo):
    result = tables(tmp_path, repo, ("a", 1e-7, 850), ("b", 1e-7, 852), ("c", 2.5e-8, 851))
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("| quantity |") == 1
    refused = tables(tmp_path / "one", repo, ("a", 1e-7, 850), ("b", 1e-7, 852))
    assert refused.returncode != 0
    assert "finished runs at 1 time steps, 2 or more needed" in refused.stderr
