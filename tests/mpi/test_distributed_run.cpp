// The drum run (`granudrum run`) on two MPI ranks: against the one-process run over a rotation,
// stopped and resumed bit for bit, checkpoints continued on another number of ranks, and the
// seed granule across the cut with the members it has on one process, and liquid sprayed onto a
// population bed conserved on two ranks.
#include "granudrum/analysis/union_find.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/io/simulation_state.hpp"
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
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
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
using testing::read_text;
using testing::world;

class DistributedRun : public testing::RankReducedTest {};

// The quick wet example at the size of the regression tests (support/quick_wet.hpp), one thread
// per rank, a tenth of a rotation.
Config quick_wet(const std::vector<std::string>& extra = {}) {
  return testing::quick_wet_config({0.1, 0.03, 0.05}, extra);
}

// Filled once per process; make_bed is deterministic, so both ranks hold the same bed.
const Bed& quick_bed() {
  static const Bed bed = make_bed(quick_wet());
  return bed;
}

fs::path shared_dir(const std::string& name) {
  return testing::shared_dir("granudrum-mpi-run", name);
}

RunOptions options_for(const fs::path& dir, RunComm* comm) {
  RunOptions o;
  o.outdir = dir;
  o.comm = comm;
  return o;
}

using testing::on_rank0;

struct Series {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
  std::size_t col(const std::string& name) const {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end())
      throw Error("no column " + name);
    return static_cast<std::size_t>(it - header.begin());
  }
  double mean(const std::string& name, std::size_t from = 0) const {
    const std::size_t c = col(name);
    double s = 0.0;
    for (std::size_t k = from; k < rows.size(); ++k)
      s += rows[k][c];
    return s / static_cast<double>(rows.size() - from);
  }
};

Series read_series(const fs::path& dir) {
  Series s;
  s.rows = read_csv_numeric(dir / "timeseries.csv", &s.header);
  return s;
}

// The ids of a snapshot's particles, and those labelled as the seed granule.
struct Snapshot {
  std::vector<ParticleId> ids;
  std::set<ParticleId> granule;
};
Snapshot read_snapshot(const fs::path& file) {
  std::vector<std::string> header;
  const auto rows = read_csv_numeric(file, &header);
  const auto id_col =
      static_cast<std::size_t>(std::find(header.begin(), header.end(), "id") - header.begin());
  const auto label_col =
      static_cast<std::size_t>(std::find(header.begin(), header.end(), "label") - header.begin());
  Snapshot s;
  for (const auto& r : rows) {
    s.ids.push_back(static_cast<ParticleId>(r[id_col]));
    if (r[label_col] == 0.0)
      s.granule.insert(static_cast<ParticleId>(r[id_col]));
  }
  std::sort(s.ids.begin(), s.ids.end());
  return s;
}

