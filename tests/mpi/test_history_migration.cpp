// Contact and bridge history across ranks: a touching pair with a tangential spring and a
// liquid bridge whose pairs cross the cut keep their records through migration (keyed by the
// global ids, living with the pair's owner), random history follows its owners, and the total
// liquid (particles plus bridges, each bridge counted once) is conserved exactly.
#include "granudrum/core/error.hpp"
#include "granudrum/neighbor/verlet_list.hpp"
#include "granudrum/parallel/mpi/slab_exchange.hpp"
#include "mpi/mpi_support.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <tuple>
#include <vector>

namespace granudrum {
namespace {

using testing::allgather;
using testing::sum_over_ranks;
using testing::world;

class HistoryMigration : public testing::RankReducedTest {};

const Vec3 box{200e-6, 200e-6, 600e-6}; // m
const NeighborRange range{2.5e-6, 4e-6};
const double halo = halo_width_for(testing::class_radii_m.back(), range);

SlabDecomposition uniform_slabs() {
  SlabSettings s;
  s.ranks = world().size;
  s.halo_width_m = halo;
  return SlabDecomposition::uniform(s, 0.0, box.z);
}

// One liquid item: a particle's liquid (other = invalid id) or a bridge's (owner, other).
struct LiquidItem {
  ParticleId owner = invalid_particle_id;
  ParticleId other = invalid_particle_id;
  double volume_m3 = 0.0;
  bool operator<(const LiquidItem& o) const {
    return std::tie(owner, other) < std::tie(o.owner, o.other);
  }
};

std::vector<LiquidItem> liquid_items(const ParticleStore& p, std::size_t owned,
                                     const std::vector<PairHistoryRecord>& pairs) {
  std::vector<LiquidItem> items;
  for (std::size_t i = 0; i < owned; ++i) {
    if (p.liquid_volume()[i] != 0.0)
      items.push_back({p.id()[i], invalid_particle_id, p.liquid_volume()[i]});
  }
  for (const PairHistoryRecord& r : pairs) {
    if (r.state.bridged())
      items.push_back({r.owner, r.other, r.state.bridge_volume});
  }
  return items;
}

// The total in key order: the same bits whoever held which item.
double ordered_total(std::vector<LiquidItem> items) {
  std::sort(items.begin(), items.end());
  double v = 0.0;
  for (const LiquidItem& item : items)
    v += item.volume_m3;
  return v;
}

// Every record is on the rank owning its owner particle, exactly once over the ranks, with its
// state bit for bit.
void expect_records_follow_owners(const LocalDomain& d, const std::vector<PairHistoryRecord>& ref,
                                  const std::vector<WallHistoryRecord>& ref_walls) {
  const ParticleStore& p = d.particles();
  for (const PairHistoryRecord& r : d.pair_history()) {
    EXPECT_LT(p.index_of(r.owner), d.owned()) << "record (" << r.owner << ", " << r.other << ")";
    const auto it = std::find_if(ref.begin(), ref.end(), [&r](const PairHistoryRecord& q) {
      return q.owner == r.owner && q.other == r.other;
    });
    EXPECT_NE(it, ref.end());
    if (it != ref.end()) {
      EXPECT_TRUE(testing::same_history(*it, r));
    }
  }
  for (const WallHistoryRecord& r : d.wall_history()) {
    EXPECT_LT(p.index_of(r.particle), d.owned());
    const auto it =
        std::find_if(ref_walls.begin(), ref_walls.end(), [&r](const WallHistoryRecord& q) {
          return q.particle == r.particle && q.wall == r.wall && q.facet == r.facet;
        });
    EXPECT_NE(it, ref_walls.end());
    if (it != ref_walls.end()) {
      EXPECT_TRUE(testing::same_history(*it, r));
    }
  }
  std::vector<std::uint64_t> keys;
  for (const PairHistoryRecord& r : d.pair_history()) {
    keys.push_back(static_cast<std::uint64_t>(r.owner) << 32 | r.other);
  }
  std::vector<std::uint64_t> all = allgather(keys);
  std::sort(all.begin(), all.end());
  std::vector<std::uint64_t> ref_keys;
  for (const PairHistoryRecord& r : ref)
    ref_keys.push_back(static_cast<std::uint64_t>(r.owner) << 32 | r.other);
  std::sort(ref_keys.begin(), ref_keys.end());
  EXPECT_EQ(all, ref_keys);
  EXPECT_EQ(sum_over_ranks(d.wall_history().size()), ref_walls.size());
}

TEST_F(HistoryMigration, AContactAndABridgeAcrossTheCutKeepTheirHistory) {
  if (world().size < 2)
    GTEST_SKIP() << "needs two ranks";
  const SlabDecomposition slabs = uniform_slabs();
  const double cut = slabs.cuts()[0];
  // A dry contact across the first cut: A (25 um) below, B (15 um) above, overlapping 1 um;
  // A owns the pair (larger radius). A wet pair across it: C and D (15 um, gap 2 um) bridged;
  // D owns it (equal radii, larger id).
  ParticleStore ref;
  const ParticleId a = 40, b = 41, c = 50, dd = 51;
  ref.add_with_id(a, Vec3{100e-6, 100e-6, cut - 10e-6}, 25e-6, 1.8e-10);
  ref.add_with_id(b, Vec3{100e-6, 100e-6, cut + 29e-6}, 15e-6, 5e-11);
  ref.add_with_id(c, Vec3{50e-6, 50e-6, cut + 5e-6}, 15e-6, 5e-11);
  ref.add_with_id(dd, Vec3{50e-6, 50e-6, cut - 27e-6}, 15e-6, 5e-11);
  for (std::size_t i = 2; i < 4; ++i) {
    ref.wet()[i] = 1;
    ref.liquid_volume()[i] = 1.1e-15 * static_cast<double>(i);
  }
  ASSERT_TRUE(VerletList::owns(25e-6, a, 15e-6, b));
  ASSERT_TRUE(VerletList::owns(15e-6, dd, 15e-6, c));
  ContactState contact;
  contact.flags = ContactState::in_contact;
  contact.tangential_spring = {1.25e-8, -3.5e-9, 7.0e-10};
  ContactSweepState contact_sweep;
  contact_sweep.contact_force = {-2.0e-6, 1.0e-7, 4.4e-5};
  ContactState bridge;
  bridge.flags = ContactState::has_bridge;
  bridge.bridge_volume = 3.3e-16;
  bridge.bridge_age = 2.5e-4;
  ContactState wall_contact;
  wall_contact.flags = ContactState::in_contact;
  wall_contact.tangential_spring = {0.0, 1e-9, -2e-9};
  const std::vector<PairHistoryRecord> pairs = {{a, b, contact, contact_sweep},
                                                {dd, c, bridge, {}}};
  const std::vector<WallHistoryRecord> walls = {{b, 0, 12, wall_contact, {}}};

  // Everything starts on the last rank, then migrates.
  const bool last = world().rank == world().size - 1;
  LocalDomain d =
      last ? LocalDomain(testing::subset(ref, [](std::size_t) { return true; }), pairs, walls)
           : LocalDomain();
  SlabExchange exchange(MPI_COMM_WORLD);
  exchange.migrate(d, slabs);
  expect_records_follow_owners(d, pairs, walls);
  const int rank = world().rank;
  if (rank == 0) {
    // A and D live below the cut: both records are here, B's facet record is above.
    EXPECT_EQ(d.pair_history().size(), 2u);
    EXPECT_EQ(d.wall_history().size(), 0u);
  }
  if (rank == 1) {
    EXPECT_EQ(d.pair_history().size(), 0u);
    EXPECT_EQ(d.wall_history().size(), 1u);
  }
  const std::vector<LiquidItem> ref_items = liquid_items(ref, ref.size(), pairs);
  EXPECT_EQ(ordered_total(allgather(liquid_items(d.particles(), d.owned(), d.pair_history()))),
            ordered_total(ref_items));

  // Move the owners A and D across the cut, so that the pairs cross it the other way round.
  for (std::size_t i = 0; i < d.owned(); ++i) {
    const ParticleId id = d.particles().id()[i];
    if (id == a)
      d.particles().position()[i].z = cut + 10e-6;
    if (id == dd)
      d.particles().position()[i].z = cut + 7e-6;
    if (id == b)
      d.particles().position()[i].z = cut - 29e-6;
  }
  exchange.migrate(d, slabs);
  expect_records_follow_owners(d, pairs, walls);
  if (rank == 0) {
    EXPECT_EQ(d.pair_history().size(), 0u);
    EXPECT_EQ(d.wall_history().size(), 1u); // with B, now below
  }
  if (rank == 1) {
    EXPECT_EQ(d.pair_history().size(), 2u);
  }
  EXPECT_EQ(ordered_total(allgather(liquid_items(d.particles(), d.owned(), d.pair_history()))),
            ordered_total(ref_items));
  // The ghosts carry no history: the liquid counted on each rank does not change with them.
  const double before = d.liquid_volume_m3();
  exchange.exchange_ghosts(d, slabs);
  EXPECT_GT(sum_over_ranks(d.ghosts()), 0u);
  EXPECT_EQ(d.liquid_volume_m3(), before);
  EXPECT_EQ(sum_over_ranks(d.pair_history().size()), 2u);
}

TEST_F(HistoryMigration, RandomHistoryFollowsItsOwnersAndLiquidIsConservedExactly) {
  const ParticleStore ref = testing::random_polydisperse(2500, box, 201);
  const std::vector<PairHistoryRecord> pairs =
      testing::random_pair_records(ref, range.wet_range, 202);
  std::vector<WallHistoryRecord> walls;
  Rng rng(203);
  for (std::size_t k = 0; k < ref.size(); k += 13) {
    walls.push_back({ref.id()[k], static_cast<std::uint32_t>(k % 3), static_cast<std::uint32_t>(k),
                     testing::random_state(rng, true, false), testing::random_sweep(rng, true)});
  }
  std::size_t bridges = 0, crossing = 0;
  SlabDecomposition slabs = uniform_slabs();
  slabs.balance(ref.position());
  for (const PairHistoryRecord& r : pairs) {
    bridges += r.state.bridged() ? 1 : 0;
    crossing += slabs.owner(ref.position()[ref.index_of(r.owner)]) !=
                        slabs.owner(ref.position()[ref.index_of(r.other)])
                    ? 1
                    : 0;
  }
  ASSERT_GT(bridges, 20u);
  if (world().size > 1) {
    ASSERT_GT(crossing, 5u); // pairs across a cut
  }
  const std::vector<LiquidItem> ref_items = liquid_items(ref, ref.size(), pairs);

  LocalDomain d = testing::scattered(ref, pairs, walls);
  SlabExchange exchange(MPI_COMM_WORLD);
  exchange.migrate(d, slabs);
  expect_records_follow_owners(d, pairs, walls);
  // Exact conservation: the same liquid items over the ranks as in the reference, bit for bit
  // (so the totals in key order are equal), each bridge once.
  std::vector<LiquidItem> all = allgather(liquid_items(d.particles(), d.owned(), d.pair_history()));
  EXPECT_EQ(all.size(), ref_items.size()); // the same on every rank
  std::vector<LiquidItem> sorted_ref = ref_items;
  std::sort(all.begin(), all.end());
  std::sort(sorted_ref.begin(), sorted_ref.end());
  for (std::size_t k = 0; k < std::min(all.size(), sorted_ref.size()); ++k) {
    EXPECT_EQ(all[k].owner, sorted_ref[k].owner);
    EXPECT_EQ(all[k].other, sorted_ref[k].other);
    EXPECT_TRUE(testing::same_bits(all[k].volume_m3, sorted_ref[k].volume_m3));
  }
  EXPECT_EQ(ordered_total(all), ordered_total(ref_items));
  // The per-rank figure, summed over ranks, agrees to round-off (its order of sums differs).
  double total = d.liquid_volume_m3();
  MPI_Allreduce(MPI_IN_PLACE, &total, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_NEAR(total, ordered_total(ref_items), 1e-12 * ordered_total(ref_items));

  // Rebalance to other cuts and migrate again: history and liquid follow.
  SlabSettings s = slabs.settings();
  SlabDecomposition shifted(s, std::vector<double>(slabs.cuts().begin(), slabs.cuts().end()));
  if (world().size > 1) {
    std::vector<double> cuts(slabs.cuts().begin(), slabs.cuts().end());
    cuts.front() -= 70e-6;
    shifted.set_cuts(cuts);
  }
  exchange.migrate(d, shifted);
  expect_records_follow_owners(d, pairs, walls);
  EXPECT_EQ(sum_over_ranks(d.owned()), ref.size());
  EXPECT_EQ(ordered_total(allgather(liquid_items(d.particles(), d.owned(), d.pair_history()))),
            ordered_total(ref_items));
}

} // namespace
} // namespace granudrum
