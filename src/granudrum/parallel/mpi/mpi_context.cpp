// MpiContext: MPI initialisation with the thread level the step needs, and finalisation; and
// broadcast_bytes.
#include "granudrum/parallel/mpi/mpi_context.hpp"

#include "granudrum/core/error.hpp"

#include <algorithm>
#include <climits>
#include <cstddef>
#include <fmt/format.h>

namespace granudrum {

MpiContext::MpiContext(int& argc, char**& argv) {
  init(&argc, &argv);
}

MpiContext::MpiContext() {
  init(nullptr, nullptr);
}

void MpiContext::init(int* argc, char*** argv) {
  int initialised = 0;
  MPI_Initialized(&initialised);
  if (!initialised) {
    int provided = MPI_THREAD_SINGLE;
    MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
    finalize_at_end_ = true;
    if (provided < MPI_THREAD_FUNNELED) {
      MPI_Finalize();
      finalize_at_end_ = false;
      throw Error(fmt::format("MPI provides thread level {} where MPI_THREAD_FUNNELED ({}) is "
                              "needed (OpenMP threads run inside each rank)",
                              provided, MPI_THREAD_FUNNELED));
    }
  }
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

MpiContext::~MpiContext() {
  int finalised = 0;
  MPI_Finalized(&finalised);
  if (finalize_at_end_ && !finalised)
    MPI_Finalize();
}

void broadcast_bytes(MPI_Comm comm, std::string& bytes) {
  unsigned long long n = bytes.size();
  MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, 0, comm);
  bytes.resize(static_cast<std::size_t>(n));
  for (std::size_t at = 0; at < bytes.size();) {
    const std::size_t piece = std::min<std::size_t>(bytes.size() - at, INT_MAX);
    MPI_Bcast(bytes.data() + at, static_cast<int>(piece), MPI_BYTE, 0, comm);
    at += piece;
  }
}

} // namespace granudrum