TEST_F(DistributedRun, TwoRanksMatchOneProcessOverARotation) {
  const fs::path one = shared_dir("one"), two = shared_dir("two");
  const Config config = quick_wet({"run.rotations=1.0", "run.checkpoint_every_rotations=0.5",
                                   "run.snapshot_every_rotations=0.5"});
  on_rank0([&] { run_drum(config, quick_bed(), options_for(one, nullptr)); });
  MpiRunComm ranks(MPI_COMM_WORLD);
  const RunResult r = run_drum(config, quick_bed(), options_for(two, &ranks));
  EXPECT_TRUE(r.completed);
  // A second realisation of the one-process run (two threads: another order of the sums, the
  // same physics) gives the spread that a single chaotic realisation has.
  const fs::path other = shared_dir("one-two-threads");
  const Config config_2t = quick_wet({"run.rotations=1.0", "run.checkpoint_every_rotations=0.5",
                                      "run.snapshot_every_rotations=0.5", "run.threads=2"});
  on_rank0([&] { run_drum(config_2t, quick_bed(), options_for(other, nullptr)); });
  if (world().rank != 0)
    return;
  const Series a = read_series(one), b = read_series(two), a2 = read_series(other);
  ASSERT_EQ(a.rows.size(), b.rows.size());
  ASSERT_GT(a.rows.size(), 50u);
  const std::size_t liquid = a.col("liquid_total_m3"), step = a.col("step");
  const double liquid0 = a.rows[0][liquid];
  for (std::size_t k = 0; k < a.rows.size(); ++k) {
    EXPECT_EQ(a.rows[k][step], b.rows[k][step]);
    // Liquid conserved to round-off on both, every sample.
    EXPECT_NEAR(b.rows[k][liquid], liquid0, 1e-12 * liquid0) << "row " << k;
  }
  // The first sample is the same state: the same contacts, bridges, granule and clusters.
  for (const char* c : {"contacts", "wall_contacts", "bridges", "N_g", "free_wet", "clusters"})
    EXPECT_EQ(a.rows[0][a.col(c)], b.rows[0][b.col(c)]) << c;
  EXPECT_NEAR(a.rows[0][a.col("kinetic_energy_J")], b.rows[0][b.col("kinetic_energy_J")],
              1e-9 * a.rows[0][a.col("kinetic_energy_J")]);
  // Then the trajectories part chaotically (docs/mpi.md); the flow is the same: the means over
  // the rotation agree within the spread of one realisation (measured differences in
  // docs/mpi.md; beta of a 400-particle bed has a sample spread of 13 degrees).
  const std::size_t half = a.rows.size() / 2;
  EXPECT_NEAR(b.mean("beta_deg", half), a.mean("beta_deg", half), 8.0);
  // The mean speed: within 10 %, or twice the difference of the two one-process realisations
  // (with the exact tangential step those differ by up to 14 %: the isolated contacts of the
  // flowing layer now keep their exact tangential restitution, docs/models.md).
  const double speed_spread =
      std::abs(a2.mean("mean_speed_m_s", half) - a.mean("mean_speed_m_s", half));
  EXPECT_NEAR(b.mean("mean_speed_m_s", half), a.mean("mean_speed_m_s", half),
              std::max(0.1 * a.mean("mean_speed_m_s", half), 2.0 * speed_spread))
      << "two one-process realisations: " << a.mean("mean_speed_m_s", half) << " and "
      << a2.mean("mean_speed_m_s", half);
  EXPECT_NEAR(b.mean("contacts"), a.mean("contacts"), 0.08 * a.mean("contacts"));
  EXPECT_NEAR(b.mean("bridges"), a.mean("bridges"), 0.08 * a.mean("bridges"));
  // The granule's size is the most variable of these (it may split in one realisation and not
  // in another): within 20 %, or twice the difference of the two one-process realisations.
  const double ng_spread = std::abs(a2.mean("N_g") - a.mean("N_g"));
  EXPECT_NEAR(b.mean("N_g"), a.mean("N_g"), std::max(0.2 * a.mean("N_g"), 2.0 * ng_spread))
      << "two one-process realisations: " << a.mean("N_g") << " and " << a2.mean("N_g");
  // Every particle once in the last snapshot; the seed granule of the first has the same members.
  const Snapshot first_a = read_snapshot(one / "snapshots/frame_000000.csv");
  const Snapshot first_b = read_snapshot(two / "snapshots/frame_000000.csv");
  EXPECT_EQ(first_a.granule, first_b.granule);
  EXPECT_FALSE(first_b.granule.empty());
  const Snapshot last = read_snapshot(two / "snapshots/frame_000002.csv");
  ASSERT_EQ(last.ids.size(), quick_bed().particles.size());
  for (std::size_t k = 0; k < last.ids.size(); ++k)
    EXPECT_EQ(last.ids[k], static_cast<ParticleId>(k)) << "a particle lost or duplicated";
  const auto summary = read_json(two / "summary.json");
  EXPECT_EQ(summary["ranks"].get<int>(), 2);
  EXPECT_LT(summary["mpi"]["imbalance"].get<double>(), 1.1);
  fs::remove_all(one);
  fs::remove_all(two);
}

