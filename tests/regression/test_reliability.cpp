// Reliability of a run end to end: the quick wet example's granule bookkeeping, exact restart
// after a stop and after kill -9, thread-count agreement, checkpoint refusal, and the blow-up
// and lost-particle diagnostics (issue: reliability).
#include "granudrum/core/error.hpp"
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/io/simulation_state.hpp"
#include "granudrum/sim/drum_run.hpp"

#include "support/bed_cache.hpp"
#include "support/files.hpp"
#include "support/quick_wet.hpp"
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

using testing::read_text;

// The quick wet example, smaller and shorter so that the file runs in about a minute.
Config quick_wet(const std::vector<std::string>& extra = {}) {
  return testing::quick_wet_config({0.12, 0.03, 0.06}, extra);
}

const Bed& shared_bed() {
  static const Bed bed = testing::cached_bed(quick_wet());
  return bed;
}

// The drum of the bed, turning at 111 rad/s, as the wall of a bare Simulation.
void add_bed_drum(Simulation& sim, const Bed& bed) {
  DrumGeometry d;
  d.diameter_m = bed.drum_diameter_m;
  d.length_m = bed.drum_length_m;
  d.n_facets = bed.drum_n_facets;
  d.omega_rad_s = 111.0;
  sim.add_wall(make_drum_wall(d));
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() /
                     ("granudrum-reliability-" + name + "-" + std::to_string(getpid()));
  fs::remove_all(d);
  return d;
}

RunOptions options_for(const fs::path& dir) {
  RunOptions o;
  o.outdir = dir;
  return o;
}

TEST(QuickWet, GranuleBookkeepingAndLiquidHoldAtEverySample) {
  const fs::path dir = fresh_dir("wet");
  const Config config = quick_wet();
  const RunResult r = run_drum(config, shared_bed(), options_for(dir));
  EXPECT_TRUE(r.completed);
  std::vector<std::string> header;
  const auto rows = read_csv_numeric(dir / "timeseries.csv", &header);
  ASSERT_GT(rows.size(), 10u);
  const auto col = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    EXPECT_NE(it, header.end()) << name;
    return static_cast<std::size_t>(it - header.begin());
  };
  const std::size_t ng = col("N_g"), plus = col("N_g_plus"), minus = col("N_g_minus"),
                    liquid = col("liquid_total_m3"), bridges = col("bridges");
  const double n_g0 = static_cast<double>(config.granulation.n_granule);
  const double liquid0 = rows.front()[liquid];
  EXPECT_GT(liquid0, 0.0);
  for (const auto& row : rows) {
    EXPECT_EQ(row[ng], n_g0 + row[plus] - row[minus]);  // N_g = N_g0 + N_g+ - N_g-, exactly
    EXPECT_NEAR(row[liquid], liquid0, 1e-12 * liquid0); // liquid conserved to round-off
  }
  EXPECT_GT(rows.back()[bridges], 0.0);
  // The seed granule holds together over the short run: its identity is carried, not lost.
  EXPECT_GT(rows.back()[ng], static_cast<double>(config.granulation.disappear_threshold));
  const auto summary = read_json(dir / "summary.json");
  for (const char* key :
       {"k_plus", "k_minus", "k_plus_err", "k_minus_err", "N_g_final", "granule_survived"}) {
    EXPECT_TRUE(summary.contains(key)) << key;
  }
  EXPECT_EQ(summary["N_g_final"].get<double>(), rows.back()[ng]);
  EXPECT_TRUE(fs::exists(dir / "fit.json"));
  EXPECT_TRUE(fs::exists(dir / "velocity_profile.csv"));
  fs::remove_all(dir);
}

