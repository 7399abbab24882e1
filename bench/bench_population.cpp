// The cost of following a granule population (granulation.mode = "population",
// docs/population.md): the same drum run, from the same bed and configuration, with the analysis
// (the bridges gathered, the granules and events, granules.csv, events.csv, granule_psd.csv and
// population.json) and without it (RunOptions::follow_population = false: the same wetting,
// spray and drops, the same physics step for step).
//
//   bench_population --config CONFIG --bed BED [--set key=value ...] [--dir SCRATCH]
//                    [--benchmark_repetitions=N --benchmark_enable_random_interleaving=true]
//
//   BM_PopulationRun/follow:1   granudrum run CONFIG --bed BED, with the population followed
//   BM_PopulationRun/follow:0   the same run without it
//
// Each iteration is one whole run into a fresh folder (its set-up, step-0 and final checkpoints
// and snapshots are the same in both, so the difference is the analysis). Run both several times
// interleaved (the options above) on a loaded machine: only the ratio of neighbouring runs and
// the minimum mean anything there. Counters: analysis_s, the run's own timer of the analysis
// (summary.json population_seconds), its share of the run's wall time, the samples and the
// granules at the end. The results of a measurement: bench/results/, docs/benchmarks.md.
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/drum_run.hpp"

#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <unistd.h>
#include <vector>

namespace {

using namespace granudrum;
namespace fs = std::filesystem;

struct Inputs {
  fs::path config;
  fs::path bed;
  std::vector<std::string> overrides;
  fs::path scratch = fs::temp_directory_path() /
                     fmt::format("granudrum-bench-population-{}", static_cast<long>(getpid()));
};
Inputs inputs;
int runs_done = 0;

void BM_PopulationRun(benchmark::State& state) {
  const bool follow = state.range(0) != 0;
  const Config config = load_config(inputs.config, inputs.overrides);
  const Bed bed = read_bed(inputs.bed);
  RunOptions options;
  options.outdir = inputs.scratch / (follow ? "follow" : "without");
  options.force = true;
  options.follow_population = follow;
  double analysis = 0.0, wall = 0.0, granules = 0.0, samples = 0.0;
  for (auto _ : state) {
    const RunResult r = run_drum(config, bed, options);
    if (!r.completed) {
      state.SkipWithError("the run did not complete");
      return;
    }
    const nlohmann::json s = read_json(options.outdir / "summary.json");
    analysis += s.value("population_seconds", 0.0);
    // One line per run, in the order they ran (the interleaving), for the results file.
    std::fprintf(stderr,
                 "bench_population: run %d follow=%d wall %.2f s, analysis %.4f s, %.1f ns per "
                 "particle-step, %llu steps\n",
                 ++runs_done, follow ? 1 : 0, r.wall_seconds, s.value("population_seconds", 0.0),
                 r.ns_per_particle_step, static_cast<unsigned long long>(r.steps));
    wall += r.wall_seconds;
    if (s.contains("population")) {
      samples = s["population"].value("samples", 0.0);
      if (s["population"].contains("final"))
        granules = s["population"]["final"].value("granules", 0.0);
    }
  }
  state.counters["analysis_s"] = benchmark::Counter(analysis, benchmark::Counter::kAvgIterations);
  state.counters["analysis_share"] = wall > 0.0 ? analysis / wall : 0.0;
  state.counters["samples"] = samples;
  state.counters["granules_final"] = granules;
}

// The statistic a loaded machine needs: the fastest repeat.
double min_of(const std::vector<double>& v) {
  return v.empty() ? 0.0 : *std::min_element(v.begin(), v.end());
}

} // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  // What Google Benchmark left: this program's own options.
  for (int k = 1; k < argc; ++k) {
    const auto value = [&](const char* name) -> const char* {
      if (k + 1 >= argc) {
        std::fprintf(stderr, "bench_population: %s needs a value\n", name);
        std::exit(1);
      }
      return argv[++k];
    };
    if (std::strcmp(argv[k], "--config") == 0) {
      inputs.config = value("--config");
    } else if (std::strcmp(argv[k], "--bed") == 0) {
      inputs.bed = value("--bed");
    } else if (std::strcmp(argv[k], "--set") == 0) {
      inputs.overrides.emplace_back(value("--set"));
    } else if (std::strcmp(argv[k], "--dir") == 0) {
      inputs.scratch = value("--dir");
    } else {
      std::fprintf(stderr,
                   "bench_population: unknown option '%s'; usage: bench_population --config "
                   "CONFIG --bed BED [--set key=value ...] [--dir SCRATCH] [--benchmark_...]\n",
                   argv[k]);
      return 1;
    }
  }
  if (inputs.config.empty() || inputs.bed.empty()) {
    std::fprintf(stderr, "bench_population: give --config CONFIG and --bed BED (a bed of "
                         "granudrum fill CONFIG)\n");
    return 1;
  }
  benchmark::RegisterBenchmark("BM_PopulationRun", BM_PopulationRun)
      ->ArgName("follow")
      ->Arg(1)
      ->Arg(0)
      ->Iterations(1)
      ->UseRealTime()
      ->Unit(benchmark::kSecond)
      ->ComputeStatistics("min", min_of);
  try {
    benchmark::RunSpecifiedBenchmarks();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_population: %s\n", e.what());
    fs::remove_all(inputs.scratch);
    return 1;
  }
  benchmark::Shutdown();
  fs::remove_all(inputs.scratch);
  return 0;
}
