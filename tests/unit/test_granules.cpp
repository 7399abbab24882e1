// Unit tests of the granule analysis (docs/study.md §7): UnionFind against breadth-first search on
// random graphs; GranuleTracker on scripted histories (accretion, erosion, splits and ties, merges,
// disappearance), against a brute-force reference on long random histories (identity, labels,
// N_g = N_g0 + N_g+ - N_g-), and through serialize/deserialize for exact restarts.
#include "granudrum/analysis/granule_tracker.hpp"
#include "granudrum/analysis/union_find.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/core/rng.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <iterator>
#include <map>
#include <numeric>
#include <optional>
#include <queue>
#include <set>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace granudrum {
namespace {

using Bond = GranuleTracker::Bond;
using Ids = std::vector<ParticleId>;

// ---------------------------------------------------------------------------------------------
// UnionFind

// Component label of each vertex = smallest vertex of its component, by BFS.
std::vector<std::size_t>
bfs_components(std::size_t n, const std::vector<std::pair<std::size_t, std::size_t>>& edges) {
  std::vector<std::vector<std::size_t>> adj(n);
  for (const auto& [a, b] : edges) {
    adj[a].push_back(b);
    adj[b].push_back(a);
  }
  std::vector<std::size_t> label(n, n);
  for (std::size_t s = 0; s < n; ++s) {
    if (label[s] != n)
      continue;
    std::queue<std::size_t> q;
    q.push(s);
    label[s] = s;
    while (!q.empty()) {
      const std::size_t u = q.front();
      q.pop();
      for (const std::size_t v : adj[u]) {
        if (label[v] == n) {
          label[v] = s;
          q.push(v);
        }
      }
    }
  }
  return label;
}

TEST(UnionFind, SingletonsAfterReset) {
  UnionFind uf(5);
  EXPECT_EQ(uf.size(), 5u);
  EXPECT_EQ(uf.set_count(), 5u);
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(uf.find(i), i);
    EXPECT_EQ(uf.size_of(i), 1u);
  }
  EXPECT_TRUE(uf.unite(0, 3));
  EXPECT_FALSE(uf.unite(3, 0));
  EXPECT_TRUE(uf.same(0, 3));
  EXPECT_EQ(uf.size_of(3), 2u);
  EXPECT_EQ(uf.set_count(), 4u);
  uf.reset(3);
  EXPECT_EQ(uf.size(), 3u);
  EXPECT_EQ(uf.set_count(), 3u);
  EXPECT_FALSE(uf.same(0, 1));
  uf.reset(0);
  EXPECT_EQ(uf.set_count(), 0u);
}

