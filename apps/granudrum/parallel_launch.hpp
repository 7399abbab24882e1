// ParallelLaunch: whether this process is one rank of an MPI job (started by mpirun, mpiexec or
// srun) and, if so, MPI's set-up for the program; one process otherwise (docs/mpi.md).
#pragma once

#include "granudrum/sim/drum_engine.hpp"
#include "harness/bench.hpp"

#include <cstdlib>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace granudrum {

/// The process count an MPI launcher announced in the environment (Open MPI's mpirun, PMIx
/// and PMI launchers such as Slurm's srun, MPICH's hydra), or nothing when no launcher started
/// this process.
inline std::optional<int> launcher_process_count() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"}) {
    if (const char* v = std::getenv(name)) {
      const int n = std::atoi(v);
      if (n > 0)
        return n;
    }
  }
  if (std::getenv("PMIX_RANK") || std::getenv("PMI_RANK"))
    return 0; // launched, size unknown until MPI_Init
  return std::nullopt;
}

/// MPI is initialised only when a launcher started the process: a plain `granudrum ...` never
/// touches MPI (no singleton start-up, which needs a network set-up on some machines).
class ParallelLaunch {
public:
  ParallelLaunch(int& argc, char**& argv);
  ~ParallelLaunch();
  ParallelLaunch(const ParallelLaunch&) = delete;
  ParallelLaunch& operator=(const ParallelLaunch&) = delete;

  int rank() const;
  int size() const;
  bool distributed() const { return size() > 1; }
  /// The processes of a drum run (RunOptions::comm): MPI ranks, or one process.
  RunComm& run_comm();
  /// `granudrum bench` on the ranks (distributed() only): bench::run_bench_distributed; the
  /// results are complete on rank 0.
  std::vector<bench::BenchResult>
  run_bench(const bench::BenchOptions& options,
            const std::function<void(const bench::BenchResult&)>& on_result);

private:
  struct State;
  std::unique_ptr<State> state_;
};

} // namespace granudrum
