// GoogleTest main of the mpi tier: initialises MPI, lets rank 0 print the report (the other
// ranks print only their failed assertions, on stderr), and exits non-zero on every rank when
// any rank failed (each test's own verdict is reduced by tests/mpi/mpi_support.hpp's fixture).
#include "granudrum/parallel/mpi/mpi_context.hpp"

#include <gtest/gtest.h>

#include <cstdio>

namespace {

/// On ranks other than 0: each failed assertion, prefixed with the rank, on stderr.
class FailurePrinter : public ::testing::EmptyTestEventListener {
public:
  explicit FailurePrinter(int rank) : rank_(rank) {}
  void OnTestPartResult(const ::testing::TestPartResult& result) override {
    if (!result.failed())
      return;
    std::fprintf(stderr, "[rank %d] %s:%d: Failure\n%s\n", rank_,
                 result.file_name() ? result.file_name() : "?", result.line_number(),
                 result.message());
  }

private:
  int rank_;
};

} // namespace

int main(int argc, char** argv) {
  granudrum::MpiContext mpi(argc, argv);
  ::testing::InitGoogleTest(&argc, argv);
  auto& listeners = ::testing::UnitTest::GetInstance()->listeners();
  if (!mpi.is_root()) {
    delete listeners.Release(listeners.default_result_printer());
    listeners.Append(new FailurePrinter(mpi.rank()));
  }
  int failed = RUN_ALL_TESTS() != 0 ? 1 : 0;
  MPI_Allreduce(MPI_IN_PLACE, &failed, 1, MPI_INT, MPI_MAX, mpi.comm());
  if (mpi.is_root() && failed != 0)
    std::printf("mpi tests: a test failed on some rank\n");
  return failed;
}
