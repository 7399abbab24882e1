// granudrum command-line program: parses arguments, loads the configuration and calls the
// library; nothing else lives here. Each command is one function below, main picks it.
#include "command_line.hpp"
#include "granudrum/app/progress_printer.hpp"
#include "granudrum/app/run_inputs.hpp"
#include "granudrum/app/tools_dir.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sweep/sweep_results.hpp"
#include "granudrum/sweep/sweep_runner.hpp"
#include "granudrum/sweep/sweep_spec.hpp"
#include "harness/bench.hpp"
#include "parallel_launch.hpp"

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <string>
#include <tuple>

namespace {

using namespace granudrum;

// The one piece of global state: set by SIGINT/SIGTERM/SIGHUP so that a run stops at the next
// chunk with a checkpoint and a fill within a step (a signal handler can reach nothing else).
std::atomic<bool> stop_requested{false};
extern "C" void request_stop(int) {
  stop_requested.store(true);
}

using Log = std::function<void(const std::string&)>;

// What every command may use: the command line, the processes, the progress and the notices.
struct Context {
  CommandLine& cl;
  ParallelLaunch& launch;
  ProgressPrinter& printer;
  ProgressCallback progress;
  Log log;
  FillHooks fill_hooks() const {
    return {progress, [this] { printer.end_line(); }, log, &stop_requested};
  }
};

std::filesystem::path tools_dir() {
  return find_tools_dir(GRANUDRUM_SOURCE_DIR);
}

// `granudrum sweep` and `granudrum fit` refuse MPI ranks, with one message from rank 0.
void refuse_distributed(const Context& x) {
  if (!x.launch.distributed() || !(x.cl.sweep->parsed() || x.cl.fit->parsed()))
    return;
  if (x.launch.rank() != 0)
    throw PeerStopped("refused on rank 0"); // one message, from rank 0
  throw Error(fmt::format(
      "'granudrum {}' runs on one process; start it without mpirun (a sweep on a cluster: "
      "--part K/N in an array job, docs/sweeps.md)",
      x.cl.sweep->parsed() ? "sweep" : "fit"));
}

int fit_command(const CommandLine& cl) {
  const KineticFit f = fit_outdir(cl.fit_dir);
  if (!f.converged && f.k_plus == 0.0 && f.k_minus == 0.0) {
    // Nothing was fitted (a dry run, too few points): no rates to print, no verdict.
    std::printf("nothing fitted: %s\nwritten to %s/summary.json and fit.json\n", f.message.c_str(),
                cl.fit_dir.c_str());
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

int bench_command(const Context& x) {
  CommandLine& cl = x.cl;
  cl.bench_opts.params = bench::parse_param_set(cl.bench_params);
  cl.bench_opts.beds_dir = cl.bench_beds;
  cl.bench_opts.peer_bed = cl.bench_peer_bed;
  cl.bench_opts.log = x.log;
  std::fflush(stdout);
  const auto print = [](const bench::BenchResult& r) {
    std::printf("%s\n", bench::format_result(r).c_str());
    std::fflush(stdout);
  };
  // On MPI ranks the cases run over the ranks; rank 0 prints and writes.
  const bool distributed = x.launch.distributed();
  const auto results = distributed ? x.launch.run_bench(cl.bench_opts, print)
                                   : bench::run_bench(cl.bench_opts, print);
  const bool root = x.launch.rank() == 0;
  if (root) {
    std::printf("%s", bench::format_table(results).c_str());
    if (!cl.bench_json.empty())
      write_json_atomic(cl.bench_json, bench::results_json(results, cl.bench_opts));
  }
  const bool failed =
      std::any_of(results.begin(), results.end(), [](const auto& r) { return !r.error.empty(); });
  if (failed && root)
    std::fprintf(stderr,
                 "granudrum: error: a bench case was stopped by the engine (see FAILED above)\n");
  return failed ? 1 : 0;
}

int sweep_collect_command(const Context& x) {
  sweep::CollectOptions c;
  c.dir = x.cl.collect_dir;
  c.tools_dir = tools_dir();
  c.plots = !x.cl.sweep_no_plots;
  c.log = x.log;
  const sweep::SweepTables t = sweep::collect(c);
  if (t.done < t.runs) {
    std::fprintf(stderr,
                 "granudrum: error: %zu of %zu runs are not done (%zu failed, %zu unfinished, %zu "
                 "not started); the tables hold the others\n",
                 t.runs - t.done, t.runs, t.failed, t.unfinished, t.not_started);
    return 1;
  }
  return 0;
}

int sweep_list_command(const CommandLine& cl) {
  const sweep::ExpandedSweep e = sweep::expand(sweep::load_sweep(cl.sweep_file, cl.overrides));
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

int sweep_command(const Context& x) {
  const CommandLine& cl = x.cl;
  if (!cl.collect_dir.empty())
    return sweep_collect_command(x);
  if (cl.sweep_list)
    return sweep_list_command(cl);
  sweep::SweepOptions o;
  o.sweep_file = cl.sweep_file;
  o.outdir = cl.sweep_out;
  std::error_code ec;
  o.executable = std::filesystem::canonical("/proc/self/exe", ec);
  if (ec)
    throw Error(fmt::format("cannot find the granudrum binary (/proc/self/exe): {}", ec.message()));
  o.base_overrides = cl.overrides;
  o.jobs = cl.sweep_jobs;
  if (cl.sweep_threads >= 0)
    o.threads_per_run = cl.sweep_threads;
  std::tie(o.part_k, o.part_n) = sweep::parse_part(cl.sweep_part);
  o.force = cl.force;
  o.retry_failed = cl.sweep_retry;
  o.plots = !cl.sweep_no_plots;
  o.tools_dir = tools_dir();
  o.stop_requested = &stop_requested;
  o.log = x.log;
  const sweep::SweepOutcome r = sweep::run_sweep(o);
  for (const auto& p : r.problems)
    std::fprintf(stderr, "granudrum: %s\n", p.c_str());
  x.log(fmt::format("sweep: {} of {} runs done ({} before this call), {} failed, {} unfinished{}",
                    r.done, r.runs, r.already_done, r.failed, r.unfinished,
                    r.stopped ? "; stopped on request, rerun to resume" : ""));
  if (r.stopped)
    return 3;
  return r.done == r.runs ? 0 : 1;
}

// The options every run and resumed run shares.
RunOptions run_options(const Context& x) {
  RunOptions options;
  options.comm = &x.launch.run_comm();
  options.tools_dir = tools_dir();
  options.progress = x.progress;
  options.log = x.log;
  options.stop_requested = &stop_requested;
  options.stop_at_rotations = x.cl.stop_at_rotations;
  return options;
}

int resume_command(const Context& x) {
  RunOptions options = run_options(x);
  options.outdir = x.cl.resume_dir;
  const RunResult r = resume_drum(options);
  x.log(fmt::format("{}: {} steps, {:.3f} rotations; results in {}",
                    r.completed ? "done" : "stopped", r.steps, r.simulated_rotations,
                    x.cl.resume_dir));
  return r.completed ? 0 : 3;
}

// `granudrum fill`, and `granudrum run` with a fresh start (the bed read, or filled first).
int fill_or_run_command(const Context& x) {
  const CommandLine& cl = x.cl;
  RunComm& processes = x.launch.run_comm();
  const Config config = load_config_everywhere(processes, cl.config_path, cl.overrides);
  if (cl.fill->parsed()) {
    fill_to_file(processes, config, cl.bed_path, cl.force, x.fill_hooks());
    return 0;
  }
  RunStart start;
  start.out_path = cl.out_path;
  start.force = cl.force;
  start.inputs = {cl.config_path, cl.bed_path};
  start.bed_path = cl.bed_path;
  const Bed bed = run_bed_everywhere(processes, config, start, x.fill_hooks());
  RunOptions options = run_options(x);
  options.outdir = cl.out_path;
  options.force = cl.force;
  options.inputs = start.inputs;
  options.bed_name = cl.bed_path.empty() ? std::string("the filled bed") : cl.bed_path;
  const RunResult r = run_drum(config, bed, options);
  if (!r.completed)
    return 3;
  x.log(fmt::format("done: {} steps, {:.3f} rotations in {:.1f} s ({:.1f} ns per particle-step); "
                    "results in {}{}",
                    r.steps, r.simulated_rotations, r.wall_seconds, r.ns_per_particle_step,
                    cl.out_path,
                    r.picture_written ? " (pictures: cross_section.png and others)" : ""));
  return 0;
}

int dispatch(const Context& x) {
  x.cl.check();
  refuse_distributed(x);
  if (x.cl.fit->parsed())
    return fit_command(x.cl);
  if (x.cl.bench->parsed())
    return bench_command(x);
  // Every stop request is honoured: a closed terminal (SIGHUP) too, with a checkpoint.
  for (int sig : {SIGINT, SIGTERM, SIGHUP})
    std::signal(sig, request_stop);
  if (x.cl.sweep->parsed())
    return sweep_command(x);
  if (x.cl.run->parsed() && !x.cl.resume_dir.empty())
    return resume_command(x);
  return fill_or_run_command(x);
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
  CommandLine cl;
  if (const std::optional<int> status = cl.parse(argc, argv))
    return *status;

  // On MPI ranks only rank 0 reports; the others print only their own errors.
  ProgressPrinter printer = ProgressPrinter::on_stderr(cl.quiet || rank != 0);
  const Context context{cl, *launch, printer, [&](const Progress& p) { printer(p); },
                        [&](const std::string& s) {
                          if (!cl.quiet && rank == 0)
                            std::fprintf(stderr, "%s%s", s.c_str(), s.ends_with('\n') ? "" : "\n");
                        }};
  try {
    return dispatch(context);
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
