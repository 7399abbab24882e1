// VerletList against the brute-force oracle: the exact pair set (every pair with gap <= skin,
// wet-wet pairs with gap <= wet_range + skin) for polydisperse systems up to size ratio 10,
// dense and dilute, before and after moving and reordering the particles; ownership of each
// pair by the larger (radius, id); the rebuild criterion at half the skin.
#include "granudrum/core/constants.hpp"
#include "granudrum/core/rng.hpp"
#include "granudrum/neighbor/brute_force.hpp"
#include "granudrum/neighbor/verlet_list.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <set>
#include <utility>
#include <vector>

namespace granudrum {
namespace {

constexpr double r_min = 5e-6; // m

struct System {
  double size_ratio;
  double solid_fraction; // sum of sphere volumes / box volume (overlaps allowed)
  double wet_fraction;
};

// N spheres with radii drawn volume-uniformly on [r_min, ratio r_min] (number density ~ r^-3,
// docs/study.md §6), centres uniform in a cube sized for the requested solid fraction; a random
// share are wet.
ParticleStore random_system(const System& s, std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<double> radii(n);
  double volume = 0.0;
  const double a = r_min, b = s.size_ratio * r_min;
  for (double& r : radii) {
    // Inverse CDF of p(r) ~ r^-3 on [a, b] (the docs/study.md §6 law with d -> r).
    const double u = rng.uniform();
    r = 1.0 / std::sqrt(1.0 / (a * a) - u * (1.0 / (a * a) - 1.0 / (b * b)));
    volume += 4.0 / 3.0 * pi * r * r * r;
  }
  const double side = std::cbrt(volume / s.solid_fraction);
  ParticleStore p;
  for (double r : radii)
    p.add(
        {rng.uniform(-0.5, 0.5) * side, rng.uniform(0.0, 1.0) * side, rng.uniform(0.3, 1.3) * side},
        r, 2500.0);
  for (auto& w : p.wet())
    w = rng.uniform() < s.wet_fraction ? 1 : 0;
  return p;
}

// The list holds exactly the oracle's pairs, each once, in its owner's row.
void expect_exact(const VerletList& list, const ParticleStore& p, const NeighborRange& range) {
  const auto want = brute_force_pairs(p, range);
  const auto got = list_pairs(list, p);
  ASSERT_EQ(list.rows(), p.size());
  EXPECT_EQ(got.size(), list.size());
  EXPECT_EQ(std::adjacent_find(got.begin(), got.end()), got.end()) << "a pair is listed twice";
  EXPECT_EQ(got, want);
  const auto r = p.radius();
  const auto id = p.id();
  std::size_t wrong_owner = 0;
  for (std::size_t i = 0; i < list.rows(); ++i) {
    for (std::uint32_t j : list.row(i)) {
      if (!VerletList::owns(r[i], id[i], r[j], id[j]))
        ++wrong_owner;
    }
  }
  EXPECT_EQ(wrong_owner, 0u);
}

// Random displacements of at most `max_step` (m), each along a random direction.
void jitter(ParticleStore& p, Rng& rng, double max_step) {
  for (Vec3& x : p.position()) {
    Vec3 d{rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)};
    while (norm(d) > 1.0 || norm(d) < 1e-3)
      d = {rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)};
    x += d / norm(d) * (max_step * rng.uniform());
  }
}

