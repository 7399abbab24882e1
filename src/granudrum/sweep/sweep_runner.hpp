// SweepRunner: runs the runs of a sweep (or of one --part of it) as child processes of the
// granudrum binary, N at a time, filling each bed once, resuming unfinished runs on a rerun.
#pragma once

#include <atomic>
#include <cstddef>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace granudrum::sweep {

struct SweepOptions {
  std::filesystem::path sweep_file;
  std::filesystem::path outdir;
  /// The granudrum binary that runs each fill and run ("granudrum fill/run" in a child process).
  std::filesystem::path executable;
  std::vector<std::string> base_overrides; ///< --set: changes to the base configuration
  std::size_t jobs = 1;                    ///< runs at once on this machine
  /// run.threads of each child; unset: 1 when jobs > 1, else the sweep's or the base's value.
  std::optional<int> threads_per_run;
  std::size_t part_k = 1, part_n = 1; ///< run only part K of N (--part K/N)
  bool force = false;                 ///< use a folder that holds another sweep or other files
  bool retry_failed = false;          ///< run failed runs again (resumed from their checkpoint)
  bool plots = true;
  std::filesystem::path tools_dir; ///< where plot_sweep.py lives
  /// Set by SIGINT/SIGTERM: the running children are stopped with a checkpoint, nothing new starts.
  const std::atomic<bool>* stop_requested = nullptr;
  std::function<void(const std::string&)> log;
};

struct SweepOutcome {
  std::size_t runs = 0;              ///< runs of this part
  std::size_t already_done = 0;      ///< skipped: done before this invocation
  std::size_t done = 0;              ///< done now (this invocation or before)
  std::size_t failed = 0;            ///< failed (now or before; skipped without --retry-failed)
  std::size_t unfinished = 0;        ///< killed or stopped: a rerun resumes them
  bool stopped = false;              ///< stopped on request
  std::vector<std::string> problems; ///< "run <id>: <message>" for each failed or killed run
};

/// Runs the sweep; the results tables are rebuilt at the end (not for --part, see collect()).
/// Throws Error for a bad sweep file or folder before anything starts.
SweepOutcome run_sweep(const SweepOptions& options);

} // namespace granudrum::sweep
