// granudrum command-line program: parses arguments, loads the configuration and calls the
// library; nothing else lives here.
#include "granudrum/core/error.hpp"
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/bench.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sweep/sweep_results.hpp"
#include "granudrum/sweep/sweep_runner.hpp"
#include "granudrum/sweep/sweep_spec.hpp"
#include "parallel_launch.hpp"

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <iostream>
#include <tuple>
#include <unistd.h>

namespace {

using namespace granudrum;

// The one piece of global state: set by SIGINT/SIGTERM/SIGHUP so that a run stops at the next
// chunk with a checkpoint and a fill within a step (a signal handler can reach nothing else).
std::atomic<bool> stop_requested{false};
extern "C" void request_stop(int) {
  stop_requested.store(true);
}

std::string hms(double s) {
  if (!(s >= 0.0) || s > 1e8)
    return "--:--:--";
  const auto t = static_cast<long>(s);
  return fmt::format("{:02d}:{:02d}:{:02d}", t / 3600, (t / 60) % 60, t % 60);
}

// Progress on stderr: a redrawn bar on a terminal, a plain line every 10 s otherwise.
class ProgressPrinter {
public:
  explicit ProgressPrinter(bool quiet) : quiet_(quiet), tty_(isatty(STDERR_FILENO) != 0) {}
  void operator()(const Progress& p) {
    if (quiet_)
      return;
    const auto now = std::chrono::steady_clock::now();
    if (p.stage == "fill") {
      if (!tty_ && now - last_ < std::chrono::seconds(10))
        return;
      last_ = now;
      std::fprintf(
          stderr,
          "%sfill: t = %.4g s simulated, %g particles inserted, kinetic energy %.3g J/particle%s",
          tty_ ? "\r\033[K" : "", p.done, p.total, p.eta_s, tty_ ? "" : "\n");
      return;
    }
    const bool final = p.done >= p.total;
    if (!tty_ && !final && now - last_ < std::chrono::seconds(10))
      return;
    last_ = now;
    const double frac = p.total > 0 ? std::min(1.0, p.done / p.total) : 0.0;
    if (tty_) {
      const int width = 30, filled = static_cast<int>(frac * width);
      std::fprintf(stderr, "\r\033[K[%s%s] %6.2f/%g rotations  %.3g rot/h  ETA %s",
                   std::string(filled, '#').c_str(), std::string(width - filled, ' ').c_str(),
                   p.done, p.total, p.rate_per_hour, hms(p.eta_s).c_str());
      if (final)
        std::fputc('\n', stderr);
    } else {
      std::fprintf(stderr, "run: %.3f/%g rotations (%.1f%%), %.3g rotations/hour, ETA %s\n", p.done,
                   p.total, 100.0 * frac, p.rate_per_hour, hms(p.eta_s).c_str());
    }
  }
  void end_line() {
    if (tty_ && !quiet_)
      std::fputc('\n', stderr);
  }

private:
  bool quiet_, tty_;
  std::chrono::steady_clock::time_point last_{};
};

std::filesystem::path tools_dir(const char* argv0) {
  if (const char* env = std::getenv("GRANUDRUM_TOOLS"))
    return env;
  std::error_code ec;
  const auto exe = std::filesystem::canonical("/proc/self/exe", ec);
  for (const auto& candidate :
       {exe.parent_path() / "../share/granudrum/tools", exe.parent_path() / "../tools",
        exe.parent_path() / "../../tools", std::filesystem::path(GRANUDRUM_SOURCE_DIR) / "tools"}) {
    if (std::filesystem::exists(candidate / "plot_drum.py", ec))
      return candidate;
  }
  (void)argv0;
  return {};
}

} // namespace

