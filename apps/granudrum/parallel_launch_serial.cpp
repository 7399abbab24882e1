// ParallelLaunch of a build without MPI (GRANUDRUM_MPI=OFF): always one process; started by an
// MPI launcher on several processes it stops, since each process would run the whole run.
#include "parallel_launch.hpp"

#include "granudrum/core/error.hpp"

#include <fmt/format.h>

namespace granudrum {

struct ParallelLaunch::State {
  RunComm one_process;
};

ParallelLaunch::ParallelLaunch(int& argc, char**& argv) : state_(std::make_unique<State>()) {
  (void)argc;
  (void)argv;
  const std::optional<int> n = launcher_process_count();
  if (n && *n != 1) {
    throw Error(fmt::format(
        "this granudrum was built without MPI (GRANUDRUM_MPI=OFF) but was started by an MPI "
        "launcher{}; every process would run the whole run. Rebuild with -DGRANUDRUM_MPI=ON "
        "(Debian: openmpi-bin libopenmpi-dev) or start one process without mpirun",
        *n > 1 ? fmt::format(" on {} processes", *n) : std::string()));
  }
}

ParallelLaunch::~ParallelLaunch() = default;

int ParallelLaunch::rank() const {
  return 0;
}
int ParallelLaunch::size() const {
  return 1;
}
RunComm& ParallelLaunch::run_comm() {
  return state_->one_process;
}

std::vector<bench::BenchResult>
ParallelLaunch::run_bench(const bench::BenchOptions& options,
                          const std::function<void(const bench::BenchResult&)>& on_result) {
  return bench::run_bench(options, on_result); // one process: never distributed
}

} // namespace granudrum
