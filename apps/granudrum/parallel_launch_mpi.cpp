// ParallelLaunch of a build with MPI (GRANUDRUM_MPI=ON): MPI is started when a launcher started
// this process; runs on more than one rank use the distributed engine.
#include "parallel_launch.hpp"

#include "granudrum/parallel/mpi/distributed_drum.hpp"
#include "granudrum/parallel/mpi/mpi_context.hpp"
#include "harness/distributed_bench.hpp"

namespace granudrum {

struct ParallelLaunch::State {
  std::optional<MpiContext> mpi;
  std::optional<MpiRunComm> ranks;
  RunComm one_process;
};

ParallelLaunch::ParallelLaunch(int& argc, char**& argv) : state_(std::make_unique<State>()) {
  if (!launcher_process_count())
    return;
  state_->mpi.emplace(argc, argv);
  if (state_->mpi->size() > 1)
    state_->ranks.emplace(state_->mpi->comm());
}

ParallelLaunch::~ParallelLaunch() = default;

int ParallelLaunch::rank() const {
  return state_->mpi ? state_->mpi->rank() : 0;
}
int ParallelLaunch::size() const {
  return state_->mpi ? state_->mpi->size() : 1;
}

RunComm& ParallelLaunch::run_comm() {
  if (state_->ranks)
    return *state_->ranks;
  return state_->one_process;
}

std::vector<bench::BenchResult>
ParallelLaunch::run_bench(const bench::BenchOptions& options,
                          const std::function<void(const bench::BenchResult&)>& on_result) {
  return bench::run_bench_distributed(state_->mpi->comm(), options, on_result);
}

} // namespace granudrum