void random_permute(ParticleStore& p, Rng& rng) {
  std::vector<std::size_t> order(p.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  for (std::size_t k = order.size(); k > 1; --k)
    std::swap(order[k - 1], order[rng.below(k)]);
  p.permute(order);
}

class NeighborListExact : public ::testing::TestWithParam<System> {};

TEST_P(NeighborListExact, MatchesBruteForceBeforeAndAfterMovesAndReordering) {
  const System s = GetParam();
  ParticleStore p = random_system(s, 1500, 17);
  const std::vector<NeighborRange> ranges{
      {0.2 * r_min, 0.0},          // dry list
      {0.2 * r_min, 0.5 * r_min},  // wet pairs reach further
      {0.05 * r_min, 4.0 * r_min}, // wet range beyond the smallest diameter
  };
  // The cases are not vacuous: pairs exist, and wet pairs add some beyond the dry reach.
  const std::size_t dry_pairs = brute_force_pairs(p, {0.2 * r_min, 0.0}).size();
  EXPECT_GT(dry_pairs, 20u);
  EXPECT_GT(brute_force_pairs(p, {0.2 * r_min, 0.5 * r_min}).size(), dry_pairs);
  Rng rng(99);
  for (const NeighborRange& range : ranges) {
    SCOPED_TRACE(::testing::Message() << "skin " << range.skin << " wet_range " << range.wet_range);
    VerletList list;
    list.build(p, range);
    expect_exact(list, p, range);
    // Small moves: rebuilt list still exact.
    jitter(p, rng, 0.4 * range.skin);
    list.build(p, range);
    expect_exact(list, p, range);
    // Large moves (several smallest diameters), then a random reordering of the storage.
    jitter(p, rng, 6.0 * r_min);
    list.build(p, range);
    expect_exact(list, p, range);
    random_permute(p, rng);
    list.build(p, range);
    expect_exact(list, p, range);
  }
}

INSTANTIATE_TEST_SUITE_P(SizeRatioAndDensity, NeighborListExact,
                         ::testing::Values(System{1.0, 0.5, 0.3}, System{5.0, 0.55, 0.3},
                                           System{5.0, 0.03, 0.3}, System{10.0, 0.55, 0.3},
                                           System{10.0, 0.03, 0.3}, System{10.0, 0.3, 1.0}),
                         [](const ::testing::TestParamInfo<System>& param_info) {
                           const System& s = param_info.param;
                           return "ratio" + std::to_string(static_cast<int>(s.size_ratio)) +
                                  (s.solid_fraction > 0.1 ? "_dense" : "_dilute") +
                                  (s.wet_fraction >= 1.0 ? "_allwet" : "_somewet");
                         });

TEST(NeighborList, BlocksBuiltSideBySideGiveTheSameListSlotForSlot) {
  // Above 2048 rows per block the rows are built in blocks, one per thread, and joined: the
  // list must be the one-block list exactly (the pair history and force sums follow its slots).
  ParticleStore p = random_system(System{5.0, 0.55, 0.3}, 9000, 23);
  const NeighborRange range{0.2 * r_min, 0.5 * r_min};
  VerletList one;
  one.build(p, range, 1);
  expect_exact(one, p, range);
  for (int threads : {2, 3, 4}) {
    SCOPED_TRACE(::testing::Message() << threads << " threads");
    VerletList many;
    many.build(p, range, threads);
    ASSERT_EQ(many.size(), one.size());
    EXPECT_TRUE(std::ranges::equal(many.offsets(), one.offsets()));
    EXPECT_TRUE(std::ranges::equal(many.neighbors(), one.neighbors()));
  }
}

TEST(NeighborList, ListBuiltBeforeSmallMovesStillHoldsEveryInteractingPair) {
  // The Verlet-list contract: after moves of at most skin / 2 each, every pair that interacts
  // (gap <= 0, or gap <= wet_range for a wet pair) is in the list built before the moves.
  ParticleStore p = random_system({10.0, 0.5, 0.4}, 1500, 3);
  const NeighborRange range{0.3 * r_min, 0.6 * r_min};
  VerletList list;
  list.build(p, range);
  const auto built = list_pairs(list, p);
  const std::set<std::pair<ParticleId, ParticleId>> in_list(built.begin(), built.end());
  Rng rng(5);
  jitter(p, rng, 0.5 * range.skin * (1.0 - 1e-9));
  ASSERT_FALSE(list.needs_rebuild(p.position()));
  const auto interacting = brute_force_pairs(p, {0.0, range.wet_range});
  ASSERT_GT(interacting.size(), 100u);
  std::size_t missing = 0;
  for (const auto& pr : interacting)
    missing += in_list.count(pr) == 0 ? 1 : 0;
  EXPECT_EQ(missing, 0u);
}

TEST(NeighborList, StrayParticleFarAwayDoesNotBreakTheGrid) {
  // One particle 1e3 box lengths away forces much larger cells (the grid is capped); the list
  // must stay exact, including the stray particle's own (empty) row.
  ParticleStore p = random_system({5.0, 0.5, 0.3}, 800, 11);
  p.add({0.5, 0.5, 0.5}, 3.0 * r_min, 2500.0);
  const NeighborRange range{0.2 * r_min, 0.5 * r_min};
  VerletList list;
  list.build(p, range);
  expect_exact(list, p, range);
}

TEST(NeighborList, DegenerateLayoutsAreExact) {
  // All centres on one line (a flat grid), and many spheres at the very same point.
  ParticleStore line;
  Rng rng(1);
  for (int k = 0; k < 300; ++k)
    line.add({rng.uniform(0.0, 3e-3), 0.0, 0.0}, rng.uniform(r_min, 5.0 * r_min), 2500.0);
  const NeighborRange range{0.2 * r_min, 0.0};
  VerletList list;
  list.build(line, range);
  expect_exact(list, line, range);
  ParticleStore pile;
  for (int k = 0; k < 40; ++k)
    pile.add({1e-3, 1e-3, 1e-3}, r_min * (1.0 + 0.1 * (k % 3)), 2500.0);
  list.build(pile, range);
  expect_exact(list, pile, range);
  EXPECT_EQ(list.size(), 40u * 39u / 2u);
}

TEST(NeighborList, SingleAndEmptyStores) {
  VerletList list;
  ParticleStore none;
  list.build(none, {1e-6, 0.0});
  EXPECT_EQ(list.size(), 0u);
  EXPECT_EQ(list.rows(), 0u);
  ParticleStore one;
  one.add({0.0, 0.0, 0.0}, r_min, 2500.0);
  list.build(one, {1e-6, 0.0});
  EXPECT_EQ(list.size(), 0u);
  EXPECT_EQ(list.rows(), 1u);
}

TEST(NeighborList, NeedsRebuildAtHalfTheSkin) {
  ParticleStore p = random_system({5.0, 0.3, 0.0}, 200, 23);
  const double skin = 2e-6;
  VerletList list;
  EXPECT_TRUE(list.needs_rebuild(p.position())); // never built
  list.build(p, {skin, 0.0});
  EXPECT_FALSE(list.needs_rebuild(p.position()));
  EXPECT_EQ(list.max_displacement(p.position()), 0.0);
  std::vector<Vec3> x(p.position().begin(), p.position().end());
  // One particle moved by 0.49 skin along a diagonal: not yet; by 0.51 skin: rebuild.
  const Vec3 diag = Vec3{1.0, -2.0, 2.0} / 3.0;
  x[57] += diag * (0.49 * skin);
  EXPECT_FALSE(list.needs_rebuild(x));
  EXPECT_NEAR(list.max_displacement(x), 0.49 * skin, 1e-12 * skin);
  x[57] += diag * (0.02 * skin);
  EXPECT_TRUE(list.needs_rebuild(x));
  // Wall motion counts on top of the particles' own displacement.
  x[57] -= diag * (0.21 * skin); // now 0.30 skin
  EXPECT_FALSE(list.needs_rebuild(x, 0.19 * skin));
  EXPECT_TRUE(list.needs_rebuild(x, 0.21 * skin));
  // Every particle moved by 0.4 skin: no rebuild (the criterion is the largest single move).
  std::vector<Vec3> y(p.position().begin(), p.position().end());
  for (Vec3& yi : y)
    yi += Vec3{0.0, 0.0, 0.4 * skin};
  EXPECT_FALSE(list.needs_rebuild(y));
  // A store of another size (particles added or removed) always needs a rebuild.
  y.pop_back();
  EXPECT_TRUE(list.needs_rebuild(y));
  EXPECT_EQ(list.builds(), 1u);
}

} // namespace
} // namespace granudrum