TEST(UnionFind, MatchesBreadthFirstSearchOnRandomGraphs) {
  UnionFind uf; // one forest reused across graphs, as the tracker does
  for (std::uint64_t seed = 1; seed <= 120; ++seed) {
    Rng rng(seed);
    const std::size_t n = 1 + static_cast<std::size_t>(rng.below(2000));
    // Sparse (around and below the percolation threshold, mean degree < 2) through dense.
    const double mean_degree = seed % 3 == 0   ? rng.uniform(0.0, 1.5)
                               : seed % 3 == 1 ? rng.uniform(0.8, 3.0)
                                               : rng.uniform(3.0, 40.0);
    const auto m = static_cast<std::size_t>(mean_degree * static_cast<double>(n) / 2.0);
    std::vector<std::pair<std::size_t, std::size_t>> edges;
    for (std::size_t e = 0; e < m; ++e) {
      edges.emplace_back(static_cast<std::size_t>(rng.below(n)),
                         static_cast<std::size_t>(rng.below(n)));
    }
    const auto ref = bfs_components(n, edges);

    uf.reset(n);
    std::size_t merges = 0;
    for (const auto& [a, b] : edges)
      merges += uf.unite(a, b) ? 1 : 0;

    std::map<std::size_t, std::size_t> ref_size;
    for (const std::size_t l : ref)
      ++ref_size[l];
    ASSERT_EQ(uf.set_count(), ref_size.size()) << "seed " << seed;
    ASSERT_EQ(uf.set_count(), n - merges);
    // Same partition: the representative maps one-to-one onto the BFS label.
    std::map<std::size_t, std::size_t> root_of_label;
    std::set<std::size_t> roots;
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t r = uf.find(i);
      const auto [it, inserted] = root_of_label.emplace(ref[i], r);
      ASSERT_EQ(it->second, r) << "seed " << seed << " vertex " << i;
      if (inserted) {
        ASSERT_TRUE(roots.insert(r).second) << "seed " << seed << ": two components share a root";
      }
      ASSERT_EQ(uf.size_of(i), ref_size[ref[i]]);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// GranuleTracker: helpers

Ids range(ParticleId lo, ParticleId hi) { // [lo, hi)
  Ids v(hi - lo);
  std::iota(v.begin(), v.end(), lo);
  return v;
}

Ids join(std::initializer_list<Ids> parts) {
  Ids v;
  for (const Ids& p : parts)
    v.insert(v.end(), p.begin(), p.end());
  return v;
}

// Bonds joining ids into one cluster: a star around the first, so removing one leaf detaches
// exactly that particle.
void star(std::vector<Bond>& bonds, const Ids& ids) {
  for (std::size_t k = 1; k < ids.size(); ++k)
    bonds.push_back({ids[0], ids[k]});
}

std::vector<Bond> stars(std::initializer_list<Ids> groups) {
  std::vector<Bond> bonds;
  for (const Ids& g : groups)
    star(bonds, g);
  return bonds;
}

// Brute-force reference of one sample: BFS clusters, identity and labels by the docs/study.md §7
// rule.
struct Reference {
  Ids members;
  std::vector<std::int32_t> labels;
  std::size_t clusters = 0;
  std::size_t largest = 0;
};

Reference reference(const Ids& previous, const Ids& wet, const std::vector<Bond>& bonds) {
  std::map<ParticleId, std::size_t> index;
  for (std::size_t i = 0; i < wet.size(); ++i)
    index[wet[i]] = i;
  std::vector<std::pair<std::size_t, std::size_t>> edges;
  for (const Bond& b : bonds)
    edges.emplace_back(index.at(b.a), index.at(b.b));
  const auto comp = bfs_components(wet.size(), edges);
  std::map<std::size_t, Ids> groups;
  for (std::size_t i = 0; i < wet.size(); ++i)
    groups[comp[i]].push_back(wet[i]);
  struct Group {
    std::size_t key;
    std::size_t prev;
    std::size_t size;
    ParticleId smallest;
  };
  std::vector<Group> gs;
  Reference r;
  for (auto& [key, ids] : groups) {
    std::sort(ids.begin(), ids.end());
    std::size_t prev = 0;
    for (const ParticleId id : ids)
      prev += std::binary_search(previous.begin(), previous.end(), id) ? 1 : 0;
    gs.push_back({key, prev, ids.size(), ids.front()});
    r.largest = std::max(r.largest, ids.size());
  }
  r.clusters = gs.size();
  std::sort(gs.begin(), gs.end(), [](const Group& x, const Group& y) {
    return std::tuple(y.prev, y.size, x.smallest) < std::tuple(x.prev, x.size, y.smallest);
  });
  std::map<std::size_t, std::int32_t> label_of;
  std::size_t first_other = 0;
  if (!gs.empty() && gs[0].prev > 0) {
    r.members = groups[gs[0].key];
    label_of[gs[0].key] = 0;
    first_other = 1;
  }
  std::vector<Group> others(gs.begin() + static_cast<std::ptrdiff_t>(first_other), gs.end());
  std::sort(others.begin(), others.end(), [](const Group& x, const Group& y) {
    return std::tuple(y.size, x.smallest) < std::tuple(x.size, y.smallest);
  });
  for (std::size_t k = 0; k < others.size(); ++k)
    label_of[others[k].key] = static_cast<std::int32_t>(k + 1);
  for (std::size_t i = 0; i < wet.size(); ++i)
    r.labels.push_back(label_of[comp[i]]);
  return r;
}

void expect_same(const GranuleSample& x, const GranuleSample& y) {
  EXPECT_EQ(x.size, y.size);
  EXPECT_EQ(x.accreted_total, y.accreted_total);
  EXPECT_EQ(x.eroded_total, y.eroded_total);
  EXPECT_EQ(x.joined, y.joined);
  EXPECT_EQ(x.left, y.left);
  EXPECT_EQ(x.clusters, y.clusters);
  EXPECT_EQ(x.largest_cluster, y.largest_cluster);
  EXPECT_EQ(x.free_wet, y.free_wet);
  EXPECT_EQ(x.disappeared, y.disappeared);
}

void expect_balance(const GranuleTracker& t, const GranuleSample& s) {
  EXPECT_EQ(s.size, t.members().size());
  EXPECT_EQ(static_cast<std::uint64_t>(s.size) + s.eroded_total,
            t.initial_size() + s.accreted_total);
}

// ---------------------------------------------------------------------------------------------
// GranuleTracker: scripted histories

TEST(GranuleTracker, ConstructionSortsAndRefusesDuplicates) {
  GranuleTracker t({5, 3, 9, 1}, 2);
  EXPECT_EQ(t.members(), (Ids{1, 3, 5, 9}));
  EXPECT_EQ(t.initial_size(), 4u);
  EXPECT_FALSE(t.disappeared());
  EXPECT_TRUE(t.labels().empty());
  EXPECT_THROW(GranuleTracker({1, 2, 1}), Error);
}

TEST(GranuleTracker, AccretionAndErosionOfSingleParticles) {
  const Ids seed = range(0, 20);
  const Ids wet = range(0, 40); // 20..39 are free wet particles
  GranuleTracker t(seed, 5);

  // Unchanged granule.
  auto s = t.update(wet, stars({seed}));
  EXPECT_EQ(s.size, 20u);
  EXPECT_EQ(s.joined, 0u);
  EXPECT_EQ(s.left, 0u);
  EXPECT_EQ(s.clusters, 21u);
  EXPECT_EQ(s.largest_cluster, 20u);
  EXPECT_EQ(s.free_wet, 20u);
  EXPECT_FALSE(s.disappeared);

  // Two free particles stick.
  s = t.update(wet, stars({join({seed, {25, 31}})}));
  EXPECT_EQ(s.size, 22u);
  EXPECT_EQ(s.joined, 2u);
  EXPECT_EQ(s.left, 0u);
  EXPECT_EQ(s.accreted_total, 2u);
  EXPECT_EQ(s.free_wet, 18u);
  expect_balance(t, s);

  // One member (a leaf of the star) breaks off, another joins in the same interval.
  s = t.update(wet, stars({join({range(0, 7), range(8, 20), {25, 31, 33}})}));
  EXPECT_EQ(s.size, 22u);
  EXPECT_EQ(s.joined, 1u);
  EXPECT_EQ(s.left, 1u);
  EXPECT_EQ(s.accreted_total, 3u);
  EXPECT_EQ(s.eroded_total, 1u);
  EXPECT_FALSE(std::binary_search(t.members().begin(), t.members().end(), ParticleId{7}));
  expect_balance(t, s);

  // Particle 7 rejoins: counted as accreted again (once per event).
  s = t.update(wet, stars({join({seed, {25, 31, 33}})}));
  EXPECT_EQ(s.joined, 1u);
  EXPECT_EQ(s.accreted_total, 4u);
  EXPECT_EQ(s.eroded_total, 1u);
  expect_balance(t, s);

  // A member that is no longer in the wet list at all has left.
  const Ids fewer = join({range(0, 3), range(4, 40)});
  s = t.update(fewer, stars({join({range(0, 3), range(4, 20), {25, 31, 33}})}));
  EXPECT_EQ(s.left, 1u);
  EXPECT_EQ(s.size, 22u);
  EXPECT_EQ(s.free_wet, fewer.size() - 22u);
  expect_balance(t, s);
}

TEST(GranuleTracker, SplitGoesToMostPreviousMembersNotToTheLargerPart) {
  GranuleTracker t(range(0, 20), 3);
  const Ids wet = range(0, 120);
  // Part A holds 12 previous members (size 12); part B holds 8 previous members and 10 free
  // particles (size 18, larger). A keeps the identity.
  const Ids a = range(0, 12);
  const Ids b = join({range(12, 20), range(100, 110)});
  const auto s = t.update(wet, stars({a, b}));
  EXPECT_EQ(t.members(), a);
  EXPECT_EQ(s.size, 12u);
  EXPECT_EQ(s.left, 8u);
  EXPECT_EQ(s.joined, 0u);
  EXPECT_EQ(s.largest_cluster, 18u);
  // Labels: A is 0, B (largest of the rest) is 1, singletons follow by id.
  const auto labels = t.labels();
  ASSERT_EQ(labels.size(), wet.size());
  for (const ParticleId id : a)
    EXPECT_EQ(labels[id], 0);
  for (const ParticleId id : b)
    EXPECT_EQ(labels[id], 1);
  EXPECT_EQ(labels[20], 2);
  EXPECT_EQ(labels[21], 3);
  EXPECT_EQ(labels[119], 2 + static_cast<std::int32_t>(119 - 20 - 10));
}

TEST(GranuleTracker, TiesGoToTheLargerClusterThenToTheSmallestId) {
  // Equal previous members (10 and 10): the larger cluster wins.
  {
    GranuleTracker t(range(0, 20), 3);
    const Ids small = range(0, 10);
    const Ids large = join({range(10, 20), range(50, 55)});
    t.update(range(0, 60), stars({small, large}));
    EXPECT_EQ(t.members(), (Ids{10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 50, 51, 52, 53, 54}));
  }
  // Equal previous members and equal sizes: the cluster with the smallest id wins, whatever the
  // order of the wet list and of the bridges.
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    GranuleTracker t(range(0, 20), 3);
    const Ids a = range(1, 11);               // 1..10
    const Ids b = join({{0}, range(11, 20)}); // 0, 11..19
    Ids wet = range(0, 30);
    auto bonds = stars({a, b});
    Rng rng(seed);
    for (std::size_t k = wet.size(); k > 1; --k)
      std::swap(wet[k - 1], wet[rng.below(k)]);
    for (std::size_t k = bonds.size(); k > 1; --k)
      std::swap(bonds[k - 1], bonds[rng.below(k)]);
    for (Bond& bond : bonds)
      if (rng.uniform() < 0.5)
        std::swap(bond.a, bond.b);
    t.update(wet, bonds);
    EXPECT_EQ(t.members(), b) << "seed " << seed;
  }
}

TEST(GranuleTracker, SingletonsStillCarryTheIdentity) {
  // No bridges at all: every previous member is a cluster of size 1 with one previous member;
  // the tie goes to the smallest id.
  GranuleTracker t({4, 7, 9}, 0);
  const auto s = t.update(Ids{9, 7, 4, 2}, {});
  EXPECT_EQ(t.members(), (Ids{4}));
  EXPECT_EQ(s.left, 2u);
  EXPECT_EQ(s.clusters, 4u);
  EXPECT_EQ(s.largest_cluster, 1u);
  EXPECT_EQ(s.free_wet, 3u);
  EXPECT_FALSE(s.disappeared); // threshold 0: size 1 is still a granule
}

TEST(GranuleTracker, GranuleWithNoWetMemberLeftIsEmptyForGood) {
  GranuleTracker t({0, 1, 2}, 0);
  auto s = t.update(Ids{10, 11, 12}, stars({{10, 11, 12}}));
  EXPECT_TRUE(t.members().empty());
  EXPECT_EQ(s.size, 0u);
  EXPECT_EQ(s.left, 3u);
  EXPECT_TRUE(s.disappeared);
  EXPECT_EQ(s.free_wet, 3u);
  for (const std::int32_t l : t.labels())
    EXPECT_EQ(l, 1); // no particle has the granule's label 0
  // The old members come back wet and bridged: the identity is lost, the granule stays empty.
  s = t.update(Ids{0, 1, 2, 10}, stars({{0, 1, 2, 10}}));
  EXPECT_EQ(s.size, 0u);
  EXPECT_EQ(s.joined, 0u);
  expect_balance(t, s);
}

TEST(GranuleTracker, MergeWithAnotherClusterCountsItsMembersAsAccreted) {
  GranuleTracker t(range(0, 20), 5);
  const Ids other = range(100, 130);
  const Ids wet = join({range(0, 20), other});
  auto s = t.update(wet, stars({range(0, 20), other}));
  EXPECT_EQ(s.size, 20u);
  EXPECT_EQ(s.clusters, 2u);
  EXPECT_EQ(s.largest_cluster, 30u);
  // One bridge joins the two: the granule's identity survives (it holds all previous members),
  // though the other cluster was larger.
  auto bonds = stars({range(0, 20), other});
  bonds.push_back({19, 129});
  s = t.update(wet, bonds);
  EXPECT_EQ(s.size, 50u);
  EXPECT_EQ(s.joined, 30u);
  EXPECT_EQ(s.accreted_total, 30u);
  EXPECT_EQ(s.clusters, 1u);
  EXPECT_EQ(s.free_wet, 0u);
  expect_balance(t, s);
}

TEST(GranuleTracker, DisappearsAtTheThresholdAndStaysDisappeared) {
  GranuleTracker t(range(0, 15), 10);
  const Ids wet = range(0, 40);
  // Erode one leaf at a time: 14, 13, 12, 11 are above the threshold, 10 is at it.
  for (ParticleId keep = 14; keep >= 11; --keep) {
    const auto s = t.update(wet, stars({range(0, keep)}));
    EXPECT_EQ(s.size, keep);
    EXPECT_FALSE(s.disappeared) << keep;
  }
  EXPECT_FALSE(t.disappeared_at_sample().has_value());
  auto s = t.update(wet, stars({range(0, 10)}));
  EXPECT_EQ(s.size, 10u);
  EXPECT_TRUE(s.disappeared);
  EXPECT_EQ(t.disappeared_at_sample(), std::optional<std::uint64_t>{5});
  // It regrows well above the threshold: still disappeared, still tracked and counted.
  s = t.update(wet, stars({range(0, 30)}));
  EXPECT_EQ(s.size, 30u);
  EXPECT_TRUE(s.disappeared);
  EXPECT_TRUE(t.disappeared());
  EXPECT_EQ(t.disappeared_at_sample(), std::optional<std::uint64_t>{5});
  EXPECT_EQ(t.sample_count(), 6u);
  expect_balance(t, s);

  // A seed already at the threshold has disappeared from the start (sample 0).
  GranuleTracker small(range(0, 10), 10);
  EXPECT_TRUE(small.disappeared());
  EXPECT_EQ(small.disappeared_at_sample(), std::optional<std::uint64_t>{0});
}

TEST(GranuleTracker, LabelsFollowTheWetListOrder) {
  GranuleTracker t(range(0, 5), 1);
  // Clusters: granule {0..4, 9}; {20, 21, 22}; {30, 31, 32}; {7, 8}; singletons 6, 40.
  const Ids wet{40, 22, 9, 0, 31, 8, 1, 2, 3, 4, 20, 21, 30, 32, 7, 6};
  const auto bonds = stars({{0, 1, 2, 3, 4, 9}, {20, 21, 22}, {32, 31, 30}, {7, 8}});
  const auto s = t.update(wet, bonds);
  EXPECT_EQ(s.clusters, 6u);
  const std::map<ParticleId, std::int32_t> expected{
      {0, 0},  {1, 0},  {2, 0},  {3, 0},  {4, 0}, {9, 0}, {20, 1}, {21, 1},
      {22, 1}, {30, 2}, {31, 2}, {32, 2}, {7, 3}, {8, 3}, {6, 4},  {40, 5}};
  ASSERT_EQ(t.labels().size(), wet.size());
  for (std::size_t i = 0; i < wet.size(); ++i)
    EXPECT_EQ(t.labels()[i], expected.at(wet[i])) << "particle " << wet[i];
  const auto ref = reference(range(0, 5), wet, bonds);
  EXPECT_TRUE(
      std::equal(ref.labels.begin(), ref.labels.end(), t.labels().begin(), t.labels().end()));
}

TEST(GranuleTracker, RefusesInconsistentInput) {
  GranuleTracker t(range(0, 5), 1);
  EXPECT_THROW(t.update(Ids{0, 1, 2, 1}, {}), Error);
  const std::vector<Bond> to_dry{{0, 99}};
  EXPECT_THROW(t.update(range(0, 5), to_dry), Error);
  // A self-bridge is harmless.
  const std::vector<Bond> self{{3, 3}};
  EXPECT_EQ(t.update(range(0, 5), self).clusters, 5u);
}

// ---------------------------------------------------------------------------------------------
// GranuleTracker: random histories against the reference

// A drifting random bridge network over a pool of particles whose wet set also changes a little.
class RandomHistory {
public:
  // A rupture probability of 0.04 per sample keeps the network below percolation (the granule
  // crumbles); 0.015 keeps a giant cluster that the granule can live in.
  RandomHistory(std::uint64_t seed, double rupture, ParticleId pool = 300)
      : rng_(seed), rupture_(rupture), pool_(pool) {
    for (ParticleId i = 0; i < pool_; ++i)
      wet_.insert(i);
    // Start from the seed granule 0..99 held together, as after wetting.
    for (ParticleId i = 1; i < 100; ++i)
      bonds_.insert({static_cast<ParticleId>(rng_.below(i)), i});
  }

  void step(Ids& wet, std::vector<Bond>& bonds) {
    // Bridges rupture and form; a few particles leave or (re)enter the wet list.
    for (auto it = bonds_.begin(); it != bonds_.end();)
      it = rng_.uniform() < rupture_ ? bonds_.erase(it) : std::next(it);
    const auto formed = rng_.below(12);
    for (std::uint64_t k = 0; k < formed; ++k) {
      const auto a = static_cast<ParticleId>(rng_.below(pool_));
      const auto b = static_cast<ParticleId>(rng_.below(pool_));
      bonds_.insert({std::min(a, b), std::max(a, b)});
    }
    if (rng_.uniform() < 0.2) {
      const auto id = static_cast<ParticleId>(rng_.below(pool_));
      if (!wet_.erase(id))
        wet_.insert(id);
    }
    wet.assign(wet_.begin(), wet_.end());
    for (std::size_t k = wet.size(); k > 1; --k)
      std::swap(wet[k - 1], wet[rng_.below(k)]);
    bonds.clear();
    for (const auto& [a, b] : bonds_)
      if (wet_.count(a) && wet_.count(b))
        bonds.push_back({a, b});
  }

private:
  Rng rng_;
  double rupture_;
  ParticleId pool_;
  std::set<ParticleId> wet_;
  std::set<std::pair<ParticleId, ParticleId>> bonds_;
};

TEST(GranuleTracker, LongRandomHistoryMatchesReferenceAndBalances) {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    RandomHistory history(seed, seed % 2 == 1 ? 0.04 : 0.015);
    GranuleTracker t(range(0, 100), 10);
    Ids previous = t.members();
    std::uint64_t accreted = 0;
    std::uint64_t eroded = 0;
    bool disappeared = false;
    Ids wet;
    std::vector<Bond> bonds;
    for (int sample = 0; sample < 1000; ++sample) {
      history.step(wet, bonds);
      const auto s = t.update(wet, bonds);
      const auto ref = reference(previous, wet, bonds);
      ASSERT_EQ(t.members(), ref.members) << "seed " << seed << " sample " << sample;
      ASSERT_TRUE(
          std::equal(ref.labels.begin(), ref.labels.end(), t.labels().begin(), t.labels().end()));
      Ids joined;
      Ids left;
      std::set_difference(ref.members.begin(), ref.members.end(), previous.begin(), previous.end(),
                          std::back_inserter(joined));
      std::set_difference(previous.begin(), previous.end(), ref.members.begin(), ref.members.end(),
                          std::back_inserter(left));
      accreted += joined.size();
      eroded += left.size();
      disappeared = disappeared || ref.members.size() <= 10;
      ASSERT_EQ(s.joined, joined.size());
      ASSERT_EQ(s.left, left.size());
      ASSERT_EQ(s.accreted_total, accreted);
      ASSERT_EQ(s.eroded_total, eroded);
      ASSERT_EQ(s.size + s.eroded_total, 100u + s.accreted_total); // N_g = N_g0 + N_g+ - N_g-
      ASSERT_EQ(s.clusters, ref.clusters);
      ASSERT_EQ(s.largest_cluster, ref.largest);
      ASSERT_EQ(s.free_wet, wet.size() - ref.members.size());
      ASSERT_EQ(s.disappeared, disappeared);
      previous = ref.members;
    }
    // The history must exercise both accretion and erosion to mean anything, and the crumbling
    // networks must take the granule through disappearance while the percolating ones keep it.
    EXPECT_EQ(t.disappeared(), seed % 2 == 1) << "seed " << seed;
    EXPECT_GT(accreted, 50u) << "seed " << seed;
    EXPECT_GT(eroded, 50u) << "seed " << seed;
  }
}