int main(int argc, char** argv) {
  // First: MPI_Init (under an MPI launcher) may take its own arguments out of argv.
  std::optional<ParallelLaunch> launch;
  try {
    launch.emplace(argc, argv);
  } catch (const granudrum::Error& e) {
    std::fprintf(stderr, "granudrum: error: %s\n", e.what());
    return 1;
  }
  const int rank = launch->rank();
  RunComm& processes = launch->run_comm();
  CLI::App app{
      "granudrum " GRANUDRUM_VERSION " - DEM simulation of wet granulation in a rotating drum.\n\n"
      "Typical use:\n"
      "  granudrum fill examples/quick-drum.toml -o bed.txt        # pour and settle a bed\n"
      "  granudrum run examples/quick-drum.toml --bed bed.txt -o out  # turn the drum\n"
      "Every configuration key is described in docs/config.md; any key can be changed on the\n"
      "command line with --set section.key=value (e.g. --set run.rotations=2)."};
  app.set_version_flag("--version", "granudrum " GRANUDRUM_VERSION);
  app.require_subcommand(1);
  // Options of the program (-q) are taken after the command too: granudrum run ... -q.
  app.fallthrough();
  bool quiet = false;
  app.add_flag("-q,--quiet", quiet, "print nothing but errors");

  std::string config_path, bed_path, out_path;
  std::vector<std::string> overrides;
  bool force = false;

  auto* fill =
      app.add_subcommand("fill", "pour the particles into the still drum and save the settled bed");
  fill->add_option("config", config_path, "configuration file (TOML)")
      ->required()
      ->check(CLI::ExistingFile);
  fill->add_option("-o,--output", bed_path, "bed file to write")->required();
  fill->add_option("--set", overrides,
                   "override a configuration key: section.key=value (repeatable)");
  fill->add_flag("--force", force, "overwrite an existing bed file");

  std::string resume_dir, fit_dir;
  auto* run =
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
  double stop_at_rotations = 0.0;
  run->add_option(
      "--stop-at-rotations", stop_at_rotations,
      "stop with a checkpoint at the first sample at or after N_r rotations (exit status 3; "
      "continue with --resume)");

  auto* fit =
      app.add_subcommand("fit", "fit the kinetic model of granule growth to a run's time series");
  fit->add_option("outdir", fit_dir, "output folder of a granulation run")
      ->required()
      ->check(CLI::ExistingDirectory);

  bench::BenchOptions bench_opts;
  std::string bench_params = "study", bench_json, bench_beds = "bench-beds", bench_peer_bed;
  auto* bench_cmd = app.add_subcommand(
      "bench", "time fixed drum cases from prepared settled beds (docs/benchmarks.md)");
  bench_cmd->add_option(
      "--case", bench_opts.cases,
      "case to run (repeatable): drum5k-dry, drum5k-wet, drum50k-dry, drum500k-dry, drum1m-wet; "
      "default: all but drum500k-dry and drum1m-wet");
  bench_cmd
      ->add_option("--params", bench_params,
                   "parameter set: study (gamma 5e-5, dt 1e-7) or peer (gamma 5e-6, dt 2e-8)")
      ->check(CLI::IsMember({"study", "peer"}));
  bench_cmd->add_option("--threads", bench_opts.threads, "OpenMP threads (0 = all)")
      ->check(CLI::Range(0, 1 << 20));
  bench_cmd->add_option("--steps", bench_opts.steps, "timed steps per case")
      ->check(CLI::Range(1, 1 << 30));
  bench_cmd->add_option("--warmup", bench_opts.warmup, "untimed steps before the timing");
  bench_cmd
      ->add_option("--repeat", bench_opts.repeats,
                   "runs per case from its bed; the median is reported")
      ->check(CLI::Range(1, 1 << 30));
  bench_cmd->add_option("--sample-every", bench_opts.sample_every,
                        "a run's per-sample analysis every N steps, timed as 'output' (0 = never)");
  bench_cmd->add_option("--json", bench_json, "write the results as JSON to this file");
  bench_cmd->add_option("--beds-dir", bench_beds, "folder where the prepared beds are cached");
  bench_cmd
      ->add_option("--peer-bed", bench_peer_bed,
                   "LAMMPS data file of the peers' settled 5k bed (id type diameter density x y z, "
                   "centred on z); "
                   "type-2 particles are the wet ones")
      ->check(CLI::ExistingFile);
  bench_cmd->add_option("--set", bench_opts.overrides,
                        "override a key of the case configuration (repeatable)");

  std::string sweep_file, sweep_out, sweep_part = "1/1", collect_dir;
  std::size_t sweep_jobs = 1;
  int sweep_threads = -1;
  bool sweep_retry = false, sweep_no_plots = false, sweep_list = false;
  auto* sweep_cmd = app.add_subcommand(
      "sweep",
      "run a parameter study: a grid of configurations, several beds per point, N runs at once, "
      "resumable (docs/sweeps.md)");
  sweep_cmd->add_option("sweep", sweep_file, "sweep file (TOML): base configuration, [grid], beds")
      ->check(CLI::ExistingFile);
  sweep_cmd->add_option("-o,--output", sweep_out,
                        "sweep folder (a rerun of the same sweep resumes it)");
  sweep_cmd->add_option("-j,--jobs", sweep_jobs, "runs at once on this machine")
      ->check(CLI::Range(1, 1 << 30));
  sweep_cmd->add_option("--part", sweep_part,
                        "run only part K of N of the runs (array jobs; then --collect)");
  sweep_cmd->add_option("--set", overrides,
                        "override a key of the base configuration: section.key=value (repeatable)");
  sweep_cmd
      ->add_option("--threads-per-run", sweep_threads,
                   "run.threads of each run (default: 1 with -j > 1, else the configuration's)")
      ->check(CLI::Range(0, 1 << 20));
  sweep_cmd->add_flag("--force", force, "use a folder that holds other files or another sweep");
  sweep_cmd->add_flag("--retry-failed", sweep_retry, "run the runs that failed before again");
  sweep_cmd->add_flag("--no-plots", sweep_no_plots, "write the tables but no plots");
  sweep_cmd->add_flag("--list", sweep_list,
                      "check the sweep file and print its runs (of --part K/N); run nothing");
  sweep_cmd
      ->add_option("--collect", collect_dir,
                   "rebuild results.csv, points.csv and the plots of a sweep folder from its runs "
                   "(no SWEEP, -o)")
      ->check(CLI::ExistingDirectory);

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

  // On MPI ranks only rank 0 reports; the others print only their own errors.
  ProgressPrinter printer(quiet || rank != 0);
  const auto progress = [&](const Progress& p) { printer(p); };
  const auto log = [&](const std::string& s) {
    if (!quiet && rank == 0)
      std::fprintf(stderr, "%s%s", s.c_str(), s.ends_with('\n') ? "" : "\n");
  };
  try {
    if (launch->distributed() && (sweep_cmd->parsed() || fit->parsed())) {
      if (rank != 0)
        throw PeerStopped("refused on rank 0"); // one message, from rank 0
      throw Error(fmt::format(
          "'granudrum {}' runs on one process; start it without mpirun (a sweep on a cluster: "
          "--part K/N in an array job, docs/sweeps.md)",
          sweep_cmd->parsed() ? "sweep" : "fit"));
    }
    if (fit->parsed()) {
      const KineticFit f = fit_outdir(fit_dir);
      if (!f.converged && f.k_plus == 0.0 && f.k_minus == 0.0) {
        // Nothing was fitted (a dry run, too few points): no rates to print, no verdict.
        std::printf("nothing fitted: %s\nwritten to %s/summary.json and fit.json\n",
                    f.message.c_str(), fit_dir.c_str());
        return 0;
      }
      std::printf(
          "k+ = %.6g +- %.3g per rotation\nk- = %.6g +- %.3g per rotation\n"
          "R^2: N_g %.4f, N_g+ %.4f, N_g- %.4f\npredicted asymptote N_w(1 - k-/k+) = %.6g\n"
          "granule %s%s%s\nwritten to %s/summary.json and fit.json\n",
          f.k_plus, f.k_plus_err, f.k_minus, f.k_minus_err, f.r2_size, f.r2_accreted, f.r2_eroded,
          f.asymptote, f.granule_survives ? "grows (k+ > k-)" : "disappears (k- >= k+)",
          f.converged ? "" : "\nnote: ", f.converged ? "" : f.message.c_str(), fit_dir.c_str());
      return 0;
    }
    if (bench_cmd->parsed()) {
      bench_opts.params = bench::parse_param_set(bench_params);
      bench_opts.beds_dir = bench_beds;
      bench_opts.peer_bed = bench_peer_bed;
      bench_opts.log = log;
      std::fflush(stdout);
      const auto print = [](const bench::BenchResult& r) {
        std::printf("%s\n", bench::format_result(r).c_str());
        std::fflush(stdout);
      };
      // On MPI ranks the cases run over the ranks; rank 0 prints and writes.
      const auto results = launch->distributed() ? launch->run_bench(bench_opts, print)
                                                 : bench::run_bench(bench_opts, print);
      if (rank == 0) {
        std::printf("%s", bench::format_table(results).c_str());
        if (!bench_json.empty())
          write_json_atomic(bench_json, bench::results_json(results, bench_opts));
      }
      const bool failed = std::any_of(results.begin(), results.end(),
                                      [](const auto& r) { return !r.error.empty(); });
      if (failed && rank == 0)
        std::fprintf(
            stderr,
            "granudrum: error: a bench case was stopped by the engine (see FAILED above)\n");
      return failed ? 1 : 0;
    }
    // Every stop request is honoured: a closed terminal (SIGHUP) too, with a checkpoint.
    for (int sig : {SIGINT, SIGTERM, SIGHUP})
      std::signal(sig, request_stop);
    if (sweep_cmd->parsed()) {
      if (!collect_dir.empty()) {
        if (!sweep_file.empty() || !sweep_out.empty()) {
          throw Error("--collect DIR reads the sweep folder alone; give no SWEEP file or -o");
        }
        sweep::CollectOptions c;
        c.dir = collect_dir;
        c.tools_dir = tools_dir(argv[0]);
        c.plots = !sweep_no_plots;
        c.log = log;
        const sweep::SweepTables t = sweep::collect(c);
        if (t.done < t.runs) {
          std::fprintf(
              stderr,
              "granudrum: error: %zu of %zu runs are not done (%zu failed, %zu unfinished, %zu not "
              "started); the tables hold the others\n",
              t.runs - t.done, t.runs, t.failed, t.unfinished, t.not_started);
          return 1;
        }
        return 0;
      }
      if (sweep_file.empty())
        throw Error("give a sweep file (granudrum sweep SWEEP.toml -o DIR), or --collect DIR");
      if (sweep_list) {
        const sweep::ExpandedSweep e = sweep::expand(sweep::load_sweep(sweep_file, overrides));
        const auto [part_k, part_n] = sweep::parse_part(sweep_part);
        const auto mine = sweep::part_runs(e, part_k, part_n);
        std::printf("%zu points x %zu beds = %zu runs; part %zu/%zu has %zu\n", e.points.size(),
                    e.spec.beds, e.runs.size(), part_k, part_n, mine.size());
        for (std::size_t i : mine) {
          const auto& r = e.runs[i];
          std::string values;
          for (const auto& o : r.overrides)
            values += " " + o;
          std::printf("%4zu  %s  %s %s\n", r.index, r.id.c_str(), r.bed_id.c_str(), values.c_str());
        }
        return 0;
      }
      if (sweep_out.empty())
        throw Error("give the sweep folder with -o DIR");
      sweep::SweepOptions o;
      o.sweep_file = sweep_file;
      o.outdir = sweep_out;
      std::error_code ec;
      o.executable = std::filesystem::canonical("/proc/self/exe", ec);
      if (ec)
        throw Error(
            fmt::format("cannot find the granudrum binary (/proc/self/exe): {}", ec.message()));
      o.base_overrides = overrides;
      o.jobs = sweep_jobs;
      if (sweep_threads >= 0)
        o.threads_per_run = sweep_threads;
      std::tie(o.part_k, o.part_n) = sweep::parse_part(sweep_part);
      o.force = force;
      o.retry_failed = sweep_retry;
      o.plots = !sweep_no_plots;
      o.tools_dir = tools_dir(argv[0]);
      o.stop_requested = &stop_requested;
      o.log = log;
      const sweep::SweepOutcome r = sweep::run_sweep(o);
      for (const auto& p : r.problems)
        std::fprintf(stderr, "granudrum: %s\n", p.c_str());
      log(fmt::format("sweep: {} of {} runs done ({} before this call), {} failed, {} unfinished{}",
                      r.done, r.runs, r.already_done, r.failed, r.unfinished,
                      r.stopped ? "; stopped on request, rerun to resume" : ""));
      if (r.stopped)
        return 3;
      return r.done == r.runs ? 0 : 1;
    }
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
      RunOptions options;
      options.outdir = resume_dir;
      options.tools_dir = tools_dir(argv[0]);
      options.progress = progress;
      options.log = log;
      options.stop_requested = &stop_requested;
      options.stop_at_rotations = stop_at_rotations;
      options.comm = &processes;
      const RunResult r = resume_drum(options);
      log(fmt::format("{}: {} steps, {:.3f} rotations; results in {}",
                      r.completed ? "done" : "stopped", r.steps, r.simulated_rotations,
                      resume_dir));
      return r.completed ? 0 : 3;
    }
    if (config_path.empty())
      throw Error("give a configuration file (granudrum run CONFIG -o OUTDIR), or --resume OUTDIR");
    if (run->parsed() && out_path.empty())
      throw Error("give the output folder with -o OUTDIR");
    // On MPI ranks rank 0 reads the inputs (and fills the drum) and the others parse the same text
    // (both formats round-trip exactly): an input error is reported once.
    std::optional<Config> config;
    std::string config_text;
    processes.on_writer([&] {
      config = load_config(config_path, overrides);
      if (processes.ranks() > 1)
        config_text = to_toml(*config);
    });
    processes.broadcast(config_text);
    if (!config)
      config = parse_config(config_text, config_path);
    if (fill->parsed()) {
      processes.on_writer([&] {            // the fill runs on one process
        check_bed_output(bed_path, force); // before the fill, not after it
        const Bed bed = make_bed(*config, progress, &stop_requested);
        printer.end_line();
        write_bed(bed_path, bed);
        log(fmt::format(
            "bed: {} particles in a drum of d_c = {:.6g} m, L = {:.6g} m; fill level s_f = {:.4f}, "
            "packing fraction {:.4f}; written to {}",
            bed.particles.size(), bed.drum_diameter_m, bed.drum_length_m, bed.fill_level,
            bed.packing_fraction, bed_path));
      });
      return 0;
    }
    const std::vector<std::filesystem::path> inputs = {config_path, bed_path};
    std::optional<Bed> bed;
    std::string bed_text;
    processes.on_writer([&] {
      check_output_folder(out_path, force, inputs);
      if (bed_path.empty()) {
        log(processes.ranks() > 1 ? "no --bed given: filling the drum first (on rank 0)"
                                  : "no --bed given: filling the drum first");
        bed = make_bed(*config, progress, &stop_requested);
        printer.end_line();
        log(fmt::format("bed: fill level s_f = {:.4f}, packing fraction {:.4f}", bed->fill_level,
                        bed->packing_fraction));
      } else {
        bed = read_bed(bed_path);
      }
      if (processes.ranks() > 1)
        bed_text = format_bed(*bed);
    });
    processes.broadcast(bed_text);
    if (!bed)
      bed = parse_bed(bed_text, bed_path.empty() ? "the bed of rank 0" : bed_path);
    RunOptions options;
    options.comm = &processes;
    options.outdir = out_path;
    options.force = force;
    options.inputs = inputs;
    options.bed_name = bed_path.empty() ? std::string("the filled bed") : bed_path;
    options.tools_dir = tools_dir(argv[0]);
    options.progress = progress;
    options.log = log;
    options.stop_requested = &stop_requested;
    options.stop_at_rotations = stop_at_rotations;
    const RunResult r = run_drum(*config, *bed, options);
    if (!r.completed)
      return 3;
    log(fmt::format("done: {} steps, {:.3f} rotations in {:.1f} s ({:.1f} ns per particle-step); "
                    "results in {}{}",
                    r.steps, r.simulated_rotations, r.wall_seconds, r.ns_per_particle_step,
                    out_path,
                    r.picture_written ? " (pictures: cross_section.png and others)" : ""));
    return 0;
  } catch (const granudrum::FillStopped& e) {
    printer.end_line();
    if (rank == 0)
      std::fprintf(stderr, "granudrum: stopped: %s\n", e.what());
    return 3;
  } catch (const granudrum::PeerStopped&) {
    return 1; // rank 0 stopped the run and said why
  } catch (const granudrum::Error& e) {
    printer.end_line();
    if (rank != 0)
      std::fprintf(stderr, "granudrum: rank %d: error: %s\n", rank, e.what());
    else
      std::fprintf(stderr, "granudrum: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "granudrum: internal error: %s\n", e.what());
    return 2;
  }
}
