// The distributed bench on two ranks: a small wet case from a lattice bed (particles conserved,
// times that add up, cluster counts of the gathered bridges), and a failure on one rank.
#include "granudrum/parallel/mpi/distributed_simulation.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "harness/distributed_bench.hpp"
#include "mpi/mpi_support.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace granudrum {
namespace {

using testing::world;

class DistributedBench : public testing::RankReducedTest {};

constexpr double lattice_radius_m = 5e-6;

// A bed in the bench drum (400 um across, one 400 um tile) without a fill: 2925 spheres of
// 10 um on a cubic lattice in the bottom quarter of the drum, each touching its six neighbours
// by 1 nm (so wet neighbours are bridged at once), 0.5 um off the facets and end caps. Every
// rank makes the same one in milliseconds.
Bed lattice_bed() {
  Bed bed;
  bed.drum_diameter_m = bench::drum_diameter_m;
  bed.drum_length_m = bench::tile_length_m;
  bed.drum_n_facets = bench::drum_facets;
  bed.density_kg_m3 = 3500.0;
  const double r = lattice_radius_m, gap = 0.5e-6;
  const double a = 2.0 * r * (1.0 - 1e-4);
  const double inner =
      0.5 * bench::drum_diameter_m * std::cos(3.14159265358979 / bench::drum_facets);
  for (double z = r + gap; z <= bench::tile_length_m - r - gap; z += a) {
    for (double y = -inner + r + gap; y <= -0.75 * 0.5 * bench::drum_diameter_m; y += a) {
      for (int i = -40; i <= 40; ++i) {
        const double x = i * a;
        if (std::hypot(x, y) <= inner - r - gap)
          bed.particles.add({x, y, z}, r, bed.density_kg_m3);
      }
    }
  }
  return bed;
}

bench::BenchOptions small_options(std::shared_ptr<const Bed> bed) {
  bench::BenchOptions o;
  o.cases = {"drum5k-wet"};
  o.base_bed = std::move(bed);
  o.steps = 400;
  o.warmup = 0; // the start clusters are those of the prepared bed, the same on one process
  o.sample_every = 200;
  o.repeats = 2;
  return o;
}

std::vector<std::pair<ParticleId, ParticleId>> normalised(std::vector<bench::BridgedPair> pairs) {
  std::vector<std::pair<ParticleId, ParticleId>> out;
  for (const bench::BridgedPair& p : pairs)
    out.emplace_back(std::min(p.a, p.b), std::max(p.a, p.b));
  std::sort(out.begin(), out.end());
  return out;
}

// The clusters of a bridge graph by depth-first search: the reference for bridge_clusters.
bench::BridgeClusters clusters_by_search(const std::vector<bench::BridgedPair>& pairs) {
  std::map<ParticleId, std::vector<ParticleId>> next;
  for (const bench::BridgedPair& p : pairs) {
    next[p.a].push_back(p.b);
    next[p.b].push_back(p.a);
  }
  bench::BridgeClusters c;
  c.bridges = pairs.size();
  std::map<ParticleId, bool> seen;
  for (const auto& [start, unused] : next) {
    if (seen[start])
      continue;
    std::size_t members = 0;
    std::vector<ParticleId> stack{start};
    seen[start] = true;
    while (!stack.empty()) {
      const ParticleId id = stack.back();
      stack.pop_back();
      ++members;
      for (ParticleId other : next[id]) {
        if (!seen[other]) {
          seen[other] = true;
          stack.push_back(other);
        }
      }
    }
    c.at_least_2 += members >= 2 ? 1 : 0;
    c.at_least_10 += members >= 10 ? 1 : 0;
    c.largest = std::max(c.largest, members);
  }
  return c;
}

TEST_F(DistributedBench, SmallWetCaseOnTwoRanks) {
  const auto bed = std::make_shared<const Bed>(lattice_bed());
  const bench::BenchOptions options = small_options(bed);
  const auto results = bench::run_bench_distributed(MPI_COMM_WORLD, options);
  ASSERT_EQ(results.size(), 1u); // the same on every rank
  ASSERT_EQ(results[0].error, "") << "agreed over the ranks";
  if (world().rank != 0)
    return;
  const bench::BenchResult& r = results[0];
  EXPECT_EQ(r.ranks, world().size);
  EXPECT_TRUE(r.mpi);
  EXPECT_EQ(r.particles, bed->particles.size());
  EXPECT_EQ(r.wet_particles, bench::wet_total);
  EXPECT_EQ(r.wall_seconds_samples.size(), 2u);
  // Particles conserved: every one owned by exactly one rank at the end.
  ASSERT_EQ(r.per_rank.size(), static_cast<std::size_t>(world().size));
  std::size_t owned = 0;
  for (const bench::RankFigures& f : r.per_rank) {
    owned += f.owned;
    EXPECT_GT(f.owned, 0u);
    EXPECT_GT(f.ghosts, 0u) << "the slabs share a boundary";
    // A rank's phases and its communication are disjoint parts of its wall time.
    EXPECT_GE(f.compute_seconds, 0.0);
    EXPECT_GE(f.comm_seconds, 0.0);
    EXPECT_LE(f.compute_seconds + f.comm_seconds, f.wall_seconds * (1.0 + 1e-9) + 1e-9);
    EXPECT_GT(f.peak_rss_mib, 0.0);
  }
  EXPECT_EQ(owned, r.particles);
  for (double s : r.phase_seconds)
    EXPECT_GE(s, 0.0);
  // Bridges form and break in the turning wet bed, and each time V_b is shared out again: that
  // work is the liquid phase, its messages communication.
  EXPECT_GT(r.phase_seconds[static_cast<std::size_t>(Phase::Liquid)], 0.0);
  EXPECT_GE(r.other_seconds, 0.0);
  EXPECT_GE(r.comm_seconds_mean, 0.0);
  EXPECT_LE(r.comm_seconds_mean, r.comm_seconds_max);
  EXPECT_LE(r.comm_seconds_max, r.wall_seconds * 1.01 + 1e-6);
  EXPECT_GT(r.wall_seconds, 0.0);
  EXPECT_GT(r.neighbor_builds, 0u) << "the drum turns past half the skin in 400 steps";
  EXPECT_GE(r.imbalance, 1.0);
  EXPECT_LT(r.imbalance, 1.1);
  EXPECT_GT(r.halo_width_m, 2.0 * lattice_radius_m);
  EXPECT_GE(r.peak_rss_sum_mib, r.peak_rss_mib);
  EXPECT_NEAR(r.core_ns_per_particle_step, r.ns_per_particle_step * world().size,
              1e-9 * r.ns_per_particle_step);
  // The seed granule: the 100 probe particles, each touching its lattice neighbours.
  EXPECT_EQ(r.clusters_start.largest, bench::wet_granule);
  EXPECT_GE(r.clusters_start.at_least_10, 1u);
  // The gathered bridges are each rank's own ones: their number is the sum of the ranks' counts.
  EXPECT_EQ(r.clusters_end.bridges, r.bridges);
  // After the prepare (no warm-up) the bridges are the one-process ones exactly: the same bed,
  // the same contacts.
  bench::BenchOptions one = options;
  one.repeats = 1;
  one.steps = 1;
  const bench::BenchCase& c = bench::find_case("drum5k-wet");
  const bench::BenchResult single = bench::run_case(c, bench::prepare_bed(c, one), one);
  ASSERT_EQ(single.error, "");
  EXPECT_EQ(single.ranks, 1);
  EXPECT_FALSE(single.mpi);
  EXPECT_EQ(r.clusters_start, single.clusters_start);
}

TEST_F(DistributedBench, GatheredBridgesAreThoseOfOneProcess) {
  const Bed bed = lattice_bed();
  const bench::BenchCase& c = bench::find_case("drum5k-wet");
  const Config config = bench::case_config(c, bench::ParamSet::Study, 1);
  ParticleStore all = bed.particles;
  bench::wet_case(c, config, {}, all);
  const SimulationParameters params = simulation_parameters(config, all);
  const DrumGeometry drum = bench::case_drum(bed, config);
  Simulation one(all, params);
  one.add_wall(make_drum_wall(drum));
  one.prepare();
  const auto w = world();
  ParticleStore mine = testing::subset(all, [&w](std::size_t k) {
    return static_cast<int>(k % static_cast<std::size_t>(w.size)) == w.rank;
  });
  DistributedSimulation d(MPI_COMM_WORLD, std::move(mine), params);
  d.add_wall(make_drum_wall(drum));
  d.prepare();
  for (int stage = 0; stage < 2; ++stage) {
    const std::vector<bench::BridgedPair> gathered = bench::gather_bridged_pairs(d);
    const std::size_t bridges = d.liquid_balance().bridges; // each bridge once, by its owner
    EXPECT_EQ(d.global_count(), all.size()) << "stage " << stage;
    if (w.rank == 0) {
      const auto pairs = normalised(gathered);
      EXPECT_EQ(std::adjacent_find(pairs.begin(), pairs.end()), pairs.end())
          << "a bridge gathered twice, stage " << stage;
      EXPECT_EQ(pairs.size(), bridges) << "stage " << stage;
      EXPECT_GT(pairs.size(), bench::wet_granule) << "stage " << stage;
      EXPECT_EQ(bench::bridge_clusters(gathered), clusters_by_search(gathered))
          << "stage " << stage;
      if (stage == 0) {
        // The prepared bed: the one-process bridges exactly (later the runs part chaotically).
        EXPECT_EQ(pairs, normalised(bench::bridged_pairs(one)));
        EXPECT_EQ(bench::bridge_clusters(gathered),
                  bench::bridge_clusters(bench::bridged_pairs(one)));
      }
    } else {
      EXPECT_TRUE(gathered.empty());
    }
    d.run(300);
  }
}

TEST_F(DistributedBench, AFailureOnOneRankIsEveryRanksError) {
  // One particle near the far end cap (z = 385 um: deep in rank 1's slab, the cut is near
  // 200 um) pushed into its neighbour: an overlap of 0.6 r, past the 0.25 guard, which only
  // rank 1 sees.
  Bed bed = lattice_bed();
  auto x = bed.particles.position();
  const double z_far = std::max_element(x.begin(), x.end(), [](const Vec3& a, const Vec3& b) {
                         return a.z < b.z;
                       })->z;
  std::size_t far = x.size();
  for (std::size_t i = 0; i < x.size() && far == x.size(); ++i) {
    for (std::size_t j = 0; j < x.size() && far == x.size(); ++j) {
      // i's neighbour a lattice step along +x in the last layer
      if (x[i].z == z_far && x[j].z == z_far && x[j].y == x[i].y && x[j].x > x[i].x &&
          x[j].x < x[i].x + 2.2 * lattice_radius_m)
        far = i;
    }
  }
  ASSERT_LT(far, x.size());
  x[far].x += 0.6 * lattice_radius_m; // towards that neighbour
  bench::BenchOptions options = small_options(std::make_shared<const Bed>(std::move(bed)));
  options.cases = {"drum5k-dry", "drum5k-wet"};
  options.repeats = 1;
  const auto results = bench::run_bench_distributed(MPI_COMM_WORLD, options);
  ASSERT_EQ(results.size(), 2u) << "the other case still runs";
  for (const bench::BenchResult& r : results) {
    EXPECT_NE(r.error, "") << r.case_name << " on rank " << world().rank;
    EXPECT_NE(r.error.find("rank 1: "), std::string::npos) << r.error;
    EXPECT_NE(r.error.find("overlap"), std::string::npos) << "rank 1's own message: " << r.error;
  }
  if (world().rank == 0) {
    EXPECT_GT(results[0].peak_rss_mib, 0.0);
    EXPECT_NE(bench::format_result(results[0]).find("FAILED"), std::string::npos);
  }
}

} // namespace
} // namespace granudrum