TEST(Restart, StoppedAndResumedRunIsBitIdentical) {
  const fs::path a = fresh_dir("a"), b = fresh_dir("b");
  const Config config = quick_wet();
  run_drum(config, shared_bed(), options_for(a));
  // B stops twice (--stop-at-rotations, the same step on every machine) and goes on twice.
  RunOptions ob = options_for(b);
  ob.stop_at_rotations = 0.04;
  ASSERT_FALSE(run_drum(config, shared_bed(), ob).completed);
  std::vector<std::string> header;
  const auto first = read_csv_numeric(b / "timeseries.csv", &header);
  const auto n_r =
      static_cast<std::size_t>(std::find(header.begin(), header.end(), "N_r") - header.begin());
  ASSERT_LT(n_r, header.size());
  ASSERT_GE(first.size(), 2u);
  // It stopped at the first sample at or past N_r = 0.04.
  EXPECT_GE(first.back()[n_r], 0.04);
  EXPECT_LT(first[first.size() - 2][n_r], 0.04);
  RunOptions resume = options_for(b);
  resume.stop_at_rotations = 0.02; // already past: refused, the run untouched
  try {
    resume_drum(resume);
    ADD_FAILURE() << "resumed towards a stop it had passed";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--stop-at-rotations 0.02"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(read_csv_numeric(b / "timeseries.csv").size(), first.size());
  resume.stop_at_rotations = 0.08;
  EXPECT_FALSE(resume_drum(resume).completed);
  resume.stop_at_rotations = 0.0;
  const RunResult second = resume_drum(resume);
  EXPECT_TRUE(second.completed);
  EXPECT_EQ(read_text(a / "timeseries.csv"), read_text(b / "timeseries.csv"));
  EXPECT_EQ(read_text(a / "fit.json"), read_text(b / "fit.json"));
  EXPECT_EQ(read_text(a / "velocity_profile.csv"), read_text(b / "velocity_profile.csv"));
  for (const auto& e : fs::directory_iterator(a / "snapshots")) {
    EXPECT_EQ(read_text(e.path()), read_text(b / "snapshots" / e.path().filename()))
        << e.path().filename();
  }
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(Restart, CorruptedOrTruncatedCheckpointIsRefused) {
  const fs::path dir = fresh_dir("corrupt");
  run_drum(quick_wet({"run.rotations=0.02"}), shared_bed(), options_for(dir));
  const fs::path ck = dir / "checkpoint.bin";
  const std::string good = read_text(ck);
  EXPECT_NO_THROW(read_checkpoint_payload(ck));
  const auto expect_refused = [&](const std::string& bytes, const std::string& part) {
    std::ofstream(ck, std::ios::binary | std::ios::trunc) << bytes;
    try {
      resume_drum(options_for(dir));
      ADD_FAILURE() << "accepted a bad checkpoint (" << part << ")";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  std::string flipped = good;
  flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x10);
  expect_refused(flipped, "checksum");
  expect_refused(good.substr(0, good.size() - 7), "truncated");
  expect_refused(good.substr(0, 10), "not a granudrum checkpoint");
  std::string version = good;
  version[std::string("GRANUDRUM-CHECKPOINT\n").size()] = 9; // format version 9
  expect_refused(version, "version");
  fs::remove_all(dir);
}

TEST(Restart, KillNineDuringRunsNeverLeavesAnUnreadableCheckpoint) {
  // The program writes a checkpoint every few hundred steps; kill -9 it at random moments and
  // check that the checkpoint it leaves, if any, always reads.
  const fs::path bed_path = fresh_dir("kill-bed");
  write_bed(bed_path, shared_bed());
  const std::string exe = std::string(GRANUDRUM_BINARY_DIR) + "/apps/granudrum";
  const std::string config_path = std::string(GRANUDRUM_SOURCE_DIR) + "/examples/quick-wet.toml";
  std::mt19937 rng(12345);
  int checked = 0;
  for (int attempt = 0; attempt < 6; ++attempt) {
    const fs::path dir = fresh_dir("kill" + std::to_string(attempt));
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      const std::string out = dir.string(), bed = bed_path.string();
      execl(exe.c_str(), exe.c_str(), "-q", "run", config_path.c_str(), "--bed", bed.c_str(), "-o",
            out.c_str(), "--set", "run.rotations=1", "--set",
            "run.checkpoint_every_rotations=0.005", "--set", "output.vtk=false", "--set",
            "output.picture=false", "--set", "particles.count=400", "--set",
            "granulation.n_granule=40", "--set", "granulation.n_wet=100", "--set", "run.threads=1",
            static_cast<char*>(nullptr));
      _exit(127);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(800 + static_cast<int>(rng() % 1500)));
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    if (fs::exists(dir / "checkpoint.bin")) {
      EXPECT_NO_THROW(read_checkpoint_payload(dir / "checkpoint.bin")) << "attempt " << attempt;
      ++checked;
    }
    fs::remove_all(dir);
  }
  EXPECT_GT(checked, 0) << "no run got as far as its first checkpoint";
  fs::remove(bed_path);
}

TEST(Threads, SameThreadCountIsBitIdenticalAndTwoThreadsAgreeWithOne) {
  // A given thread count is deterministic. Different counts sweep the dissipative pairs in a
  // different order (each range first, then the pairs between ranges), which changes the result
  // by the splitting error of the sweep, not by round-off alone; the trajectories then part and
  // diverge chaotically. Over a short run they must agree to a small fraction of a particle size.
  const Config config = quick_wet();
  const Bed& bed = shared_bed();
  const auto run_steps = [&](int threads, int steps) {
    SimulationParameters p = simulation_parameters(config, bed.particles);
    p.threads = threads;
    Simulation sim(bed.particles, p);
    add_bed_drum(sim, bed);
    sim.run(static_cast<std::uint64_t>(steps));
    std::vector<Vec3> x(sim.particles().size());
    for (std::size_t i = 0; i < x.size(); ++i)
      x[sim.particles().id()[i]] = sim.particles().position()[i];
    return x;
  };
  const auto worst = [](const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
    double w = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i)
      w = std::max(w, norm(a[i] - b[i]));
    return w;
  };
  EXPECT_EQ(worst(run_steps(2, 300), run_steps(2, 300)), 0.0);
  for (int steps : {10, 300}) {
    const double w = worst(run_steps(1, steps), run_steps(2, steps));
    RecordProperty("max_position_difference_m_after_" + std::to_string(steps),
                   fmt::format("{:.3g}", w));
    EXPECT_LT(w, 1e-3 * config.particles.d_min_m)
        << steps << " steps"; // stated: 1e-3 d_min over 300 steps
  }
}

TEST(Threads, TheSameRunWritesTheSameCheckpointBytes) {
  // A checkpoint is the state as bytes, padding included: two runs of the same configuration
  // must write the same bytes (no uninitialised memory in the file), so that saved states can
  // be compared with cmp.
  const Config config = quick_wet();
  const Bed& bed = shared_bed();
  const auto state_after = [&](int steps) {
    Simulation sim(bed.particles, simulation_parameters(config, bed.particles));
    add_bed_drum(sim, bed);
    sim.run(static_cast<std::uint64_t>(steps));
    BinaryWriter out;
    save_simulation_state(out, sim);
    return out.take();
  };
  const std::string a = state_after(400);
  EXPECT_GT(a.size(), 1000u);
  EXPECT_TRUE(a == state_after(400)) << "two identical runs saved different bytes";
}

TEST(Restart, ContactFlagsWithUnknownBitsAreRefused) {
  // A contact's flags say what its record holds; a bit this version does not know would be
  // read as some other state of the contact, so a saved state that has one is refused (as the
  // MPI and portable unpacking do).
  const Config config = quick_wet();
  const Bed& bed = shared_bed();
  Simulation sim(bed.particles, simulation_parameters(config, bed.particles));
  add_bed_drum(sim, bed);
  sim.run(400);
  const auto history = sim.pair_history();
  const auto touching = std::find_if(history.begin(), history.end(),
                                     [](const ContactState& h) { return h.touching(); });
  ASSERT_NE(touching, history.end()) << "the settled bed has no contact";
  BinaryWriter out;
  save_simulation_state(out, sim);
  std::string bytes = out.take();
  // The slot's record as saved: its bytes are unique (a spring of 24 random-looking bytes).
  const std::string record(reinterpret_cast<const char*>(&*touching), sizeof(ContactState));
  const std::size_t at = bytes.find(record);
  ASSERT_NE(at, std::string::npos);
  const auto load = [&](const std::string& state) {
    Simulation loaded(bed.particles, simulation_parameters(config, bed.particles));
    add_bed_drum(loaded, bed);
    BinaryReader in(state, "state");
    load_simulation_state(in, loaded);
  };
  EXPECT_NO_THROW(load(bytes));
  bytes[at] = static_cast<char>(bytes[at] | 0x80);
  try {
    load(bytes);
    ADD_FAILURE() << "accepted contact flags with an unknown bit";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("unknown bits"), std::string::npos) << e.what();
  }
}

