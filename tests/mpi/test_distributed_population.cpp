// Granule populations (granulation.mode = "population", docs/population.md) on two MPI ranks:
// granules that span the cut between the slabs are the granules one process sees in the same
// state, with the same ids and the same events from sample to sample, and a population run on
// two ranks writes the one-process run's first granules and balanced events.
#include "granudrum/analysis/granule_population.hpp"
#include "granudrum/core/binary_io.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/liquid/wetting.hpp"
#include "granudrum/parallel/mpi/distributed_drum.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sim/drum_setup.hpp"
#include "mpi/mpi_support.hpp"
#include "support/files.hpp"
#include "support/quick_wet.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <set>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;
using testing::allgather;
using testing::world;

class DistributedPopulation : public testing::RankReducedTest {};

// The cut-down quick drum (support/quick_wet.hpp: 400 particles, one thread per rank) in mode
// "population" with half of the bed wet and granules from 3 particles, so that a short run sees
// granules form, merge and grow (as tests/regression/test_population_drum.cpp).
Config population_config(const std::vector<std::string>& extra = {}) {
  std::vector<std::string> o = {"granulation.mode=population", "granulation.wet_fraction=0.5",
                                "granulation.min_granule_size=3"};
  o.insert(o.end(), extra.begin(), extra.end());
  // quick_wet_config sets the seed keys; the population examples' file has none of them.
  std::vector<std::string> all = {"particles.count=400", "run.snapshot_every_rotations=0",
                                  "output.picture=false", "output.vtk=false", "run.threads=1"};
  all.insert(all.end(), o.begin(), o.end());
  return parse_config(
      testing::read_text(fs::path(GRANUDRUM_SOURCE_DIR) / "examples/quick-population.toml"),
      "quick-population.toml", all);
}

// Filled once per process; make_bed is deterministic, so both ranks hold the same bed (the bed
// of the quick wet drum: the same particles and drum keys).
const Bed& quick_bed() {
  static const Bed bed = make_bed(testing::quick_wet_config({0.1, 0.03, 0.05}));
  return bed;
}

using testing::bed_drum;

// The wet particles as the drum run gives them to the population (sim/drum_run.cpp).
std::vector<PopulationParticle> wet_of(const ParticleStore& p) {
  std::vector<PopulationParticle> out;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.wet()[i]) {
      out.push_back({p.id()[i], 4.0 / 3.0 * pi * std::pow(p.radius()[i], 3), p.liquid_volume()[i],
                     p.position()[i]});
    }
  }
  return out;
}

std::vector<GranulePopulation::Bond> bonds_of(const std::vector<GranuleTracker::Bond>& bonds) {
  std::vector<GranulePopulation::Bond> out;
  for (const GranuleTracker::Bond& b : bonds)
    out.push_back({b.a, b.b});
  return out;
}

// Two populations that followed the same states agree granule by granule and event by event:
// ids, counts, members and parts exactly; volumes, liquid and centres to round-off (the sums
// run over the particles in the order each process holds them).
void expect_same(const GranulePopulation& a, const GranulePopulation& b, int round) {
  ASSERT_EQ(a.granules().size(), b.granules().size()) << "round " << round;
  for (std::size_t k = 0; k < a.granules().size(); ++k) {
    const Granule& ga = a.granules()[k];
    const Granule& gb = b.granules()[k];
    EXPECT_EQ(ga.id, gb.id) << "round " << round;
    EXPECT_EQ(ga.count, gb.count) << "round " << round << ", granule " << ga.id;
    EXPECT_EQ(ga.members, gb.members) << "round " << round << ", granule " << ga.id;
    EXPECT_NEAR(ga.volume_m3, gb.volume_m3, 1e-12 * ga.volume_m3);
    EXPECT_NEAR(ga.liquid_m3, gb.liquid_m3, 1e-12 * ga.liquid_m3);
    EXPECT_NEAR(norm(ga.centre_m - gb.centre_m), 0.0, 1e-12 * norm(ga.centre_m) + 1e-18);
    EXPECT_EQ(ga.born_s, gb.born_s);
  }
  ASSERT_EQ(a.events().size(), b.events().size()) << "round " << round;
  for (std::size_t k = 0; k < a.events().size(); ++k) {
    const PopulationEvent& ea = a.events()[k];
    const PopulationEvent& eb = b.events()[k];
    EXPECT_EQ(ea.kind, eb.kind) << "round " << round << ", event " << k;
    EXPECT_EQ(ea.granule, eb.granule) << "round " << round << ", event " << k;
    EXPECT_EQ(ea.count, eb.count) << "round " << round << ", event " << k;
    EXPECT_EQ(ea.particle, eb.particle) << "round " << round << ", event " << k;
    ASSERT_EQ(ea.parts.size(), eb.parts.size()) << "round " << round << ", event " << k;
    for (std::size_t j = 0; j < ea.parts.size(); ++j) {
      EXPECT_EQ(ea.parts[j].granule, eb.parts[j].granule);
      EXPECT_EQ(ea.parts[j].count, eb.parts[j].count);
    }
  }
}

