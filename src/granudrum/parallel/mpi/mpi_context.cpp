// MpiContext: MPI initialisation with the thread level the step needs, and finalisation.
#include "granudrum/parallel/mpi/mpi_context.hpp"

#include "granudrum/core/error.hpp"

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

} // namespace granudrum
