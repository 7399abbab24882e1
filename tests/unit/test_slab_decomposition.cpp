// The MPI-free half of the domain decomposition: count-balanced slab cuts, owner and halo
// look-ups, the imbalance figure and the rebalance decision; packing particles and history bit
// for bit and refusing malformed buffers; migration and ghost exchange between LocalDomains
// whose buffers are passed by hand (what the MPI layer does between ranks).
#include "granudrum/core/error.hpp"
#include "granudrum/core/rng.hpp"
#include "granudrum/neighbor/verlet_list.hpp"
#include "granudrum/parallel/local_domain.hpp"
#include "granudrum/parallel/particle_pack.hpp"
#include "granudrum/parallel/slab_decomposition.hpp"
#include "support/slab_systems.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <vector>

namespace granudrum {
namespace {

using testing::random_polydisperse;
using testing::same_particle;

constexpr double inf = std::numeric_limits<double>::infinity();
const Vec3 box{200e-6, 200e-6, 600e-6}; // m

SlabSettings settings(int ranks, double halo_m) {
  SlabSettings s;
  s.ranks = ranks;
  s.halo_width_m = halo_m;
  return s;
}

std::vector<std::size_t> owner_counts(const SlabDecomposition& d, const ParticleStore& p) {
  std::vector<std::size_t> counts(static_cast<std::size_t>(d.ranks()), 0);
  for (const Vec3& x : p.position())
    ++counts[static_cast<std::size_t>(d.owner(x))];
  return counts;
}

TEST(SlabDecomposition, HaloIsTheLargestInteractionReach) {
  NeighborRange range;
  range.skin = 2.5e-6;
  range.wet_range = 4e-6;
  EXPECT_DOUBLE_EQ(halo_width_for(25e-6, range), 2 * 25e-6 + 2.5e-6 + 4e-6);
}

TEST(SlabDecomposition, OwnerOfACoordinateAndTheOpenEndSlabs) {
  const SlabDecomposition d(settings(3, 10e-6), {100e-6, 200e-6});
  EXPECT_EQ(d.owner(-1.0), 0);
  EXPECT_EQ(d.owner(std::nextafter(100e-6, 0.0)), 0);
  EXPECT_EQ(d.owner(100e-6), 1); // a coordinate on a cut belongs to the slab above
  EXPECT_EQ(d.owner(199e-6), 1);
  EXPECT_EQ(d.owner(200e-6), 2);
  EXPECT_EQ(d.owner(1.0), 2);
  EXPECT_EQ(d.owner(Vec3{1.0, 1.0, 150e-6}), 1); // the z axis by default
  // A particle at infinity or at NaN is broken, not far away.
  EXPECT_THROW(d.owner(std::nan("")), SimulationError);
  EXPECT_THROW(d.owner(inf), SimulationError);
  EXPECT_THROW(d.owner(-inf), SimulationError);
  EXPECT_EQ(d.slab_lo(0), -inf);
  EXPECT_EQ(d.slab_hi(0), 100e-6);
  EXPECT_EQ(d.slab_lo(2), 200e-6);
  EXPECT_EQ(d.slab_hi(2), inf);

  SlabSettings sx = settings(2, 10e-6);
  sx.axis = SlabAxis::x;
  const SlabDecomposition dx(sx, {0.0});
  EXPECT_EQ(dx.owner(Vec3{-1e-6, 5.0, 5.0}), 0);
  EXPECT_EQ(dx.owner(Vec3{1e-6, -5.0, -5.0}), 1);
}

TEST(SlabDecomposition, HaloRanksAreTheNeighboursWithinOneHaloWidth) {
  const SlabDecomposition d(settings(3, 30e-6), {100e-6, 200e-6});
  // Rank 1 owns [100, 200) um: within 30 um of 100 um it is in rank 0's halo, within 30 um of
  // 200 um in rank 2's.
  HaloRanks h = d.halo_ranks(150e-6);
  EXPECT_EQ(h.below, HaloRanks::no_rank);
  EXPECT_EQ(h.above, HaloRanks::no_rank);
  h = d.halo_ranks(120e-6);
  EXPECT_EQ(h.below, 0);
  EXPECT_EQ(h.above, HaloRanks::no_rank);
  h = d.halo_ranks(190e-6);
  EXPECT_EQ(h.below, HaloRanks::no_rank);
  EXPECT_EQ(h.above, 2);
  h = d.halo_ranks(80e-6); // rank 0, 20 um below its upper cut
  EXPECT_EQ(h.below, HaloRanks::no_rank);
  EXPECT_EQ(h.above, 1);
  h = d.halo_ranks(60e-6);
  EXPECT_EQ(h.above, HaloRanks::no_rank);
  h = d.halo_ranks(-1.0); // the open end slab has no rank below
  EXPECT_EQ(h.below, HaloRanks::no_rank);
  // A slab narrower than two halos: the middle of it is in both neighbours' halos.
  const SlabDecomposition narrow(settings(3, 30e-6), {100e-6, 140e-6});
  h = narrow.halo_ranks(120e-6);
  EXPECT_EQ(h.below, 0);
  EXPECT_EQ(h.above, 2);
}

TEST(SlabDecomposition, CutsCloserThanTheHaloAreRefused) {
  EXPECT_THROW(SlabDecomposition(settings(3, 30e-6), {100e-6, 120e-6}), Error);
  EXPECT_THROW(SlabDecomposition(settings(3, 30e-6), {100e-6}), Error);       // count
  EXPECT_THROW(SlabDecomposition(settings(2, 30e-6), {std::nan("")}), Error); // not finite
  EXPECT_THROW(SlabDecomposition(settings(0, 30e-6), {}), Error);             // no rank
  EXPECT_THROW(SlabDecomposition(settings(2, -1.0), {0.0}), Error);           // halo < 0
  SlabSettings s = settings(2, 1e-6);
  s.rebalance_threshold = 0.9;
  EXPECT_THROW(SlabDecomposition(s, {0.0}), Error);
  EXPECT_NO_THROW(SlabDecomposition(settings(1, 30e-6), {}));
}

TEST(SlabDecomposition, UniformCutsSpanTheExtent) {
  const auto d = SlabDecomposition::uniform(settings(4, 10e-6), 0.0, 400e-6);
  ASSERT_EQ(d.cuts().size(), 3u);
  EXPECT_DOUBLE_EQ(d.cuts()[0], 100e-6);
  EXPECT_DOUBLE_EQ(d.cuts()[1], 200e-6);
  EXPECT_DOUBLE_EQ(d.cuts()[2], 300e-6);
  // Too short for the halo: the cuts are pushed apart to one halo width.
  const auto tight = SlabDecomposition::uniform(settings(4, 50e-6), 0.0, 100e-6);
  for (std::size_t k = 1; k < tight.cuts().size(); ++k) {
    EXPECT_GE(tight.cuts()[k] - tight.cuts()[k - 1], 50e-6);
  }
}

TEST(SlabDecomposition, BalanceGivesEverySlabTheSameCount) {
  const ParticleStore p = random_polydisperse(1200, box, 11);
  for (int ranks : {1, 2, 3, 4, 6}) {
    auto d = SlabDecomposition::uniform(settings(ranks, 60e-6), 0.0, 1.0); // far off at first
    d.balance(p.position());
    const auto counts = owner_counts(d, p);
    for (std::size_t c : counts)
      EXPECT_EQ(c, 1200u / static_cast<std::size_t>(ranks)) << ranks;
    EXPECT_DOUBLE_EQ(SlabDecomposition::imbalance(counts), 1.0);
  }
}

TEST(SlabDecomposition, BalanceByWeight) {
  const ParticleStore p = random_polydisperse(1000, box, 12);
  // Particles in the upper half weigh 3: the cut moves up until both weights are equal.
  std::vector<double> w(p.size());
  for (std::size_t i = 0; i < p.size(); ++i)
    w[i] = p.position()[i].z > 300e-6 ? 3.0 : 1.0;
  auto d = SlabDecomposition::uniform(settings(2, 60e-6), 0.0, 600e-6);
  d.balance(p.position(), w);
  double weight[2] = {0.0, 0.0};
  for (std::size_t i = 0; i < p.size(); ++i)
    weight[d.owner(p.position()[i])] += w[i];
  EXPECT_LE(std::abs(weight[0] - weight[1]), 3.0); // one particle's weight at most
  EXPECT_GT(d.cuts()[0], 300e-6);
  EXPECT_THROW(d.balance(p.position(), std::vector<double>(3, 1.0)), Error); // one per position
}

TEST(SlabDecomposition, BalanceOfADenseLayerKeepsTheCutsOneHaloApart) {
  // Every particle within 20 um along z: balanced slabs would be far narrower than the halo.
  ParticleStore p = random_polydisperse(400, Vec3{200e-6, 200e-6, 20e-6}, 13);
  auto d = SlabDecomposition::uniform(settings(4, 60e-6), 0.0, 600e-6);
  d.balance(p.position());
  for (std::size_t k = 1; k < d.cuts().size(); ++k) {
    EXPECT_GE(d.cuts()[k] - d.cuts()[k - 1], 60e-6);
  }
  EXPECT_GT(SlabDecomposition::imbalance(owner_counts(d, p)), 1.1); // shown, not hidden
}

TEST(SlabDecomposition, HistogramBalanceIsCloseToTheExactOne) {
  const ParticleStore p = random_polydisperse(20000, box, 14);
  AxisHistogram h(0.0, box.z, 1024);
  h.add(p.position(), SlabAxis::z);
  double total = 0.0;
  for (double w : h.weight)
    total += w;
  EXPECT_EQ(total, 20000.0);
  auto d = SlabDecomposition::uniform(settings(4, 60e-6), 0.0, 1.0);
  d.balance(h);
  EXPECT_LT(SlabDecomposition::imbalance(owner_counts(d, p)), 1.01);
  EXPECT_THROW(AxisHistogram(1.0, 0.0, 8), Error);
  EXPECT_THROW(AxisHistogram(0.0, 1.0, 0), Error);
}

TEST(SlabDecomposition, ImbalanceAndTheRebalanceDecision) {
  EXPECT_DOUBLE_EQ(SlabDecomposition::imbalance(std::vector<std::size_t>{10, 10}), 1.0);
  EXPECT_DOUBLE_EQ(SlabDecomposition::imbalance(std::vector<std::size_t>{15, 5}), 1.5);
  EXPECT_DOUBLE_EQ(SlabDecomposition::imbalance(std::vector<std::size_t>{30, 0, 0}), 3.0);
  EXPECT_DOUBLE_EQ(SlabDecomposition::imbalance(std::vector<std::size_t>{0, 0}), 1.0);
  EXPECT_DOUBLE_EQ(SlabDecomposition::imbalance(std::vector<std::size_t>{}), 1.0);
  const SlabDecomposition d(settings(2, 1e-6), {0.0});
  EXPECT_DOUBLE_EQ(d.rebalance_threshold(), 1.1);                     // the default
  EXPECT_FALSE(d.needs_rebalance(std::vector<std::size_t>{105, 95})); // 1.05
  EXPECT_TRUE(d.needs_rebalance(std::vector<std::size_t>{120, 80}));  // 1.2
  SlabSettings loose = settings(2, 1e-6);
  loose.rebalance_threshold = 1.5;
  EXPECT_FALSE(SlabDecomposition(loose, {0.0}).needs_rebalance(std::vector<std::size_t>{120, 80}));
}

// ---- packing ---------------------------------------------------------------------------------

TEST(ParticlePack, EveryFieldRoundTripsBitForBit) {
  const ParticleStore p = random_polydisperse(500, box, 21);
  BinaryWriter out;
  for (std::size_t i = 0; i < p.size(); ++i)
    pack_particle(out, p, i);
  EXPECT_EQ(out.bytes().size(), p.size() * packed_particle_bytes);
  BinaryReader in(out.bytes(), "test");
  ParticleStore q;
  for (std::size_t i = 0; i < p.size(); ++i)
    EXPECT_EQ(unpack_particle(in, q), i);
  EXPECT_TRUE(in.at_end());
  ASSERT_EQ(q.size(), p.size());
  for (std::size_t i = 0; i < p.size(); ++i)
    EXPECT_TRUE(same_particle(p, i, q, i)) << i;
}

TEST(ParticlePack, HistoryRecordsRoundTripBitForBit) {
  Rng rng(22);
  const PairHistoryRecord pair{40, 9, testing::random_state(rng, true, true),
                               testing::random_sweep(rng, true)};
  const WallHistoryRecord wall{12, 1, 77, testing::random_state(rng, true, false),
                               testing::random_sweep(rng, true)};
  BinaryWriter out;
  pack_record(out, pair);
  pack_record(out, wall);
  EXPECT_EQ(out.bytes().size(), packed_pair_record_bytes + packed_wall_record_bytes);
  BinaryReader in(out.bytes(), "test");
  const PairHistoryRecord p2 = unpack_pair_record(in);
  const WallHistoryRecord w2 = unpack_wall_record(in);
  EXPECT_TRUE(in.at_end());
  EXPECT_EQ(p2.owner, 40u);
  EXPECT_EQ(p2.other, 9u);
  EXPECT_TRUE(testing::same_history(p2, pair));
  EXPECT_EQ(w2.particle, 12u);
  EXPECT_EQ(w2.wall, 1u);
  EXPECT_EQ(w2.facet, 77u);
  EXPECT_TRUE(testing::same_history(w2, wall));
}

// A migration buffer with every particle of `p` and the given records (what pack_emigrants
// writes when every particle leaves).
std::string migration_buffer(const ParticleStore& p, const std::vector<PairHistoryRecord>& pairs,
                             const std::vector<WallHistoryRecord>& walls) {
  LocalDomain from(p, pairs, walls);
  const SlabDecomposition d(settings(2, 1e-6), {-1.0}); // everything above the cut: rank 1
  BinaryWriter below, above;
  from.pack_emigrants(d, 0, below, above);
  EXPECT_TRUE(below.bytes().empty());
  EXPECT_EQ(from.owned(), 0u);
  return above.take();
}

TEST(ParticlePack, MalformedMigrationBuffersAreRefusedAndChangeNothing) {
  const ParticleStore p = random_polydisperse(6, box, 23);
  Rng rng(24);
  const auto owns = [&p](std::size_t a, std::size_t b) {
    return VerletList::owns(p.radius()[a], p.id()[a], p.radius()[b], p.id()[b]);
  };
  const std::size_t a = owns(0, 1) ? 0 : 1, b = owns(0, 1) ? 1 : 0;
  const std::vector<PairHistoryRecord> pairs = {{p.id()[a], p.id()[b],
                                                 testing::random_state(rng, true, false),
                                                 testing::random_sweep(rng, true)}};
  const std::vector<WallHistoryRecord> walls = {
      {p.id()[2], 0, 3, testing::random_state(rng, true, false), testing::random_sweep(rng, true)}};
  const std::string good = migration_buffer(p, pairs, walls);

  // The receiving domain already owns one particle (id 1, which p does not use).
  ParticleStore resident;
  resident.add_with_id(1, Vec3{}, 5e-6, 1e-12);
  const auto expect_refused = [&](const std::string& bytes, const char* why) {
    LocalDomain to(resident);
    EXPECT_THROW(to.unpack_immigrants(bytes), Error) << why;
    EXPECT_EQ(to.owned(), 1u) << why;
    EXPECT_EQ(to.particles().size(), 1u) << why;
    EXPECT_EQ(to.particles().index_of(p.id()[0]), to.particles().size()) << why;
    EXPECT_TRUE(to.pair_history().empty()) << why;
    EXPECT_TRUE(to.wall_history().empty()) << why;
  };

  // Every truncation.
  for (std::size_t n = 1; n < good.size(); ++n)
    expect_refused(good.substr(0, n), "truncated");
  std::string bad = good;
  bad[0] ^= 0x01;
  expect_refused(bad, "magic");
  bad = good;
  bad[4] = 2; // the ghost kind
  expect_refused(bad, "kind");
  expect_refused(good + '\0', "trailing byte");
  bad = good;
  bad[8] = static_cast<char>(0xff); // particle count far beyond the bytes
  expect_refused(bad, "count");
  bad = good;
  bad[16 + 4] = 2; // the wet flag of the first particle
  expect_refused(bad, "wet flag");
  bad = good;
  bad[16 + packed_particle_bytes * 6 + 8 + packed_pair_record_bytes - 1] = 0x40; // unknown flag bit
  expect_refused(bad, "contact flags");
  {
    // The pair record's owner is not among the buffer's particles.
    std::vector<PairHistoryRecord> stray = pairs;
    stray[0].owner = 100000;
    BinaryWriter w;
    put_pack_header(w, PackKind::migration);
    put_pack_count(w, p.size());
    for (std::size_t i = 0; i < p.size(); ++i)
      pack_particle(w, p, i);
    put_pack_count(w, 1);
    pack_record(w, stray[0]);
    put_pack_count(w, 0);
    expect_refused(w.bytes(), "record without its owner");
    // The record's orientation reversed: the other particle owns the pair.
    BinaryWriter r;
    put_pack_header(r, PackKind::migration);
    put_pack_count(r, p.size());
    for (std::size_t i = 0; i < p.size(); ++i)
      pack_particle(r, p, i);
    put_pack_count(r, 1);
    pack_record(r,
                PairHistoryRecord{pairs[0].other, pairs[0].owner, pairs[0].state, pairs[0].sweep});
    put_pack_count(r, 0);
    expect_refused(r.bytes(), "reversed record");
  }
  {
    // A particle id that the receiving domain already owns.
    LocalDomain to(testing::subset(p, [](std::size_t i) { return i == 3; }));
    EXPECT_THROW(to.unpack_immigrants(good), Error);
    EXPECT_EQ(to.particles().size(), 1u);
  }
  // The good buffer: every particle and record arrives.
  LocalDomain to(resident);
  EXPECT_EQ(to.unpack_immigrants(good), p.size());
  EXPECT_EQ(to.owned(), 7u);
  ASSERT_EQ(to.pair_history().size(), 1u);
  EXPECT_TRUE(testing::same_history(to.pair_history()[0], pairs[0]));
  ASSERT_EQ(to.wall_history().size(), 1u);
  for (std::size_t i = 0; i < p.size(); ++i) {
    EXPECT_TRUE(same_particle(p, i, to.particles(), to.particles().index_of(p.id()[i])));
  }
  EXPECT_EQ(to.unpack_immigrants(""), 0u); // nothing sent
}

TEST(LocalDomain, RecordsMustBelongToTheDomainsParticles) {
  const ParticleStore p = random_polydisperse(3, box, 26);
  EXPECT_THROW(LocalDomain(p, {{12345, p.id()[0], {}, {}}}), Error);
  EXPECT_THROW(LocalDomain(p, {}, {{12345, 0, 0, {}, {}}}), Error);
  const auto owns01 = VerletList::owns(p.radius()[0], p.id()[0], p.radius()[1], p.id()[1]);
  const ParticleId owner = owns01 ? p.id()[0] : p.id()[1], other = owns01 ? p.id()[1] : p.id()[0];
  EXPECT_NO_THROW(LocalDomain(p, {{owner, other, {}, {}}}));
  EXPECT_THROW(LocalDomain(p, {{other, owner, {}, {}}}), Error); // wrong orientation
}

// ---- migration and ghosts between hand-passed domains ------------------------------------------

struct TwoRanks {
  SlabDecomposition slabs;
  LocalDomain rank[2];
};

// Passes the buffers of pack_emigrants between two domains (what SlabExchange::migrate does).
void migrate(TwoRanks& t) {
  BinaryWriter below[2], above[2];
  for (int r = 0; r < 2; ++r)
    t.rank[r].pack_emigrants(t.slabs, r, below[r], above[r]);
  EXPECT_TRUE(below[0].bytes().empty());
  EXPECT_TRUE(above[1].bytes().empty());
  t.rank[1].unpack_immigrants(above[0].bytes());
  t.rank[0].unpack_immigrants(below[1].bytes());
}

void exchange_ghosts(TwoRanks& t) {
  BinaryWriter below[2], above[2];
  for (int r = 0; r < 2; ++r)
    t.rank[r].pack_ghosts(t.slabs, r, below[r], above[r]);
  t.rank[0].unpack_ghosts("", below[1].bytes());
  t.rank[1].unpack_ghosts(above[0].bytes(), "");
}

TEST(LocalDomain, MigrationAndGhostsBetweenTwoDomainsMatchTheOneDomainReference) {
  const ParticleStore ref = random_polydisperse(800, box, 31);
  const double halo = halo_width_for(25e-6, NeighborRange{2.5e-6, 4e-6});
  TwoRanks t{SlabDecomposition(settings(2, halo), {0.0}), {}};
  t.slabs.balance(ref.position());
  const std::vector<PairHistoryRecord> records = testing::random_pair_records(ref, 5e-6, 32);
  ASSERT_GT(records.size(), 50u);
  // Start from an arbitrary split (alternate particles), each record with its owner.
  for (int r = 0; r < 2; ++r) {
    ParticleStore mine =
        testing::subset(ref, [r](std::size_t i) { return static_cast<int>(i % 2) == r; });
    std::vector<PairHistoryRecord> my_records;
    for (const auto& rec : records) {
      if (mine.index_of(rec.owner) < mine.size())
        my_records.push_back(rec);
    }
    t.rank[r] = LocalDomain(std::move(mine), std::move(my_records));
  }
  migrate(t);
  std::size_t owned = 0, kept_records = 0;
  for (int r = 0; r < 2; ++r) {
    const ParticleStore& p = t.rank[r].particles();
    owned += t.rank[r].owned();
    kept_records += t.rank[r].pair_history().size();
    EXPECT_EQ(t.rank[r].misplaced(t.slabs, r), 0u);
    for (std::size_t i = 0; i < p.size(); ++i) {
      const std::size_t k = ref.index_of(p.id()[i]);
      ASSERT_LT(k, ref.size());
      EXPECT_EQ(t.slabs.owner(ref.position()[k]), r);
      EXPECT_TRUE(same_particle(ref, k, p, i));
    }
    for (const auto& rec : t.rank[r].pair_history())
      EXPECT_LT(p.index_of(rec.owner), p.size());
  }
  EXPECT_EQ(owned, ref.size());
  EXPECT_EQ(kept_records, records.size());

  exchange_ghosts(t);
  for (int r = 0; r < 2; ++r) {
    std::set<ParticleId> expected, got;
    for (std::size_t k = 0; k < ref.size(); ++k) {
      const double z = ref.position()[k].z, cut = t.slabs.cuts()[0];
      const bool other_side = r == 0 ? z >= cut : z < cut;
      if (other_side && std::abs(z - cut) <= halo)
        expected.insert(ref.id()[k]);
    }
    const ParticleStore& p = t.rank[r].particles();
    for (std::size_t i = t.rank[r].owned(); i < p.size(); ++i) {
      got.insert(p.id()[i]);
      EXPECT_TRUE(same_particle(ref, ref.index_of(p.id()[i]), p, i));
    }
    EXPECT_EQ(got, expected) << "rank " << r;
    EXPECT_GT(got.size(), 0u);
  }
  // The update: move every owned particle, then refresh the ghosts.
  for (int r = 0; r < 2; ++r) {
    LocalDomain& d = t.rank[r];
    for (std::size_t i = 0; i < d.owned(); ++i) {
      d.particles().position()[i] += Vec3{1e-7, -2e-7, 3e-7};
      d.particles().velocity()[i] = Vec3{static_cast<double>(d.particles().id()[i]), 0.0, 1.0};
    }
  }
  BinaryWriter below[2], above[2];
  for (int r = 0; r < 2; ++r)
    t.rank[r].pack_ghost_update(below[r], above[r]);
  t.rank[0].unpack_ghost_update("", below[1].bytes());
  t.rank[1].unpack_ghost_update(above[0].bytes(), "");
  for (int r = 0; r < 2; ++r) {
    const LocalDomain& d = t.rank[r];
    const LocalDomain& o = t.rank[1 - r];
    for (std::size_t i = d.owned(); i < d.particles().size(); ++i) {
      const std::size_t j = o.particles().index_of(d.particles().id()[i]);
      ASSERT_LT(j, o.owned());
      EXPECT_TRUE(same_particle(o.particles(), j, d.particles(), i));
    }
  }
  // A ghost update that does not match the ghost list is refused.
  EXPECT_THROW(t.rank[1].unpack_ghost_update("", ""), Error);
  EXPECT_THROW(t.rank[0].unpack_ghost_update("", above[0].bytes()), Error);
}

TEST(LocalDomain, LiquidOfABridgeIsCountedOnceByItsOwner) {
  ParticleStore p;
  p.add_with_id(1, Vec3{0, 0, -10e-6}, 15e-6, 1e-11);
  p.add_with_id(2, Vec3{0, 0, 10e-6}, 15e-6, 1e-11);
  p.liquid_volume()[0] = 1e-16;
  p.liquid_volume()[1] = 2e-16;
  ContactState bridge;
  bridge.flags = ContactState::has_bridge;
  bridge.bridge_volume = 5e-16;
  ContactState gone = bridge;
  gone.flags = 0; // a record without a bridge holds no liquid
  TwoRanks t{SlabDecomposition(settings(2, 40e-6), {0.0}), {}};
  t.rank[0] = LocalDomain(p, {{2, 1, bridge, {}}});
  t.rank[1] = LocalDomain(ParticleStore{});
  migrate(t);
  exchange_ghosts(t); // each rank now holds the other particle as a ghost, with its liquid
  EXPECT_EQ(t.rank[0].ghosts(), 1u);
  EXPECT_EQ(t.rank[1].ghosts(), 1u);
  EXPECT_EQ(t.rank[0].pair_history().size(), 0u);
  ASSERT_EQ(t.rank[1].pair_history().size(), 1u); // with its owner, particle 2
  EXPECT_DOUBLE_EQ(t.rank[0].liquid_volume_m3(), 1e-16);
  EXPECT_DOUBLE_EQ(t.rank[1].liquid_volume_m3(), 2e-16 + 5e-16);
  t.rank[1].pair_history()[0].state = gone;
  EXPECT_DOUBLE_EQ(t.rank[1].liquid_volume_m3(), 2e-16);
}

TEST(LocalDomain, NonFinitePositionsAndRecordsOfAbsentParticlesStopMigrationUnchanged) {
  ParticleStore p = random_polydisperse(10, box, 41);
  p.position()[4].z = std::nan("");
  LocalDomain d(p);
  const SlabDecomposition slabs(settings(2, 60e-6), {300e-6});
  BinaryWriter below, above;
  EXPECT_THROW(d.pack_emigrants(slabs, 0, below, above), SimulationError);
  EXPECT_EQ(d.owned(), 10u);
  LocalDomain e(random_polydisperse(10, box, 42));
  e.pair_history().push_back({99999, 7, {}, {}});
  EXPECT_THROW(e.pack_emigrants(slabs, 0, below, above), Error);
  EXPECT_EQ(e.owned(), 10u);
  // Ghosts before migration: a particle outside the rank's slab is refused.
  LocalDomain g(random_polydisperse(50, box, 43));
  EXPECT_THROW(g.pack_ghosts(slabs, 0, below, above), Error);
}

} // namespace
} // namespace granudrum