TEST(Diagnostics, RunawayOverlapStopsWithADiagnostic) {
  Bed bed = shared_bed();
  // Shoot particle 0 and its nearest neighbour into each other, each by 0.3 of the smaller
  // radius in one step: an overlap no stable run produces. (A bed that overlaps so much from the
  // start is refused before the first step: ImpossibleBedsAreRefusedByName.)
  ParticleStore& p = bed.particles;
  std::size_t j = 1;
  for (std::size_t k = 1; k < p.size(); ++k) {
    if (norm(p.position()[k] - p.position()[0]) < norm(p.position()[j] - p.position()[0]))
      j = k;
  }
  const Config config = quick_wet({"granulation.enabled=false"});
  const double dt = simulation_parameters(config, p).dt;
  const Vec3 u = (p.position()[j] - p.position()[0]) / norm(p.position()[j] - p.position()[0]);
  const double speed = 0.3 * std::min(p.radius()[0], p.radius()[j]) / dt;
  p.velocity()[0] = u * speed;
  p.velocity()[j] = u * -speed;
  const fs::path dir = fresh_dir("overlap");
  try {
    run_drum(config, bed, options_for(dir));
    ADD_FAILURE() << "no diagnostic";
  } catch (const SimulationError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("overlap"), std::string::npos) << what;
    EXPECT_NE(what.find("dt"), std::string::npos) << what; // says what to change
  }
  const auto diag = read_json(dir / "diagnostic.json");
  EXPECT_EQ(diag["kind"], "overlap");
  EXPECT_EQ(diag["particles"].size(), 2u);
  EXPECT_TRUE(fs::exists(dir / "failed_state.bin"));
  fs::remove_all(dir);
}

TEST(Diagnostics, ParticleForcedThroughTheWallIsReported) {
  Bed bed = shared_bed();
  ParticleStore& p = bed.particles;
  // The particle nearest the wall, shot outward at 200 m/s: it passes the facets in one step.
  std::size_t k = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (std::hypot(p.position()[i].x, p.position()[i].y) >
        std::hypot(p.position()[k].x, p.position()[k].y))
      k = i;
  }
  const Vec3 out = Vec3{p.position()[k].x, p.position()[k].y, 0.0} /
                   std::hypot(p.position()[k].x, p.position()[k].y);
  p.velocity()[k] = out * 200.0;
  const fs::path dir = fresh_dir("lost");
  try {
    run_drum(quick_wet({"granulation.enabled=false"}), bed, options_for(dir));
    ADD_FAILURE() << "the lost particle was not reported";
  } catch (const SimulationError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("particle " + std::to_string(p.id()[k]) + " left the drum"),
              std::string::npos)
        << what;
  }
  const auto diag = read_json(dir / "diagnostic.json");
  EXPECT_EQ(diag["kind"], "lost particle");
  EXPECT_EQ(diag["step"].get<int>(), 1); // detected at once
  fs::remove_all(dir);
}

} // namespace
} // namespace granudrum
