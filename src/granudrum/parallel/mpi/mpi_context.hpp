// MpiContext: MPI_Init and MPI_Finalize as one scoped object, with the rank and size of
// MPI_COMM_WORLD, and broadcast_bytes; part of granudrum_mpi (built only with GRANUDRUM_MPI=ON).
#pragma once

#include <mpi.h>

#include <string>

namespace granudrum {

/// Initialises MPI unless it already is, and finalises it at the end of its scope if it did.
/// MPI is asked for MPI_THREAD_FUNNELED: only the thread that made the context calls MPI (the
/// OpenMP threads of the step never do). Holds no state but the rank and size.
class MpiContext {
public:
  MpiContext(int& argc, char**& argv);
  MpiContext(); // for programs that do not pass their arguments to MPI
  ~MpiContext();
  MpiContext(const MpiContext&) = delete;
  MpiContext& operator=(const MpiContext&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool is_root() const { return rank_ == 0; }
  MPI_Comm comm() const { return MPI_COMM_WORLD; }

private:
  void init(int* argc, char*** argv);

  bool finalize_at_end_ = false;
  int rank_ = 0;
  int size_ = 1;
};

/// Collective: rank 0's `bytes` into `bytes` on every rank of `comm`, of any size (MPI counts
/// are ints: more than 2 GiB go in pieces).
void broadcast_bytes(MPI_Comm comm, std::string& bytes);

} // namespace granudrum