// Along a trajectory run on two ranks, at every sample: the population of the particles and
// bridges gathered from the ranks (what the drum run's writer analyses) against the population
// of a one-process engine restored from the same state (the portable checkpoint state, whose
// bridges come from the history keyed by ids, not from the gather). The largest granule spans
// the cut: each rank owns some of its members.
TEST_F(DistributedPopulation, GranulesAcrossTheCutAreTheOneProcessGranulesWithTheSameEvents) {
  const Config config = population_config();
  ParticleStore particles = quick_bed().particles;
  (void)wet_particles(particles, 0, 200, config.liquid.liquid_content, config.run.seed);
  const SimulationParameters params = simulation_parameters(config, particles);
  const Wall drum = bed_drum(config, quick_bed());
  MpiRunComm ranks(MPI_COMM_WORLD);
  auto two = ranks.make_engine(particles, params, drum);
  two->prepare();

  GranulePopulation gathered(config.granulation.min_granule_size);
  GranulePopulation restored(config.granulation.min_granule_size);
  std::map<PopulationEventKind, std::size_t> kinds;
  std::size_t rounds_spanning = 0;
  constexpr int rounds = 10;
  for (int round = 0; round < rounds; ++round) {
    const ParticleStore* all = two->gather_particles();
    std::vector<GranuleTracker::Bond> bonds;
    two->gather_bonds(bonds);
    std::vector<PopulationParticle> wet_two;
    if (world().rank == 0)
      wet_two = wet_of(*all);
    BinaryWriter state;
    two->save_state(state);
    // Which ranks own members of the largest granule (known on rank 0 once it has updated).
    std::vector<ParticleId> largest;
    if (world().rank == 0) {
      gathered.update(two->time(), wet_two, bonds_of(bonds));
      LocalDrumEngine one(particles, params, drum);
      BinaryReader in(state.bytes(), "the two ranks' state");
      one.load_state(in);
      std::vector<GranuleTracker::Bond> one_bonds;
      one.gather_bonds(one_bonds);
      EXPECT_EQ(one.step_count(), two->step_count());
      restored.update(one.time(), wet_of(*one.gather_particles()), bonds_of(one_bonds));
      expect_same(gathered, restored, round);
      for (const PopulationEvent& e : gathered.events())
        ++kinds[e.kind];
      const auto it =
          std::max_element(gathered.granules().begin(), gathered.granules().end(),
                           [](const Granule& a, const Granule& b) { return a.count < b.count; });
      if (it != gathered.granules().end())
        largest = it->members;
    }
    std::uint64_t count = largest.size();
    MPI_Bcast(&count, 1, MPI_UINT64_T, 0, MPI_COMM_WORLD);
    largest.resize(count);
    MPI_Bcast(largest.data(), static_cast<int>(count * sizeof(ParticleId)), MPI_BYTE, 0,
              MPI_COMM_WORLD);
    const DistributedSimulation& mine = dynamic_cast<DistributedDrumEngine&>(*two).distributed();
    const std::set<ParticleId> members(largest.begin(), largest.end());
    std::size_t owned = 0;
    for (std::size_t i = 0; i < mine.owned(); ++i)
      owned += members.count(mine.simulation().particles().id()[i]);
    const std::vector<std::size_t> per_rank = allgather(std::vector<std::size_t>{owned});
    if (std::all_of(per_rank.begin(), per_rank.end(), [](std::size_t n) { return n > 0; }))
      ++rounds_spanning;
    two->run(200);
  }
  if (world().rank != 0)
    return;
  // The granules span the cut at every sample, and the samples saw the population change (the
  // comparison is not of two empty or frozen lists). Measured: 10 of 10 samples spanning; the
  // events are in the log line below.
  EXPECT_EQ(rounds_spanning, static_cast<std::size_t>(rounds));
  EXPECT_GE(gathered.granules().size(), 2u);
  EXPECT_GT(kinds[PopulationEventKind::Accretion], 0u);
  EXPECT_GT(kinds[PopulationEventKind::Nucleation] + kinds[PopulationEventKind::Coalescence], 0u);
  std::cout << "[ population ] " << gathered.granules().size() << " granules at the end; events:";
  for (const auto& [kind, n] : kinds)
    std::cout << " " << to_string(kind) << " " << n;
  std::cout << "\n";
}