// ---------------------------------------------------------------------------------------------
// GranuleTracker: restart

TEST(GranuleTracker, SerializeRoundTripGivesIdenticalLaterResults) {
  for (std::uint64_t seed = 11; seed <= 13; ++seed) {
    RandomHistory history(seed, seed % 2 == 1 ? 0.04 : 0.015);
    GranuleTracker t(range(0, 100), 10);
    Ids wet;
    std::vector<Bond> bonds;
    for (int sample = 0; sample < 300; ++sample) {
      history.step(wet, bonds);
      t.update(wet, bonds);
    }
    const std::string text = t.serialize();
    GranuleTracker restored = GranuleTracker::deserialize(text);
    EXPECT_EQ(restored.serialize(), text);
    EXPECT_EQ(restored.members(), t.members());
    EXPECT_EQ(restored.initial_size(), t.initial_size());
    EXPECT_EQ(restored.disappear_threshold(), t.disappear_threshold());
    EXPECT_EQ(restored.sample_count(), t.sample_count());
    EXPECT_EQ(restored.disappeared_at_sample(), t.disappeared_at_sample());
    EXPECT_TRUE(restored.labels().empty());
    for (int sample = 0; sample < 300; ++sample) {
      history.step(wet, bonds);
      const auto a = t.update(wet, bonds);
      const auto b = restored.update(wet, bonds);
      expect_same(a, b);
      ASSERT_EQ(t.members(), restored.members());
      ASSERT_TRUE(std::equal(t.labels().begin(), t.labels().end(), restored.labels().begin(),
                             restored.labels().end()));
    }
    EXPECT_EQ(restored.serialize(), t.serialize());
  }
  // Fresh and disappeared trackers round-trip too.
  const GranuleTracker fresh({3, 1, 2}, 1);
  EXPECT_EQ(GranuleTracker::deserialize(fresh.serialize()).serialize(), fresh.serialize());
  const GranuleTracker gone({3, 1, 2}, 5);
  EXPECT_EQ(GranuleTracker::deserialize(gone.serialize()).serialize(), gone.serialize());
  const GranuleTracker empty({}, 0);
  EXPECT_EQ(GranuleTracker::deserialize(empty.serialize()).members().size(), 0u);
}

