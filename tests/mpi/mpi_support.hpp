// Helpers of the mpi tier: this process's rank and size, gathering a vector from every rank,
// and the starting split of a reference system over the ranks.
#pragma once

#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/parallel/local_domain.hpp"
#include "granudrum/sim/drum_setup.hpp"
#include "support/slab_systems.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <mpi.h>
#include <unistd.h>

#include <chrono>
#include <cstddef>
#include <filesystem>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

namespace granudrum::testing {

struct World {
  int rank = 0;
  int size = 1;
};

inline World world() {
  World w;
  MPI_Comm_rank(MPI_COMM_WORLD, &w.rank);
  MPI_Comm_size(MPI_COMM_WORLD, &w.size);
  return w;
}

/// A folder every rank agrees on, `<tmp>/<prefix>-<name>-<rank 0's pid>`, emptied by rank 0.
inline std::filesystem::path shared_dir(const std::string& prefix, const std::string& name) {
  int pid = static_cast<int>(getpid());
  MPI_Bcast(&pid, 1, MPI_INT, 0, MPI_COMM_WORLD);
  const std::filesystem::path d =
      std::filesystem::temp_directory_path() / fmt::format("{}-{}-{}", prefix, name, pid);
  if (world().rank == 0)
    std::filesystem::remove_all(d);
  MPI_Barrier(MPI_COMM_WORLD);
  return d;
}

/// Runs `work` on rank 0 alone (a one-process reference); the other ranks wait, asleep rather
/// than spinning in MPI_Barrier, so that rank 0 (and a test beside this one) has the cores.
template <class F>
void on_rank0(F&& work) {
  if (world().rank == 0)
    work();
  MPI_Request request;
  MPI_Ibarrier(MPI_COMM_WORLD, &request);
  for (int done = 0;;) {
    MPI_Test(&request, &done, MPI_STATUS_IGNORE);
    if (done)
      break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

/// The drum of a bed, turning at the configuration's Froude number, as a wall.
inline Wall bed_drum(const Config& config, const Bed& bed) {
  DrumGeometry d;
  d.diameter_m = bed.drum_diameter_m;
  d.length_m = bed.drum_length_m;
  d.n_facets = bed.drum_n_facets;
  d.omega_rad_s = omega_from_froude(config.drum.froude, d.diameter_m, config.drum.gravity_m_s2);
  return make_drum_wall(d);
}

/// The fixture of the mpi tier: at the end of each test every rank learns which ranks failed
/// it, and rank 0 (the one that prints) fails it too, naming them. Tests are collective: every
/// rank runs the same tests in the same order, and an ASSERT_* (which returns early) is used
/// only on values that are the same on every rank, or the others would wait forever in the
/// next collective call.
class RankReducedTest : public ::testing::Test {
protected:
  void TearDown() override {
    int rank = 0, size = 1;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    int failed = HasFailure() ? 1 : 0;
    std::vector<int> all(static_cast<std::size_t>(size));
    MPI_Gather(&failed, 1, MPI_INT, all.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
    if (rank != 0)
      return;
    for (int r = 1; r < size; ++r) {
      if (all[static_cast<std::size_t>(r)] != 0) {
        ADD_FAILURE() << "failed on rank " << r << " (its messages are on stderr)";
      }
    }
  }
};

/// Every rank's `mine`, concatenated in rank order, on every rank.
template <class T>
requires std::is_trivially_copyable_v<T> std::vector<T> allgather(const std::vector<T>& mine) {
  const World w = world();
  const int bytes = static_cast<int>(mine.size() * sizeof(T));
  std::vector<int> counts(static_cast<std::size_t>(w.size)), offsets(counts.size(), 0);
  MPI_Allgather(&bytes, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
  for (std::size_t r = 1; r < counts.size(); ++r)
    offsets[r] = offsets[r - 1] + counts[r - 1];
  std::vector<T> all(static_cast<std::size_t>(offsets.back() + counts.back()) / sizeof(T));
  MPI_Allgatherv(mine.data(), bytes, MPI_BYTE, all.data(), counts.data(), offsets.data(), MPI_BYTE,
                 MPI_COMM_WORLD);
  return all;
}

/// The sum of a value over the ranks.
inline std::size_t sum_over_ranks(std::size_t mine) {
  unsigned long long v = mine;
  MPI_Allreduce(MPI_IN_PLACE, &v, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
  return static_cast<std::size_t>(v);
}

/// The starting split before any migration: particle k of `ref` on rank k % size, so that
/// every rank starts with particles all along the axis; each record with its owner particle.
inline LocalDomain scattered(const ParticleStore& ref, const std::vector<PairHistoryRecord>& pairs,
                             const std::vector<WallHistoryRecord>& walls) {
  const World w = world();
  ParticleStore mine = subset(ref, [&w](std::size_t k) {
    return static_cast<int>(k % static_cast<std::size_t>(w.size)) == w.rank;
  });
  std::vector<PairHistoryRecord> my_pairs;
  for (const PairHistoryRecord& r : pairs) {
    if (mine.index_of(r.owner) < mine.size())
      my_pairs.push_back(r);
  }
  std::vector<WallHistoryRecord> my_walls;
  for (const WallHistoryRecord& r : walls) {
    if (mine.index_of(r.particle) < mine.size())
      my_walls.push_back(r);
  }
  return LocalDomain(std::move(mine), std::move(my_pairs), std::move(my_walls));
}

} // namespace granudrum::testing