TEST_F(DistributedRun, StoppedAndResumedOnTwoRanksIsBitIdentical) {
  const fs::path a = shared_dir("a"), b = shared_dir("b");
  const Config config = quick_wet();
  MpiRunComm ranks(MPI_COMM_WORLD);
  run_drum(config, quick_bed(), options_for(a, &ranks));
  // B is stopped by a request that reaches rank 0 alone (a signal): both ranks stop at its first
  // chunk boundary. Resumed, it stops again at N_r = 0.05 (--stop-at-rotations), and then runs
  // to the end.
  std::atomic<bool> stop{world().rank == 0};
  RunOptions ob = options_for(b, &ranks);
  ob.stop_requested = &stop;
  const RunResult first = run_drum(config, quick_bed(), ob);
  EXPECT_FALSE(first.completed);
  EXPECT_EQ(first.steps, 0u);
  RunOptions resume = options_for(b, &ranks);
  resume.stop_at_rotations = 0.05;
  EXPECT_FALSE(resume_drum(resume).completed);
  resume.stop_at_rotations = 0.0;
  const RunResult second = resume_drum(resume);
  EXPECT_TRUE(second.completed);
  if (world().rank == 0) {
    EXPECT_EQ(read_text(a / "timeseries.csv"), read_text(b / "timeseries.csv"));
    EXPECT_EQ(read_text(a / "velocity_profile.csv"), read_text(b / "velocity_profile.csv"));
    // The final states are the same bits, and so are the whole checkpoints (they hold no
    // wall-clock time).
    const std::string pa = read_checkpoint_payload(a / "checkpoint.bin");
    const std::string pb = read_checkpoint_payload(b / "checkpoint.bin");
    EXPECT_TRUE(pa == pb) << "the final states differ";
    for (const auto& e : fs::directory_iterator(a / "snapshots")) {
      EXPECT_EQ(read_text(e.path()), read_text(b / "snapshots" / e.path().filename()))
          << e.path().filename();
    }
    fs::remove_all(a);
    fs::remove_all(b);
  }
}

using testing::bed_drum;

// The engine-level state of a checkpoint: its PortableState (the distributed runs' kind), or
// the one-process exact state made portable.
PortableState state_of_checkpoint(const fs::path& dir, const Config& config, const Bed& bed) {
  const std::string payload = read_checkpoint_payload(dir / "checkpoint.bin");
  BinaryReader in(payload, "checkpoint");
  if (PortableState::next_is_portable(in)) {
    PortableState s = PortableState::load(in);
    s.cuts_m.clear();
    return s;
  }
  SimulationParameters params = simulation_parameters(config, bed.particles);
  Simulation sim(ParticleStore{}, params, true);
  sim.add_wall(bed_drum(config, bed));
  load_simulation_state(in, sim);
  return sim.export_state();
}

std::string bytes_of(const PortableState& s) {
  BinaryWriter w;
  s.save(w);
  return w.take();
}

// How far two stores of the same particles (matched by id) are apart: the largest position
// difference (m) and the root mean square velocity difference (m/s).
struct Apart {
  double position_m = 0.0;
  double velocity_rms_m_s = 0.0;
};

Apart apart(const ParticleStore& a, const ParticleStore& b) {
  Apart d;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::size_t j = b.index_of(a.id()[i]);
    d.position_m = std::max(d.position_m, norm(a.position()[i] - b.position()[j]));
    d.velocity_rms_m_s += norm2(a.velocity()[i] - b.velocity()[j]);
  }
  d.velocity_rms_m_s = std::sqrt(d.velocity_rms_m_s / static_cast<double>(a.size()));
  return d;
}

