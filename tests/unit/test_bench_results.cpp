// The bench's bridge clusters (hand-made bridge graphs), the random wetting without a seed
// granule of drum1m-wet, and the ranks column and MPI lines of the result formats.
#include "granudrum/liquid/wetting.hpp"
#include "harness/bench.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <string>
#include <vector>

namespace granudrum {
namespace {

using bench::BridgeClusters;
using bench::BridgedPair;

TEST(BenchClusters, NoBridgeNoCluster) {
  EXPECT_EQ(bench::bridge_clusters({}), BridgeClusters{});
}

TEST(BenchClusters, ChainsPairsAndDuplicates) {
  std::vector<BridgedPair> b;
  for (ParticleId k = 100; k < 111; ++k)
    b.push_back({k + 1, k}); // a chain of 12 particles (100..111), either orientation
  b.push_back({7, 3});
  b.push_back({3, 7}); // the same bridge listed twice joins nothing more
  b.push_back({20, 21});
  b.push_back({21, 22}); // a cluster of 3
  const BridgeClusters c = bench::bridge_clusters(b);
  EXPECT_EQ(c.bridges, b.size());
  EXPECT_EQ(c.at_least_2, 3u);
  EXPECT_EQ(c.at_least_10, 1u);
  EXPECT_EQ(c.largest, 12u);
  // A bridge between the chain and the triple merges them: 15 members.
  b.push_back({22, 105});
  const BridgeClusters merged = bench::bridge_clusters(b);
  EXPECT_EQ(merged.at_least_2, 2u);
  EXPECT_EQ(merged.at_least_10, 1u);
  EXPECT_EQ(merged.largest, 15u);
  // The order of the bridges does not matter.
  std::reverse(b.begin(), b.end());
  EXPECT_EQ(bench::bridge_clusters(b), merged);
}

TEST(BenchCases, Drum1mWetIsTenPercentWetWithoutSeedGranule) {
  const bench::BenchCase& c = bench::find_case("drum1m-wet");
  EXPECT_EQ(c.tiles * bench::tile_particles, 1000000u);
  EXPECT_TRUE(c.wet);
  EXPECT_FALSE(c.seed_granule);
  EXPECT_FALSE(c.in_default);
  EXPECT_EQ(c.wet_per_tile * 10, bench::tile_particles);
  const Config config = bench::case_config(c, bench::ParamSet::Study, 1);
  EXPECT_EQ(config.granulation.n_wet, 100000u);
  // Not run by default: the selection without names leaves it out.
  for (const bench::BenchCase* s : bench::selected_cases({}))
    EXPECT_NE(s->name, "drum1m-wet");
}

TEST(BenchCases, WettingWithoutSeedGranuleDrawsEveryWetParticle) {
  // wet_particles with n_granule = 0 (what wet_case passes for drum1m-wet): n_wet particles
  // drawn by the seed, no probe.
  ParticleStore p;
  for (int k = 0; k < 200; ++k)
    p.add({1e-5 * (k % 20), 1e-5 * (k / 20), 0.0}, 4e-6, 3500.0);
  ParticleStore q = p;
  const WettingResult a = wet_particles(p, 0, 20, 0.09, 7);
  const WettingResult b = wet_particles(q, 0, 20, 0.09, 7);
  EXPECT_TRUE(a.granule.empty());
  EXPECT_EQ(a.free_wet.size(), 20u);
  EXPECT_EQ(a.free_wet, b.free_wet) << "the same seed draws the same particles";
  EXPECT_EQ(std::count(p.wet().begin(), p.wet().end(), 1), 20);
}

TEST(BenchFormats, RanksColumnAndMpiLinesOnlyForMpiResults) {
  bench::BenchResult r;
  r.case_name = "drum5k-wet";
  r.params = "study";
  r.particles = 5000;
  r.wet_particles = 300;
  r.steps = 100;
  r.wall_seconds = 1.0;
  r.wall_seconds_samples = {1.0};
  r.clusters_end = {20, 3, 1, 100};
  const std::string one = bench::format_result(r);
  EXPECT_EQ(one.find("MPI:"), std::string::npos);
  EXPECT_EQ(one.find("ranks="), std::string::npos);
  EXPECT_NE(one.find("threads=1"), std::string::npos);
  EXPECT_NE(one.find("end 20 bridges, 3 clusters >= 2, 1 >= 10, largest 100"), std::string::npos);
  EXPECT_NE(bench::format_table({&r, 1}).find("ranks"), std::string::npos);
  EXPECT_EQ(bench::to_json(r)["ranks"], 1);
  r.mpi = true;
  r.ranks = 2;
  r.per_rank = {{2500, 600, 1.0, 0.7, 0.2, 3, 20.0}, {2500, 650, 1.0, 0.6, 0.3, 4, 21.0}};
  const std::string two = bench::format_result(r);
  EXPECT_NE(two.find("ranks=2 threads=1"), std::string::npos);
  EXPECT_NE(two.find("MPI:"), std::string::npos);
  EXPECT_NE(two.find("2500+600 2500+650"), std::string::npos);
  EXPECT_EQ(bench::to_json(r)["per_rank"].size(), 2u);
}

} // namespace
} // namespace granudrum
