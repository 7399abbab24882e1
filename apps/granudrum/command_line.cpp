// The command line of the granudrum program (command_line.hpp).
#include "command_line.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/core/source_id.hpp"
#include "granudrum/sweep/sweep_spec.hpp"

#include <algorithm>
#include <cstdio>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace granudrum {

CommandLine::CommandLine() {
  app.set_version_flag("--version",
                       std::string("granudrum " GRANUDRUM_VERSION " (commit ") + source_id() + ")");
  app.require_subcommand(1);
  // Options of the program (-q) are taken after the command too: granudrum run ... -q.
  app.fallthrough();
  app.add_flag("-q,--quiet", quiet, "print nothing but errors");
  add_fill_command();
  add_run_command();
  add_fit_command();
  add_bench_command();
  add_sweep_command();
}

void CommandLine::add_fill_command() {
  fill =
      app.add_subcommand("fill", "pour the particles into the still drum and save the settled bed");
  fill->add_option("config", config_path, "configuration file (TOML)")
      ->required()
      ->check(CLI::ExistingFile);
  fill->add_option("-o,--output", bed_path, "bed file to write")->required();
  fill->add_option("--set", overrides,
                   "override a configuration key: section.key=value (repeatable)");
  fill->add_flag("--force", force, "overwrite an existing bed file");
}

void CommandLine::add_run_command() {
  run =
      app.add_subcommand("run", "turn the drum with a bed (filled first when --bed is not given)");
  run->add_option("config", config_path, "configuration file (TOML)")->check(CLI::ExistingFile);
  run->add_option("--bed", bed_path, "settled bed from 'granudrum fill'")->check(CLI::ExistingFile);
  run->add_option("-o,--output", out_path, "output folder (must not exist unless --force)");
  run->add_option("--set", overrides,
                  "override a configuration key: section.key=value (repeatable)");
  run->add_flag("--force", force, "replace an existing output folder");
  run->add_option(
         "--resume", resume_dir,
         "continue the run in this output folder from its last checkpoint (no CONFIG needed)")
      ->check(CLI::ExistingDirectory);
  run->add_option(
      "--stop-at-rotations", stop_at_rotations,
      "stop with a checkpoint at the first sample at or after N_r rotations (exit status 3; "
      "continue with --resume)");
}

void CommandLine::add_fit_command() {
  fit = app.add_subcommand("fit", "fit the kinetic model of granule growth to a run's time series");
  fit->add_option("outdir", fit_dir, "output folder of a granulation run")
      ->required()
      ->check(CLI::ExistingDirectory);
}

void CommandLine::add_bench_command() {
  bench = app.add_subcommand(
      "bench", "time fixed drum cases from prepared settled beds (docs/benchmarks.md)");
  bench->add_option(
      "--case", bench_opts.cases,
      "case to run (repeatable): drum5k-dry, drum5k-wet, drum50k-dry, drum500k-dry, drum1m-wet; "
      "default: all but drum500k-dry and drum1m-wet");
  bench
      ->add_option("--params", bench_params,
                   "parameter set: study (gamma 5e-5, dt 1e-7) or peer (gamma 5e-6, dt 2e-8)")
      ->check(CLI::IsMember({"study", "peer"}));
  bench->add_option("--threads", bench_opts.threads, "OpenMP threads (0 = all)")
      ->check(CLI::Range(0, 1 << 20));
  bench->add_option("--steps", bench_opts.steps, "timed steps per case")
      ->check(CLI::Range(1, 1 << 30));
  bench->add_option("--warmup", bench_opts.warmup, "untimed steps before the timing");
  bench
      ->add_option("--repeat", bench_opts.repeats,
                   "runs per case from its bed; the median is reported")
      ->check(CLI::Range(1, 1 << 30));
  bench->add_option("--sample-every", bench_opts.sample_every,
                    "a run's per-sample analysis every N steps, timed as 'output' (0 = never)");
  bench->add_option("--json", bench_json, "write the results as JSON to this file");
  bench->add_option("--beds-dir", bench_beds, "folder where the prepared beds are cached");
  bench
      ->add_option("--peer-bed", bench_peer_bed,
                   "LAMMPS data file of the peers' settled 5k bed (id type diameter density x y z, "
                   "centred on z); "
                   "type-2 particles are the wet ones")
      ->check(CLI::ExistingFile);
  bench->add_option("--set", bench_opts.overrides,
                    "override a key of the case configuration (repeatable)");
}

