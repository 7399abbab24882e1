// The inputs of the program's fill and run on one process or on MPI ranks: the writer (rank 0)
// reads the configuration and the bed, or fills the drum when no bed is given, and the other
// ranks parse the same text, so that an input error is reported once.
#pragma once

#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/sim/drum_engine.hpp"
#include "granudrum/sim/drum_run.hpp"

#include <atomic>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace granudrum {

/// What a fill reports while it runs, and how it is stopped.
struct FillHooks {
  ProgressCallback progress;
  std::function<void()> end_line;              ///< after the fill's progress, before a log line
  std::function<void(const std::string&)> log; ///< one notice (no trailing newline needed)
  const std::atomic<bool>* stop_requested = nullptr;
};

/// The configuration on every process: the writer loads it (load_config with the overrides),
/// the others parse its text (to_toml round-trips exactly). Collective.
Config load_config_everywhere(RunComm& processes, const std::filesystem::path& path,
                              const std::vector<std::string>& overrides);

/// `granudrum fill`: on the writer only, checks that `bed_path` may be written (before the fill,
/// not after it), fills the drum and writes the bed, with its summary line. Collective.
void fill_to_file(RunComm& processes, const Config& config, const std::filesystem::path& bed_path,
                  bool force, const FillHooks& hooks);

/// The bed of `granudrum run` (on the writer): the bed file, or, when `bed_path` is empty, the
/// drum filled now (saying so, and on which rank when there are several).
Bed bed_or_fill(const Config& config, const std::filesystem::path& bed_path, int ranks,
                const FillHooks& hooks);

/// What `granudrum run` starts from.
struct RunStart {
  std::filesystem::path out_path;
  bool force = false;
  std::vector<std::filesystem::path> inputs; ///< the configuration and bed files
  std::filesystem::path bed_path;            ///< empty: fill first
};

/// The run's bed on every process: the writer checks the output folder (before any fill) and
/// takes bed_or_fill; the others parse its text. Collective.
Bed run_bed_everywhere(RunComm& processes, const Config& config, const RunStart& start,
                       const FillHooks& hooks);

} // namespace granudrum
