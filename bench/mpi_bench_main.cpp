// granudrum_mpi_bench: the development driver of the distributed bench (docs/benchmarks.md) —
// `granudrum bench`'s options, run by bench::run_bench_distributed on the ranks of mpirun.
#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/parallel/mpi/distributed_bench.hpp"
#include "granudrum/parallel/mpi/mpi_context.hpp"

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <exception>
#include <string>

int main(int argc, char** argv) {
  using namespace granudrum;
  MpiContext mpi(argc, argv);
  CLI::App app{"time the bench cases over MPI ranks (docs/benchmarks.md); run it under mpirun"};
  bench::BenchOptions options;
  std::string params = "study", json, beds = "bench-beds", peer_bed;
  bool quiet = false;
  app.add_option("--case", options.cases,
                 "case to run (repeatable): drum5k-dry, drum5k-wet, drum50k-dry, drum500k-dry, "
                 "drum1m-wet; default: all but drum500k-dry and drum1m-wet");
  app.add_option("--params", params,
                 "parameter set: study (gamma 5e-5, dt 1e-7) or peer (gamma 5e-6, dt 2e-8)")
      ->check(CLI::IsMember({"study", "peer"}));
  app.add_option("--threads", options.threads, "OpenMP threads per rank (0 = all)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--steps", options.steps, "timed steps per case")->check(CLI::PositiveNumber);
  app.add_option("--warmup", options.warmup, "untimed steps before the timing");
  app.add_option("--repeat", options.repeats, "runs per case from its bed; the median is reported")
      ->check(CLI::PositiveNumber);
  app.add_option("--sample-every", options.sample_every,
                 "a run's per-sample analysis every N steps, timed as 'output' (0 = never)");
  app.add_option("--json", json, "write the results as JSON to this file (rank 0)");
  app.add_option("--beds-dir", beds,
                 "folder where the prepared beds are cached (rank 0 writes it)");
  app.add_option("--peer-bed", peer_bed,
                 "LAMMPS data file of the peers' settled 5k bed (id type diameter density x y z)")
      ->check(CLI::ExistingFile);
  app.add_option("--set", options.overrides,
                 "override a key of the case configuration (repeatable)");
  app.add_flag("-q,--quiet", quiet, "print nothing but the results and errors");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // Every rank parses the same arguments; rank 0 alone prints help and errors.
    return mpi.is_root() ? app.exit(e) : e.get_exit_code();
  }
  options.params = bench::parse_param_set(params);
  options.beds_dir = beds;
  options.peer_bed = peer_bed;
  options.log = [quiet](const std::string& s) { // called on rank 0 only
    if (!quiet)
      std::fprintf(stderr, "%s\n", s.c_str());
  };
  try {
    const auto results =
        bench::run_bench_distributed(mpi.comm(), options, [](const bench::BenchResult& r) {
          std::printf("%s\n", bench::format_result(r).c_str());
          std::fflush(stdout);
        });
    if (mpi.is_root()) {
      std::printf("%s", bench::format_table(results).c_str());
      if (!json.empty())
        write_json_atomic(json, bench::results_json(results, options));
    }
    const bool failed = std::any_of(results.begin(), results.end(),
                                    [](const bench::BenchResult& r) { return !r.error.empty(); });
    if (failed && mpi.is_root())
      std::fprintf(stderr, "granudrum_mpi_bench: error: a case was stopped by the engine (see "
                           "FAILED above)\n");
    return failed ? 1 : 0;
  } catch (const Error& e) {
    // run_bench_distributed throws an Error on every rank alike: rank 0 says it, all stop.
    if (mpi.is_root())
      std::fprintf(stderr, "granudrum_mpi_bench: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    // Anything else may have been thrown on this rank alone: the others could wait forever.
    std::fprintf(stderr, "granudrum_mpi_bench: internal error on rank %d: %s\n", mpi.rank(),
                 e.what());
    MPI_Abort(mpi.comm(), 2);
  }
  return 2;
}