TEST_F(DistributedRun, CheckpointsContinueOnAnotherNumberOfRanks) {
  const fs::path ref = shared_dir("ref"), one = shared_dir("one"), two = shared_dir("two"),
                 back = shared_dir("back");
  const Config config = quick_wet();
  MpiRunComm ranks(MPI_COMM_WORLD);
  // One process stops; its exact checkpoint is continued on two ranks.
  on_rank0([&] {
    run_drum(config, quick_bed(), options_for(ref, nullptr));
    RunOptions o = options_for(one, nullptr);
    o.stop_at_rotations = 0.05;
    EXPECT_FALSE(run_drum(config, quick_bed(), o).completed);
    fs::copy(one, two, fs::copy_options::recursive);
  });
  std::string saved_by_one;
  on_rank0([&] { saved_by_one = bytes_of(state_of_checkpoint(one, config, quick_bed())); });
  {
    // Loaded on two ranks and gathered again, the state is the saved one bit for bit: every
    // field of every particle, every contact's and bridge's history, the clock.
    auto engine = ranks.make_engine(quick_bed().particles,
                                    simulation_parameters(config, quick_bed().particles),
                                    bed_drum(config, quick_bed()));
    std::string payload;
    if (world().rank == 0)
      payload = read_checkpoint_payload(one / "checkpoint.bin");
    ranks.broadcast(payload);
    BinaryReader in(payload, "checkpoint");
    engine->load_state(in);
    BinaryWriter out;
    engine->save_state(out);
    if (world().rank == 0) {
      BinaryReader back_in(out.bytes(), "gathered");
      PortableState gathered = PortableState::load(back_in);
      EXPECT_EQ(gathered.cuts_m.size(), 1u);
      gathered.cuts_m.clear();
      // The bridge volumes are recomputed after the lists are rebuilt, from the global pool of
      // liquid: on ranks a sum in rank order, on one process in storage order, so they may
      // differ in the last bits; everything else is the same bytes.
      {
        BinaryReader saved_in(saved_by_one, "saved");
        PortableState saved = PortableState::load(saved_in);
        ASSERT_EQ(gathered.pairs.size(), saved.pairs.size());
        for (std::size_t q = 0; q < saved.pairs.size(); ++q) {
          EXPECT_NEAR(gathered.pairs[q].state.bridge_volume, saved.pairs[q].state.bridge_volume,
                      1e-14 * saved.pairs[q].state.bridge_volume);
          gathered.pairs[q].state.bridge_volume = saved.pairs[q].state.bridge_volume;
        }
        EXPECT_EQ(bytes_of(gathered), bytes_of(saved));
      }
      EXPECT_GT(gathered.pairs.size(), 100u);
      EXPECT_GT(gathered.walls.size(), 10u);
    }
    // One step on: the first half-kick and drift use the saved velocities and forces only, so
    // the positions are one process's bit for bit. The velocities then differ by the order of
    // the dissipative sweep (docs/mpi.md), and by no more than one process differs from itself
    // when the same state is restored in another storage order (Simulation::restore, id order).
    // A lost spring, bridge or facet contact would stand out: one bridge's capillary force
    // alone changes a particle's velocity by about 4 cm/s in one step.
    engine->run(1);
    const ParticleStore* on_ranks = engine->gather_particles();
    if (world().rank == 0) {
      const SimulationParameters params = simulation_parameters(config, quick_bed().particles);
      LocalDrumEngine exact(quick_bed().particles, params, bed_drum(config, quick_bed()));
      LocalDrumEngine reordered(quick_bed().particles, params, bed_drum(config, quick_bed()));
      BinaryReader exact_in(payload, "checkpoint");
      exact.load_state(exact_in);
      BinaryWriter portable;
      exact.simulation().export_state().save(portable);
      BinaryReader portable_in(portable.bytes(), "portable");
      reordered.load_state(portable_in);
      exact.run(1);
      reordered.run(1);
      const Apart by_ranks = apart(exact.simulation().particles(), *on_ranks);
      const Apart order = apart(exact.simulation().particles(), reordered.simulation().particles());
      EXPECT_EQ(by_ranks.position_m, 0.0);
      EXPECT_EQ(order.position_m, 0.0);
      // Measured over six states of this run: 1.25 to 1.45 times the reordered difference (1.24
      // with the exact normal pair step, whose isolated pairs do not depend on the order). With
      // the exact tangential step, 2.5 at this state (5.6e-5 against 2.3e-5 m/s; the largest
      // differences at the granule by the cut). With the network's normal decay in two halves
      // swept in opposite orders, 4.4 (1.18e-4 against 2.7e-5 m/s): on ranks the owned-ghost
      // pairs take both halves back to back, in the middle of the sweep, where one process
      // takes them among the rest. The bound is 6: a lost bridge alone (about 4 cm/s on two of
      // the 600 particles, 2.3e-3 m/s rms) would exceed it 14 times.
      EXPECT_LE(by_ranks.velocity_rms_m_s, 6.0 * order.velocity_rms_m_s + 1e-12)
          << "one process reordered: " << order.velocity_rms_m_s << " m/s";
    }
  }
  const RunResult on_two = resume_drum(options_for(two, &ranks));
  EXPECT_TRUE(on_two.completed);
  on_rank0([&] { // an ASSERT leaves the lambda, and rank 1 does not wait for rank 0 in vain
    // The samples up to the stop (N_r = 0.05, sample 15 of 28) are the one-process run's;
    // after it the two runs part chaotically within a few samples (the contact count of one
    // sample swings by 15 % from the next), so the 13 samples after the stop are compared on
    // average, and the liquid stays conserved.
    const Series r = read_series(ref), t = read_series(two);
    ASSERT_EQ(r.rows.size(), t.rows.size());
    const std::size_t liquid = r.col("liquid_total_m3"), contacts = r.col("contacts");
    const double liquid0 = r.rows[0][liquid];
    std::size_t resumed_at = 0;
    while (resumed_at < t.rows.size() && t.rows[resumed_at] == r.rows[resumed_at])
      ++resumed_at;
    EXPECT_GT(resumed_at, 10u);
    for (std::size_t k = 0; k < t.rows.size(); ++k)
      EXPECT_NEAR(t.rows[k][liquid], liquid0, 1e-12 * liquid0) << "row " << k;
    ASSERT_LT(resumed_at + 10, t.rows.size());
    double contacts_ref = 0.0, contacts_two = 0.0;
    for (std::size_t k = resumed_at; k < t.rows.size(); ++k) {
      contacts_ref += r.rows[k][contacts];
      contacts_two += t.rows[k][contacts];
    }
    EXPECT_NEAR(contacts_two, contacts_ref, 0.10 * contacts_ref); // measured: 3 %
  });
  // A checkpoint of two ranks continues on one process (rank 0 alone).
  {
    RunOptions o = options_for(back, &ranks);
    o.stop_at_rotations = 0.05;
    EXPECT_FALSE(run_drum(config, quick_bed(), o).completed);
  }
  on_rank0([&] {
    const PortableState saved = state_of_checkpoint(back, config, quick_bed());
    // Restored by one process and made portable again: the same bits.
    SimulationParameters params = simulation_parameters(config, quick_bed().particles);
    LocalDrumEngine engine(quick_bed().particles, params, bed_drum(config, quick_bed()));
    const std::string payload = read_checkpoint_payload(back / "checkpoint.bin");
    BinaryReader in(payload, "checkpoint");
    engine.load_state(in);
    EXPECT_EQ(bytes_of(engine.simulation().export_state()), bytes_of(saved));
    const RunResult r = resume_drum(options_for(back, nullptr));
    EXPECT_TRUE(r.completed);
    const Series s = read_series(back);
    const double liquid0 = s.rows[0][s.col("liquid_total_m3")];
    for (const auto& row : s.rows)
      EXPECT_NEAR(row[s.col("liquid_total_m3")], liquid0, 1e-12 * liquid0);
    EXPECT_EQ(read_json(back / "summary.json")["ranks"].get<int>(), 1);
  });
  on_rank0([&] {
    for (const fs::path& d : {ref, one, two, back})
      fs::remove_all(d);
  });
}

