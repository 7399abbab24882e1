// The command line of the granudrum program: every command, option and flag, the parse with
// its exit status, and the checks of option combinations that need no file. The program
// (main.cpp) and the command-line fuzz target (fuzz/fuzz_cli.cpp) share it.
#pragma once

#include "harness/bench.hpp"

#include <CLI/CLI.hpp>

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace granudrum {

/// The parsed command line: the values of every option, and the commands that were given.
struct CommandLine {
  CommandLine();
  CommandLine(const CommandLine&) = delete;
  CommandLine& operator=(const CommandLine&) = delete;

  /// Parses argv. Returns the exit status when the program should end now: 0 after --help or
  /// --version (printed), 1 after a command-line error (printed as "granudrum: error: ..."
  /// with a usage hint); nullopt when a command is to run.
  std::optional<int> parse(int argc, const char* const* argv);
  /// Throws Error for option combinations that cannot work (--resume with CONFIG, -o or
  /// --force; --stop-at-rotations <= 0; --collect with SWEEP; a missing -o or file; a bad
  /// --part), before anything is read or written.
  void check() const;

  CLI::App app{
      "granudrum " GRANUDRUM_VERSION " - DEM simulation of wet granulation in a rotating drum.\n\n"
      "Typical use:\n"
      "  granudrum fill examples/quick-drum.toml -o bed.txt        # pour and settle a bed\n"
      "  granudrum run examples/quick-drum.toml --bed bed.txt -o out  # turn the drum\n"
      "Every configuration key is described in docs/config.md; any key can be changed on the\n"
      "command line with --set section.key=value (e.g. --set run.rotations=2)."};
  CLI::App* fill = nullptr;
  CLI::App* run = nullptr;
  CLI::App* fit = nullptr;
  CLI::App* bench = nullptr;
  CLI::App* sweep = nullptr;

  bool quiet = false;
  std::string config_path, bed_path, out_path;
  std::vector<std::string> overrides;
  bool force = false;
  std::string resume_dir, fit_dir;
  double stop_at_rotations = 0.0;
  bench::BenchOptions bench_opts;
  std::string bench_params = "study", bench_json, bench_beds = "bench-beds", bench_peer_bed;
  std::string sweep_file, sweep_out, sweep_part = "1/1", collect_dir;
  std::size_t sweep_jobs = 1;
  int sweep_threads = -1;
  bool sweep_retry = false, sweep_no_plots = false, sweep_list = false;

private:
  // The commands' options, one function each (the constructor calls them in this order).
  void add_fill_command();
  void add_run_command();
  void add_fit_command();
  void add_bench_command();
  void add_sweep_command();
};

} // namespace granudrum