void CommandLine::add_sweep_command() {
  sweep = app.add_subcommand(
      "sweep",
      "run a parameter study: a grid of configurations, several beds per point, N runs at once, "
      "resumable (docs/sweeps.md)");
  sweep->add_option("sweep", sweep_file, "sweep file (TOML): base configuration, [grid], beds")
      ->check(CLI::ExistingFile);
  sweep->add_option("-o,--output", sweep_out,
                    "sweep folder (a rerun of the same sweep resumes it)");
  sweep->add_option("-j,--jobs", sweep_jobs, "runs at once on this machine")
      ->check(CLI::Range(1, 1 << 30));
  sweep->add_option("--part", sweep_part,
                    "run only part K of N of the runs (array jobs; then --collect)");
  sweep->add_option("--set", overrides,
                    "override a key of the base configuration: section.key=value (repeatable)");
  sweep
      ->add_option("--threads-per-run", sweep_threads,
                   "run.threads of each run (default: 1 with -j > 1, else the configuration's)")
      ->check(CLI::Range(0, 1 << 20));
  sweep->add_flag("--force", force, "use a folder that holds other files or another sweep");
  sweep->add_flag("--retry-failed", sweep_retry, "run the runs that failed before again");
  sweep->add_flag("--no-plots", sweep_no_plots, "write the tables but no plots");
  sweep->add_flag("--list", sweep_list,
                  "check the sweep file and print its runs (of --part K/N); run nothing");
  sweep
      ->add_option("--collect", collect_dir,
                   "rebuild results.csv, points.csv and the plots of a sweep folder from its runs "
                   "(no SWEEP, -o)")
      ->check(CLI::ExistingDirectory);
}

std::optional<int> CommandLine::parse(int argc, const char* const* argv) {
  // Every command-line error is a user error, exit status 1 (CLI11's own codes are 100 and up),
  // and names the command when it is not one.
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0)
      return app.exit(e); // --help, --version
    std::string what = e.what();
    const std::vector<std::string> commands = {"fill", "run", "fit", "bench", "sweep"};
    if (argc > 1 && argv[1][0] != '-' &&
        std::find(commands.begin(), commands.end(), argv[1]) == commands.end()) {
      what = fmt::format("'{}' is not a command; the commands are fill, run, fit, bench and sweep",
                         argv[1]);
    }
    std::fprintf(stderr,
                 "granudrum: error: %s\nrun 'granudrum --help' or 'granudrum COMMAND --help' for "
                 "the usage\n",
                 what.c_str());
    return 1;
  }
  return std::nullopt;
}

void CommandLine::check() const {
  if (sweep->parsed()) {
    if (!collect_dir.empty()) {
      if (!sweep_file.empty() || !sweep_out.empty())
        throw Error("--collect DIR reads the sweep folder alone; give no SWEEP file or -o");
      return;
    }
    if (sweep_file.empty())
      throw Error("give a sweep file (granudrum sweep SWEEP.toml -o DIR), or --collect DIR");
    (void)sweep::parse_part(sweep_part);
    if (!sweep_list && sweep_out.empty())
      throw Error("give the sweep folder with -o DIR");
    return;
  }
  if (!run->parsed() && !fill->parsed())
    return;
  if (run->parsed() && run->count("--stop-at-rotations") > 0 && !(stop_at_rotations > 0.0)) {
    throw Error(fmt::format(
        "--stop-at-rotations {} is not a number of rotations after the start; give N_r > 0",
        stop_at_rotations));
  }
  if (run->parsed() && !resume_dir.empty()) {
    if (!config_path.empty() || !bed_path.empty() || !overrides.empty()) {
      throw Error("--resume continues a run with its own saved configuration; give no CONFIG, "
                  "--bed or --set");
    }
    if (!out_path.empty() || force) {
      throw Error(fmt::format(
          "--resume continues the run in its own folder '{}'; give no -o or --force (to "
          "start again elsewhere: granudrum run {}/config.toml --bed {}/bed.txt -o NEW)",
          resume_dir, resume_dir, resume_dir));
    }
    return;
  }
  if (config_path.empty())
    throw Error("give a configuration file (granudrum run CONFIG -o OUTDIR), or --resume OUTDIR");
  if (run->parsed() && out_path.empty())
    throw Error("give the output folder with -o OUTDIR");
}

} // namespace granudrum
