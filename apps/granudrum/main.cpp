// granudrum command-line program: parses arguments, loads the configuration and calls the
// library; nothing else lives here.
#include "command_line.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sweep/sweep_results.hpp"
#include "granudrum/sweep/sweep_runner.hpp"
#include "granudrum/sweep/sweep_spec.hpp"
#include "harness/bench.hpp"
#include "parallel_launch.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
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
  CommandLine cl;
  if (const std::optional<int> status = cl.parse(argc, argv))
    return *status;

  // On MPI ranks only rank 0 reports; the others print only their own errors.
  ProgressPrinter printer(cl.quiet || rank != 0);
  const auto progress = [&](const Progress& p) { printer(p); };
  const auto log = [&](const std::string& s) {
    if (!cl.quiet && rank == 0)
      std::fprintf(stderr, "%s%s", s.c_str(), s.ends_with('\n') ? "" : "\n");
  };
  try {
    cl.check();
    if (launch->distributed() && (cl.sweep->parsed() || cl.fit->parsed())) {
      if (rank != 0)
        throw PeerStopped("refused on rank 0"); // one message, from rank 0
      throw Error(fmt::format(
          "'granudrum {}' runs on one process; start it without mpirun (a sweep on a cluster: "
          "--part K/N in an array job, docs/sweeps.md)",
          cl.sweep->parsed() ? "sweep" : "fit"));
    }
    if (cl.fit->parsed()) {
      const KineticFit f = fit_outdir(cl.fit_dir);
      if (!f.converged && f.k_plus == 0.0 && f.k_minus == 0.0) {
        // Nothing was fitted (a dry run, too few points): no rates to print, no verdict.
        std::printf("nothing fitted: %s\nwritten to %s/summary.json and fit.json\n",
                    f.message.c_str(), cl.fit_dir.c_str());
        return 0;
      }
      // A converged fit's message may carry notes after "converged" (k- at its bound, R^2 < 0).
      const std::string note =
          f.converged ? (f.message == "converged" ? "" : f.message.substr(11)) : f.message;
      std::printf("k+ = %.6g +- %.3g per rotation\nk- = %.6g +- %.3g per rotation\n"
                  "R^2: N_g %.4f, N_g+ %.4f, N_g- %.4f\npredicted asymptote N_w(1 - k-/k+) = %.6g\n"
                  "fitted from N_r = %.6g after the wetting (N_g = %.6g), %zu samples\n"
                  "granule %s%s%s\nwritten to %s/summary.json and fit.json\n",
                  f.k_plus, f.k_plus_err, f.k_minus, f.k_minus_err, f.r2_size, f.r2_accreted,
                  f.r2_eroded, f.asymptote, f.start_rotations, f.start_size, f.points,
                  f.granule_survives ? "grows (k+ > k-)" : "disappears (k- >= k+)",
                  note.empty() ? "" : "\nnote: ", note.c_str(), cl.fit_dir.c_str());
      return 0;
    }
    if (cl.bench->parsed()) {
      cl.bench_opts.params = bench::parse_param_set(cl.bench_params);
      cl.bench_opts.beds_dir = cl.bench_beds;
      cl.bench_opts.peer_bed = cl.bench_peer_bed;
      cl.bench_opts.log = log;
      std::fflush(stdout);
      const auto print = [](const bench::BenchResult& r) {
        std::printf("%s\n", bench::format_result(r).c_str());
        std::fflush(stdout);
      };
      // On MPI ranks the cases run over the ranks; rank 0 prints and writes.
      const auto results = launch->distributed() ? launch->run_bench(cl.bench_opts, print)
                                                 : bench::run_bench(cl.bench_opts, print);
      if (rank == 0) {
        std::printf("%s", bench::format_table(results).c_str());
        if (!cl.bench_json.empty())
          write_json_atomic(cl.bench_json, bench::results_json(results, cl.bench_opts));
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
    if (cl.sweep->parsed()) {
      if (!cl.collect_dir.empty()) {
        sweep::CollectOptions c;
        c.dir = cl.collect_dir;
        c.tools_dir = tools_dir(argv[0]);
        c.plots = !cl.sweep_no_plots;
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
      if (cl.sweep_list) {
        const sweep::ExpandedSweep e =
            sweep::expand(sweep::load_sweep(cl.sweep_file, cl.overrides));
        const auto [part_k, part_n] = sweep::parse_part(cl.sweep_part);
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
      sweep::SweepOptions o;
      o.sweep_file = cl.sweep_file;
      o.outdir = cl.sweep_out;
      std::error_code ec;
      o.executable = std::filesystem::canonical("/proc/self/exe", ec);
      if (ec)
        throw Error(
            fmt::format("cannot find the granudrum binary (/proc/self/exe): {}", ec.message()));
      o.base_overrides = cl.overrides;
      o.jobs = cl.sweep_jobs;
      if (cl.sweep_threads >= 0)
        o.threads_per_run = cl.sweep_threads;
      std::tie(o.part_k, o.part_n) = sweep::parse_part(cl.sweep_part);
      o.force = cl.force;
      o.retry_failed = cl.sweep_retry;
      o.plots = !cl.sweep_no_plots;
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
    if (cl.run->parsed() && !cl.resume_dir.empty()) {
      RunOptions options;
      options.outdir = cl.resume_dir;
      options.tools_dir = tools_dir(argv[0]);
      options.progress = progress;
      options.log = log;
      options.stop_requested = &stop_requested;
      options.stop_at_rotations = cl.stop_at_rotations;
      options.comm = &processes;
      const RunResult r = resume_drum(options);
      log(fmt::format("{}: {} steps, {:.3f} rotations; results in {}",
                      r.completed ? "done" : "stopped", r.steps, r.simulated_rotations,
                      cl.resume_dir));
      return r.completed ? 0 : 3;
    }
    // On MPI ranks rank 0 reads the inputs (and fills the drum) and the others parse the same text
    // (both formats round-trip exactly): an input error is reported once.
    std::optional<Config> config;
    std::string config_text;
    processes.on_writer([&] {
      config = load_config(cl.config_path, cl.overrides);
      if (processes.ranks() > 1)
        config_text = to_toml(*config);
    });
    processes.broadcast(config_text);
    if (!config)
      config = parse_config(config_text, cl.config_path);
    if (cl.fill->parsed()) {
      processes.on_writer([&] {                  // the fill runs on one process
        check_bed_output(cl.bed_path, cl.force); // before the fill, not after it
        const Bed bed = make_bed(*config, progress, &stop_requested);
        printer.end_line();
        write_bed(cl.bed_path, bed);
        log(fmt::format(
            "bed: {} particles in a drum of d_c = {:.6g} m, L = {:.6g} m; fill level s_f = {:.4f}, "
            "packing fraction {:.4f}; written to {}",
            bed.particles.size(), bed.drum_diameter_m, bed.drum_length_m, bed.fill_level,
            bed.packing_fraction, cl.bed_path));
      });
      return 0;
    }
    const std::vector<std::filesystem::path> inputs = {cl.config_path, cl.bed_path};
    std::optional<Bed> bed;
    std::string bed_text;
    processes.on_writer([&] {
      check_output_folder(cl.out_path, cl.force, inputs);
      if (cl.bed_path.empty()) {
        log(processes.ranks() > 1 ? "no --bed given: filling the drum first (on rank 0)"
                                  : "no --bed given: filling the drum first");
        bed = make_bed(*config, progress, &stop_requested);
        printer.end_line();
        log(fmt::format("bed: fill level s_f = {:.4f}, packing fraction {:.4f}", bed->fill_level,
                        bed->packing_fraction));
      } else {
        bed = read_bed(cl.bed_path);
      }
      if (processes.ranks() > 1)
        bed_text = format_bed(*bed);
    });
    processes.broadcast(bed_text);
    if (!bed)
      bed = parse_bed(bed_text, cl.bed_path.empty() ? "the bed of rank 0" : cl.bed_path);
    RunOptions options;
    options.comm = &processes;
    options.outdir = cl.out_path;
    options.force = cl.force;
    options.inputs = inputs;
    options.bed_name = cl.bed_path.empty() ? std::string("the filled bed") : cl.bed_path;
    options.tools_dir = tools_dir(argv[0]);
    options.progress = progress;
    options.log = log;
    options.stop_requested = &stop_requested;
    options.stop_at_rotations = cl.stop_at_rotations;
    const RunResult r = run_drum(*config, *bed, options);
    if (!r.completed)
      return 3;
    log(fmt::format("done: {} steps, {:.3f} rotations in {:.1f} s ({:.1f} ns per particle-step); "
                    "results in {}{}",
                    r.steps, r.simulated_rotations, r.wall_seconds, r.ns_per_particle_step,
                    cl.out_path,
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
