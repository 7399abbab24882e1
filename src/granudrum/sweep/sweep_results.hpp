// Sweep results: the state of each run of a sweep folder (done, failed, unfinished, not
// started) read from its files, and the tables results.csv / points.csv rebuilt from them.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace granudrum::sweep {

enum class RunState {
  done,        ///< runs/<id>/summary.json is complete and holds the fit
  failed,      ///< status/<id>.json records an error of the run (or of its bed's fill)
  unfinished,  ///< started, not done (stopped, killed, or still running)
  not_started, ///< nothing of the run exists yet
};

std::string_view to_string(RunState state);

struct RunStatus {
  RunState state = RunState::not_started;
  std::string message; ///< why it failed or stopped ("" when done)
};

/// The folder layout of a sweep (docs/sweeps.md).
struct SweepLayout {
  std::filesystem::path dir;
  std::filesystem::path manifest() const { return dir / "sweep.json"; }
  std::filesystem::path run_dir(const std::string& id) const { return dir / "runs" / id; }
  std::filesystem::path run_config(const std::string& id) const {
    return dir / "configs" / (id + ".toml");
  }
  std::filesystem::path run_log(const std::string& id) const {
    return dir / "logs" / (id + ".log");
  }
  std::filesystem::path run_status(const std::string& id) const {
    return dir / "status" / (id + ".json");
  }
  std::filesystem::path bed(const std::string& bed_id) const {
    return dir / "beds" / (bed_id + ".txt");
  }
  std::filesystem::path bed_config(const std::string& bed_id) const {
    return dir / "beds" / (bed_id + ".toml");
  }
  std::filesystem::path bed_log(const std::string& bed_id) const {
    return dir / "beds" / (bed_id + ".log");
  }
  std::filesystem::path results() const { return dir / "results.csv"; }
  std::filesystem::path points() const { return dir / "points.csv"; }
};

/// The state of run `id` in the sweep folder.
RunStatus run_status(const SweepLayout& layout, const std::string& id);

/// results.csv and points.csv of a sweep folder, from its manifest and the runs' summary.json.
struct SweepTables {
  std::string results_csv;
  std::string points_csv;
  std::size_t runs = 0, done = 0, failed = 0, unfinished = 0, not_started = 0;
};

/// Builds the tables from DIR/sweep.json and every run's files (no simulation). Rows are in the
/// sweep's run order; the only column that differs between two runs of the same sweep is
/// wall_time_s.
SweepTables build_tables(const std::filesystem::path& dir);

struct CollectOptions {
  std::filesystem::path dir;
  std::filesystem::path tools_dir; ///< where plot_sweep.py lives; empty: no plots
  bool plots = true;
  std::function<void(const std::string&)> log;
};

/// Writes DIR/results.csv and DIR/points.csv atomically (and the plots into DIR/plots/ with
/// tools/plot_sweep.py); returns the counts (granudrum sweep --collect).
SweepTables collect(const CollectOptions& options);

} // namespace granudrum::sweep