// A spray onto a dry population bed (docs/population.md, "Spraying and dripping"): on two ranks
// the liquid is added on rank 0 to the gathered particles and distributed again at every sample;
// the total liquid is what was added, to round-off, and that is what one process adds.
TEST_F(DistributedRun, SprayedLiquidIsConservedOnTwoRanks) {
  const fs::path one = shared_dir("spray-one"), two = shared_dir("spray-two");
  const Config config = parse_config(
      read_text(fs::path(GRANUDRUM_SOURCE_DIR) / "examples/quick-population.toml"),
      "quick-population.toml",
      std::vector<std::string>{
          "particles.count=400", "granulation.min_granule_size=3", "granulation.wet_fraction=0",
          "spray.rate_m3_s=1e-10", "spray.x_over_radius=0.1", "spray.width_over_radius=0.6",
          "run.rotations=0.03", "run.sample_every_steps=100", "run.checkpoint_every_rotations=0.03",
          "run.snapshot_every_rotations=0", "output.picture=false", "output.vtk=false",
          "run.threads=1"});
  on_rank0([&] { run_drum(config, quick_bed(), options_for(one, nullptr)); });
  MpiRunComm ranks(MPI_COMM_WORLD);
  EXPECT_TRUE(run_drum(config, quick_bed(), options_for(two, &ranks)).completed);
  if (world().rank != 0)
    return;
  const Series a = read_series(one), b = read_series(two);
  ASSERT_EQ(a.rows.size(), b.rows.size());
  const std::size_t total = b.col("liquid_total_m3"), added = b.col("liquid_added_m3");
  for (std::size_t k = 0; k < b.rows.size(); ++k) {
    EXPECT_NEAR(b.rows[k][total], b.rows[k][added], 1e-12 * b.rows[k][added]) << "row " << k;
    EXPECT_NEAR(b.rows[k][added], a.rows[k][added], 1e-12 * a.rows[k][added]) << "row " << k;
  }
  EXPECT_GT(b.rows.back()[added], 0.0);
  const auto summary = read_json(two / "summary.json");
  EXPECT_EQ(summary["ranks"].get<int>(), 2);
  EXPECT_EQ(summary["liquid_added"]["missed_m3"].get<double>(), 0.0);
  fs::remove_all(one);
  fs::remove_all(two);
}