TEST(GranuleTracker, DeserializeRefusesMalformedText) {
  GranuleTracker t(range(0, 40), 5);
  t.update(join({range(0, 40), range(60, 70)}), stars({join({range(2, 40), range(60, 64)})}));
  const std::string good = t.serialize();
  ASSERT_NO_THROW(GranuleTracker::deserialize(good));

  // Every truncation.
  for (std::size_t n = 0; n < good.size(); ++n)
    EXPECT_THROW(GranuleTracker::deserialize(good.substr(0, n)), Error) << "prefix of " << n;

  const auto replaced = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  const std::vector<std::string> bad{
      replaced("granudrum-granule-tracker 1", "granudrum-bed 1"),
      replaced("granudrum-granule-tracker 1", "granudrum-granule-tracker 2"),
      replaced("initial_size 40", "initial_size forty"),
      replaced("initial_size 40", "initial_size -40"),
      replaced("initial_size 40", "initial_size 41"), // balance broken
      replaced("accreted_total 4", "accreted_total 5"),
      replaced("eroded_total 2", "eroded_total 2x"),
      replaced("disappeared 0", "disappeared 2"),
      replaced("disappeared 0", "disappeared 1"), // disagrees with disappeared_at_sample
      replaced("disappeared_at_sample none", "disappeared_at_sample 1"),
      replaced("members 42", "members 43"),
      replaced("members 42", "members 41"),
      replaced("2 3 4", "2 4 3"),  // not increasing
      replaced("2 3 4", "2 3 3"),  // duplicate
      replaced("2 3 4", "2 3  4"), // stray space
      replaced("\nend\n", "\n\nend\n"),
      replaced("sample_count 1", "sample_count"),
      good + "extra\n",
  };
  for (const std::string& s : bad)
    EXPECT_THROW(GranuleTracker::deserialize(s), Error) << s;
  // Size at the threshold but not marked disappeared.
  EXPECT_THROW(
      GranuleTracker::deserialize(replaced("disappear_threshold 5", "disappear_threshold 42")),
      Error);
}

} // namespace
} // namespace granudrum
