// Migration and ghost exchange over MPI ranks against a one-rank reference that every rank
// computes from the same seeded random polydisperse system: ownership bit for bit, the ghosts
// as the brute-force halo set, the per-step ghost update, particles moved across a cut, the
// rebalance, and a failure on one rank reaching every rank.
#include "granudrum/core/error.hpp"
#include "granudrum/neighbor/verlet_list.hpp"
#include "granudrum/parallel/mpi/slab_exchange.hpp"
#include "mpi/mpi_support.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <vector>

namespace granudrum {
namespace {

using testing::allgather;
using testing::random_polydisperse;
using testing::same_particle;
using testing::sum_over_ranks;
using testing::world;

class SlabExchangeOnRanks : public testing::RankReducedTest {};

constexpr std::size_t particle_count = 3000;
const Vec3 box{200e-6, 200e-6, 600e-6};  // m, the long side along the slab axis z
const NeighborRange range{2.5e-6, 4e-6}; // skin, wet range (m)
const double halo = halo_width_for(testing::class_radii_m.back(), range);

SlabDecomposition balanced_for(const ParticleStore& ref) {
  SlabSettings s;
  s.ranks = world().size;
  s.halo_width_m = halo;
  auto d = SlabDecomposition::uniform(s, 0.0, box.z);
  d.balance(ref.position());
  return d;
}

// Owned particles here are exactly the reference's particles whose position this rank owns,
// every field bit for bit; over all ranks every id is owned exactly once.
void expect_ownership_matches(const LocalDomain& d, const ParticleStore& ref,
                              const SlabDecomposition& slabs) {
  const int rank = world().rank;
  std::size_t expected = 0;
  for (const Vec3& x : ref.position())
    expected += slabs.owner(x) == rank ? 1 : 0;
  EXPECT_EQ(d.owned(), expected);
  const ParticleStore& p = d.particles();
  std::vector<ParticleId> mine;
  for (std::size_t i = 0; i < d.owned(); ++i) {
    const std::size_t k = ref.index_of(p.id()[i]);
    EXPECT_LT(k, ref.size()) << "unknown id " << p.id()[i];
    if (k >= ref.size())
      continue;
    EXPECT_EQ(slabs.owner(ref.position()[k]), rank) << "id " << p.id()[i];
    EXPECT_TRUE(same_particle(ref, k, p, i)) << "id " << p.id()[i];
    mine.push_back(p.id()[i]);
  }
  std::vector<ParticleId> all = allgather(mine);
  std::sort(all.begin(), all.end());
  std::vector<ParticleId> ref_ids(ref.id().begin(), ref.id().end());
  std::sort(ref_ids.begin(), ref_ids.end());
  EXPECT_EQ(all, ref_ids); // each id once, and the union is the input
}

// ASSERT_* (which returns) only on values that are the same on every rank: a rank that returned
// early would leave the others waiting in the next collective.
TEST_F(SlabExchangeOnRanks, MigrateGivesEveryParticleToTheRankOwningItsPosition) {
  const ParticleStore ref = random_polydisperse(particle_count, box, 101);
  const SlabDecomposition slabs = balanced_for(ref);
  LocalDomain d = testing::scattered(ref, {}, {});
  SlabExchange exchange(MPI_COMM_WORLD);
  const MigrationReport report = exchange.migrate(d, slabs);
  EXPECT_EQ(report.passes, 1);
  EXPECT_EQ(sum_over_ranks(report.sent), sum_over_ranks(report.received));
  EXPECT_GT(report.sent, 0u);
  expect_ownership_matches(d, ref, slabs);
  // Count-balanced: every rank owns particle_count / ranks (up to one for a remainder).
  const auto counts = exchange.owned_counts(d);
  for (std::size_t c : counts)
    EXPECT_LE(c, particle_count / counts.size() + 1);
  EXPECT_LE(exchange.imbalance(d), 1.01);
  // A second migration moves nothing.
  const MigrationReport again = exchange.migrate(d, slabs);
  EXPECT_EQ(sum_over_ranks(again.sent), 0u);
  expect_ownership_matches(d, ref, slabs);
}

TEST_F(SlabExchangeOnRanks, GhostsAreTheOtherRanksParticlesWithinTheHalo) {
  const ParticleStore ref = random_polydisperse(particle_count, box, 102);
  const SlabDecomposition slabs = balanced_for(ref);
  const int rank = world().rank;
  LocalDomain d = testing::scattered(ref, {}, {});
  SlabExchange exchange(MPI_COMM_WORLD);
  exchange.migrate(d, slabs);
  exchange.exchange_ghosts(d, slabs);

  // Brute force: every particle of another rank within one halo width (along the axis) of
  // this rank's slab.
  std::set<ParticleId> expected_below, expected_above;
  const double lo = slabs.slab_lo(rank), hi = slabs.slab_hi(rank);
  for (std::size_t k = 0; k < ref.size(); ++k) {
    const double z = ref.position()[k].z;
    if (z < lo && lo - z <= halo)
      expected_below.insert(ref.id()[k]);
    if (z >= hi && z - hi <= halo)
      expected_above.insert(ref.id()[k]);
  }
  const ParticleStore& p = d.particles();
  EXPECT_EQ(d.ghosts(), d.ghosts_from_below() + d.ghosts_from_above());
  std::set<ParticleId> got_below, got_above;
  for (std::size_t i = d.owned(); i < p.size(); ++i) {
    const std::size_t k = ref.index_of(p.id()[i]);
    EXPECT_LT(k, ref.size());
    if (k >= ref.size())
      continue;
    EXPECT_TRUE(same_particle(ref, k, p, i)) << "ghost " << p.id()[i];
    // Ghosts from rank - 1 first, then from rank + 1.
    (i < d.owned() + d.ghosts_from_below() ? got_below : got_above).insert(p.id()[i]);
  }
  EXPECT_EQ(got_below, expected_below);
  EXPECT_EQ(got_above, expected_above);
  EXPECT_GT(sum_over_ranks(d.ghosts()), 0u);

  // What the halo is for: every particle that can interact with an owned one (centre distance
  // up to R_i + R_j + skin + wet range) is here, owned or ghost.
  std::size_t missing = 0;
  for (std::size_t i = 0; i < d.owned(); ++i) {
    for (std::size_t k = 0; k < ref.size(); ++k) {
      const double reach = p.radius()[i] + ref.radius()[k] + range.skin + range.wet_range;
      if (norm2(p.position()[i] - ref.position()[k]) <= reach * reach &&
          p.index_of(ref.id()[k]) == p.size()) {
        ++missing;
      }
    }
  }
  EXPECT_EQ(missing, 0u);
}

TEST_F(SlabExchangeOnRanks, GhostUpdateRefreshesPositionsAndVelocitiesEachStep) {
  ParticleStore ref = random_polydisperse(particle_count, box, 103);
  const SlabDecomposition slabs = balanced_for(ref);
  LocalDomain d = testing::scattered(ref, {}, {});
  SlabExchange exchange(MPI_COMM_WORLD);
  exchange.migrate(d, slabs);
  exchange.exchange_ghosts(d, slabs);
  const std::size_t ghosts = d.ghosts();
  for (int step = 1; step <= 3; ++step) {
    // The same small motion on the reference and on the owned particles (by id).
    const auto move = [step](ParticleStore& p, std::size_t i) {
      const double s = step * 1e-7 * static_cast<double>(p.id()[i] % 17);
      p.position()[i] += Vec3{s, -s, 0.5 * s};
      p.velocity()[i] = Vec3{s, 2 * s, 3 * s};
      p.angular_velocity()[i] = Vec3{-s, 0.0, s};
    };
    for (std::size_t k = 0; k < ref.size(); ++k)
      move(ref, k);
    for (std::size_t i = 0; i < d.owned(); ++i)
      move(d.particles(), i);
    exchange.update_ghosts(d);
    EXPECT_EQ(d.ghosts(), ghosts); // the same list
    const ParticleStore& p = d.particles();
    for (std::size_t i = d.owned(); i < p.size(); ++i) {
      EXPECT_TRUE(same_particle(ref, ref.index_of(p.id()[i]), p, i)) << "step " << step;
    }
  }
}

TEST_F(SlabExchangeOnRanks, ParticlesMovedAcrossTheCutMigrateWithCountsConserved) {
  ParticleStore ref = random_polydisperse(particle_count, box, 104);
  const SlabDecomposition slabs = balanced_for(ref);
  LocalDomain d = testing::scattered(ref, {}, {});
  SlabExchange exchange(MPI_COMM_WORLD);
  exchange.migrate(d, slabs);
  exchange.exchange_ghosts(d, slabs);
  // Up to 40 um along the axis either way (more than a skin: as between two rebuilds after a
  // long step; many particles cross a cut).
  const auto shift = [](ParticleStore& p, std::size_t i) {
    const double u = static_cast<double>((p.id()[i] * 2654435761u) % 1000) / 999.0;
    p.position()[i].z += (2.0 * u - 1.0) * 40e-6;
  };
  std::size_t crossing = 0;
  for (std::size_t k = 0; k < ref.size(); ++k) {
    const int before = slabs.owner(ref.position()[k]);
    shift(ref, k);
    crossing += slabs.owner(ref.position()[k]) != before ? 1 : 0;
  }
  ASSERT_GT(crossing, 10u);
  for (std::size_t i = 0; i < d.owned(); ++i)
    shift(d.particles(), i);
  const MigrationReport report = exchange.migrate(d, slabs);
  EXPECT_EQ(d.ghosts(), 0u); // migration drops the ghosts
  EXPECT_EQ(sum_over_ranks(report.sent), crossing);
  EXPECT_EQ(sum_over_ranks(report.received), crossing);
  EXPECT_EQ(sum_over_ranks(d.owned()), ref.size());
  expect_ownership_matches(d, ref, slabs);
  exchange.exchange_ghosts(d, slabs); // and the ghosts follow
  EXPECT_GT(sum_over_ranks(d.ghosts()), 0u);
}

TEST_F(SlabExchangeOnRanks, RebalancesWhenTheImbalancePassesTheThreshold) {
  // All particles in the lower 40 % of the box while the cuts split the whole box evenly.
  const ParticleStore ref =
      random_polydisperse(particle_count, Vec3{box.x, box.y, 0.4 * box.z}, 105);
  SlabSettings s;
  s.ranks = world().size;
  s.halo_width_m = halo;
  SlabDecomposition slabs = SlabDecomposition::uniform(s, 0.0, box.z);
  LocalDomain d = testing::scattered(ref, {}, {});
  SlabExchange exchange(MPI_COMM_WORLD);
  exchange.migrate(d, slabs);
  const RebalanceReport report = exchange.rebalance_if_needed(slabs, d);
  if (world().size > 1) {
    EXPECT_GT(report.imbalance_before, 1.1);
    EXPECT_TRUE(report.rebalanced);
  }
  EXPECT_LE(report.imbalance_after, 1.1);
  // Every rank holds the same cuts, bit for bit.
  const std::vector<double> cuts(slabs.cuts().begin(), slabs.cuts().end());
  const std::vector<double> all = allgather(cuts);
  for (std::size_t k = 0; k < all.size(); ++k) {
    EXPECT_TRUE(testing::same_bits(all[k], cuts[k % std::max<std::size_t>(cuts.size(), 1)]));
  }
  expect_ownership_matches(d, ref, slabs);
  const RebalanceReport calm = exchange.rebalance_if_needed(slabs, d);
  EXPECT_FALSE(calm.rebalanced);
}

TEST_F(SlabExchangeOnRanks, AFailureOnOneRankIsAnErrorOnEveryRank) {
  ParticleStore ref = random_polydisperse(200, box, 106);
  const SlabDecomposition slabs = balanced_for(ref);
  LocalDomain d = testing::scattered(ref, {}, {});
  if (world().rank == 0 && d.owned() > 0)
    d.particles().position()[0].z = std::nan("");
  SlabExchange exchange(MPI_COMM_WORLD);
  if (world().rank == 0) {
    EXPECT_THROW(exchange.migrate(d, slabs), SimulationError); // its own message
  } else {
    EXPECT_THROW(exchange.migrate(d, slabs), Error); // "failed on rank 0"
  }
  // A decomposition for another number of ranks is refused on every rank alike.
  SlabSettings s;
  s.ranks = world().size + 1;
  s.halo_width_m = halo;
  EXPECT_THROW(exchange.migrate(d, SlabDecomposition::uniform(s, 0.0, box.z)), Error);
}

} // namespace
} // namespace granudrum