// The seed granule sits at the bed's centre, where the two slabs meet: its bridges cross the
// cut. Gathered from the ranks, its members are those of one process.
TEST_F(DistributedRun, GranuleAcrossTheCutHasTheOneProcessMembers) {
  const Config config = quick_wet();
  ParticleStore particles = quick_bed().particles;
  const WettingResult w =
      wet_particles(particles, config.granulation.n_granule, config.granulation.n_wet,
                    config.liquid.liquid_content, config.run.seed);
  SimulationParameters params = simulation_parameters(config, particles);
  const Wall drum = bed_drum(config, quick_bed());

  // The granule: the bridge cluster of the first seed particle.
  const auto members_of = [&](const std::vector<GranuleTracker::Bond>& bonds) {
    UnionFind uf(particles.max_id());
    for (const auto& b : bonds)
      uf.unite(b.a, b.b);
    std::set<ParticleId> m;
    for (ParticleId id : particles.id()) {
      if (uf.find(id) == uf.find(w.granule.front()))
        m.insert(id);
    }
    return m;
  };
  MpiRunComm ranks(MPI_COMM_WORLD);
  auto two = ranks.make_engine(particles, params, drum);
  LocalDrumEngine one(particles, params, drum);
  one.prepare();
  two->prepare();
  for (int round = 0; round < 2; ++round) {
    std::vector<GranuleTracker::Bond> b1, b2;
    one.gather_bonds(b1);
    two->gather_bonds(b2);
    if (world().rank == 0) {
      const std::set<ParticleId> m1 = members_of(b1), m2 = members_of(b2);
      EXPECT_GE(m1.size(), 30u);
      if (round == 0) {
        EXPECT_EQ(m1, m2); // the same state: the same bridges
      } else {
        // 200 steps on: the trajectories have parted at round-off, the granule not.
        std::vector<ParticleId> differ;
        std::set_symmetric_difference(m1.begin(), m1.end(), m2.begin(), m2.end(),
                                      std::back_inserter(differ));
        EXPECT_LE(differ.size(), 2u);
      }
    }
    one.run(200);
    two->run(200);
  }
  // The granule spans the cut: each rank owns some of its members.
  std::vector<GranuleTracker::Bond> b1;
  one.gather_bonds(b1);
  const std::set<ParticleId> m = members_of(b1);
  const DistributedSimulation& mine = dynamic_cast<DistributedDrumEngine&>(*two).distributed();
  std::vector<ParticleId> owned_members;
  for (std::size_t i = 0; i < mine.owned(); ++i) {
    if (m.count(mine.simulation().particles().id()[i]))
      owned_members.push_back(mine.simulation().particles().id()[i]);
  }
  const std::vector<std::size_t> counts = allgather(std::vector<std::size_t>{owned_members.size()});
  for (std::size_t r = 0; r < counts.size(); ++r)
    EXPECT_GT(counts[r], 5u) << "members owned by rank " << r;
}

} // namespace
} // namespace granudrum