fs::path shared_dir(const std::string& name) {
  return testing::shared_dir("granudrum-mpi-population", name);
}

using testing::on_rank0;

// The drum run in mode "population" on two ranks: its first sample (the same state as one
// process's) has the one-process granules, and its files agree with each other: at every sample
// the granules are what the previous sample's and the events between them give.
TEST_F(DistributedPopulation, RunOnTwoRanksWritesTheOneProcessGranulesAndBalancedEvents) {
  const fs::path one = shared_dir("one"), two = shared_dir("two");
  const Config config =
      population_config({"run.rotations=0.01", "run.sample_every_steps=50",
                         "run.checkpoint_every_rotations=0.01", "run.snapshot_every_rotations=0"});
  const auto options = [](const fs::path& dir, RunComm* comm) {
    RunOptions o;
    o.outdir = dir;
    o.comm = comm;
    return o;
  };
  on_rank0([&] { run_drum(config, quick_bed(), options(one, nullptr)); });
  MpiRunComm ranks(MPI_COMM_WORLD);
  EXPECT_TRUE(run_drum(config, quick_bed(), options(two, &ranks)).completed);
  if (world().rank != 0)
    return;
  const auto g1 = read_csv_numeric(one / "granules.csv");
  const auto g2 = read_csv_numeric(two / "granules.csv");
  const auto first = [](const std::vector<std::vector<double>>& rows) {
    std::vector<std::vector<double>> out;
    for (const auto& r : rows) {
      if (r[0] == 0.0)
        out.push_back(r);
    }
    return out;
  };
  const auto f1 = first(g1), f2 = first(g2);
  ASSERT_EQ(f1.size(), f2.size());
  ASSERT_GE(f1.size(), 2u);
  for (std::size_t k = 0; k < f1.size(); ++k) {
    for (std::size_t c : {3u, 4u, 11u}) // granule, count, born_s: exact
      EXPECT_EQ(f1[k][c], f2[k][c]) << "granule row " << k << ", column " << c;
    for (std::size_t c = 5; c <= 10; ++c) // volume, liquid, centre, rg: to round-off
      EXPECT_NEAR(f1[k][c], f2[k][c], 1e-12 * std::abs(f1[k][c]) + 1e-18) << "column " << c;
  }
  // The events of the two-rank run carry each granule from one sample to the next: the count of
  // a granule that kept its id is its previous count plus its accretions, minus its erosions,
  // plus what coalescences brought and minus what breakages took (docs/population.md).
  const auto events = read_csv_numeric(two / "events.csv");
  std::map<double, std::map<double, double>> count_at; // step -> granule -> count
  for (const auto& r : g2)
    count_at[r[0]][r[3]] = r[4];
  std::map<double, std::map<double, double>> change; // step -> granule -> accretions - erosions
  std::set<std::pair<double, double>> structural;    // (step, granule) in a structural event
  for (const auto& e : events) {
    const int kind = static_cast<int>(e[4]);
    if (kind == 3)
      change[e[0]][e[5]] += 1.0;
    else if (kind == 4)
      change[e[0]][e[5]] -= 1.0;
    else
      structural.insert({e[0], e[5]});
    if (kind == 1 || kind == 2) {
      structural.insert({e[0], e[9]});
    }
  }
  std::size_t checked = 0;
  for (auto it = std::next(count_at.begin()); it != count_at.end(); ++it) {
    const auto& before = std::prev(it)->second;
    for (const auto& [granule, count] : it->second) {
      if (!before.count(granule) || structural.count({it->first, granule}))
        continue;
      EXPECT_EQ(count, before.at(granule) + change[it->first][granule])
          << "granule " << granule << " at step " << it->first;
      ++checked;
    }
  }
  EXPECT_GT(checked, 10u);
  const auto summary = read_json(two / "summary.json");
  EXPECT_EQ(summary["ranks"].get<int>(), 2);
  EXPECT_EQ(summary["population"]["samples"].get<std::size_t>(),
            read_csv_numeric(two / "granule_psd.csv").size());
  EXPECT_GT(summary["population"]["events"]["accretion"].get<std::size_t>(), 0u);
  fs::remove_all(one);
  fs::remove_all(two);
}

} // namespace
} // namespace granudrum
