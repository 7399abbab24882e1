// Liquid added during a population run (docs/population.md, "Spraying and dripping"), on the
// cut-down quick population drum (400 particles): a spray onto a dry bed and drops onto a partly
// wet one. The total liquid in timeseries.csv is the initial liquid plus liquid_added_m3 to
// round-off, and liquid_added_m3 is the rate times the spraying time; every particle the spray
// wets was, at the sample it was wetted, under the band and at the top of the bed there; the
// drops land around their point; granules nucleate; a stopped and resumed run writes the same
// files as one that was not.
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/liquid/spray.hpp"
#include "granudrum/sim/drum_run.hpp"

#include "support/bed_cache.hpp"
#include "support/files.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <map>
#include <set>
#include <string>
#include <unistd.h>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

constexpr double rate = 1e-10; // m^3/s: about 10 particles' liquid a millisecond
constexpr double spray_x = 0.1, spray_width = 0.6; // x / R, width / R
constexpr double spray_stop = 0.06;                // rotations

// examples/quick-population.toml cut down to 400 particles, with granules from 3 particles.
std::vector<std::string> base_overrides(double rotations) {
  return {"particles.count=400",
          "granulation.min_granule_size=3",
          fmt::format("run.rotations={}", rotations),
          "run.checkpoint_every_rotations=0.05",
          "run.sample_every_steps=100",
          "output.picture=false",
          "output.vtk=false",
          "run.threads=1"};
}

Config config_with(double rotations, const std::vector<std::string>& extra) {
  std::vector<std::string> o = base_overrides(rotations);
  o.insert(o.end(), extra.begin(), extra.end());
  return parse_config(
      testing::read_text(fs::path(GRANUDRUM_SOURCE_DIR) / "examples/quick-population.toml"),
      "quick-population.toml", o);
}

// A dry bed that only the spray wets; a snapshot at every sample.
Config spray_config(double rotations, bool snapshots) {
  return config_with(
      rotations,
      {"granulation.wet_fraction=0", fmt::format("spray.rate_m3_s={}", rate),
       fmt::format("spray.x_over_radius={}", spray_x),
       fmt::format("spray.width_over_radius={}", spray_width),
       fmt::format("spray.stop_rotations={}", spray_stop),
       snapshots ? "run.snapshot_every_rotations=1e-9" : "run.snapshot_every_rotations=0"});
}

// A fifth of the bed wet from the start, and 4 drops of 3 particles' liquid each.
Config drip_config(double rotations) {
  return config_with(rotations, {"granulation.wet_fraction=0.2", "drip.drops=4",
                                 "drip.drop_volume_m3=2.5e-14", "drip.start_rotations=0.01",
                                 "drip.interval_rotations=0.015", "drip.x_over_radius=-0.2",
                                 "drip.axial_fraction=0.4", "run.snapshot_every_rotations=1e-9"});
}

class SprayDrum : public ::testing::Test {
protected:
  static fs::path scratch() {
    static const fs::path d =
        fs::temp_directory_path() / ("granudrum-spray-" + std::to_string(getpid()));
    return d;
  }
  static void TearDownTestSuite() { fs::remove_all(scratch()); }
  static const Bed& bed() {
    static const Bed b = testing::cached_bed(spray_config(0.08, false));
    return b;
  }
  static RunOptions options(const std::string& name) {
    RunOptions o;
    o.outdir = scratch() / name;
    return o;
  }
};

struct Series {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
  std::size_t col(const std::string& name) const {
    const auto it = std::find(header.begin(), header.end(), name);
    EXPECT_NE(it, header.end()) << name;
    return static_cast<std::size_t>(it - header.begin());
  }
};

Series read_series(const fs::path& file) {
  Series s;
  s.rows = read_csv_numeric(file, &s.header);
  return s;
}

// The snapshots of a run by frame: columns id,x,y,z,radius,vx,vy,vz,speed,wet,label.
std::vector<std::vector<std::vector<double>>> read_frames(const fs::path& dir) {
  std::vector<std::vector<std::vector<double>>> frames;
  for (int k = 0;; ++k) {
    const fs::path f = dir / "snapshots" / fmt::format("frame_{:06d}.csv", k);
    if (!fs::exists(f))
      break;
    frames.push_back(read_csv_numeric(f));
  }
  return frames;
}

// The highest point of any particle of `frame` on the vertical through (x, z) (-inf if none).
double top_at(const std::vector<std::vector<double>>& frame, double x, double z) {
  double top = -std::numeric_limits<double>::infinity();
  for (const auto& p : frame) {
    const double dx = x - p[1], dz = z - p[3], r = p[4];
    if (dx * dx + dz * dz < r * r)
      top = std::max(top, p[2] + std::sqrt(r * r - dx * dx - dz * dz));
  }
  return top;
}

// Whether particle p of `frame` is, on some ray of `region`, the highest particle to within
// `slack` (m): the particles the liquid meets first, by brute force over all particles and with
// room for the 9 digits of the snapshot's positions.
bool on_top_somewhere(const std::vector<std::vector<double>>& frame, const std::vector<double>& p,
                      const FallRegion& region, double slack) {
  const double r = p[4];
  for (std::size_t k = 0; k < region.nz(); ++k) {
    for (std::size_t i = 0; i < region.nx(); ++i) {
      if (!region.contains(i, k))
        continue;
      const double dx = region.ray_x(i) - p[1], dz = region.ray_z(k) - p[3];
      const double d2 = dx * dx + dz * dz;
      if (d2 >= r * r + slack * r)
        continue;
      const double here = p[2] + std::sqrt(std::max(0.0, r * r - d2));
      if (here >= top_at(frame, region.ray_x(i), region.ray_z(k)) - slack)
        return true;
    }
  }
  return false;
}

TEST_F(SprayDrum, SprayedLiquidIsConservedAndWetsTheTopOfTheBandOnly) {
  const Config c = spray_config(0.08, true);
  const RunOptions o = options("spray");
  ASSERT_TRUE(run_drum(c, bed(), o).completed);
  const nlohmann::json summary = read_json(o.outdir / "summary.json");
  const double radius = 0.5 * summary["drum"]["diameter_m"].get<double>();
  const double length = summary["drum"]["length_m"].get<double>();
  const double period = 2.0 * pi / summary["drum"]["omega_rad_s"].get<double>();

  // timeseries.csv: the total liquid is what was added (the bed starts dry), and that is the
  // rate times the time sprayed (the band lies over the bed: nothing is missed).
  const Series s = read_series(o.outdir / "timeseries.csv");
  const std::size_t t_col = s.col("t_s"), total = s.col("liquid_total_m3"),
                    added = s.col("liquid_added_m3");
  const double stop_s = spray_stop * period;
  double worst = 0.0;
  for (const auto& row : s.rows) {
    const double expected = rate * std::min(row[t_col], stop_s);
    EXPECT_NEAR(row[added], expected, 1e-12 * expected + 1e-30) << "t = " << row[t_col];
    worst = std::max(worst, std::abs(row[total] - row[added]));
    EXPECT_NEAR(row[total], row[added], 1e-12 * row[added] + 1e-30) << "t = " << row[t_col];
  }
  const double final_added = s.rows.back()[added];
  EXPECT_NEAR(final_added, rate * stop_s, 1e-12 * rate * stop_s);
  EXPECT_EQ(summary["liquid_added"]["missed_m3"].get<double>(), 0.0);
  EXPECT_EQ(summary["liquid_added"]["spray_m3"].get<double>(), final_added);
  std::cout << "[ spray ] " << s.rows.size() << " samples, " << final_added
            << " m^3 added, largest |total - added| = " << worst << " m^3\n";

  // Every particle wetted between two frames (one at every sample: the spray of a sample comes
  // just before it, at the positions the frame holds) lay under the band and was the first
  // particle met on one of its rays.
  const auto frames = read_frames(o.outdir);
  ASSERT_EQ(frames.size(), s.rows.size());
  double r_min = 1.0;
  for (const auto& p : frames[0])
    r_min = std::min(r_min, p[4]);
  const double x0 = (spray_x - 0.5 * spray_width) * radius,
               x1 = (spray_x + 0.5 * spray_width) * radius;
  const FallRegion band = FallRegion::band(x0, x1, 0.0, length, 0.25 * r_min);
  std::set<double> wet;
  std::size_t wetted = 0, after_stop = 0;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const double n_r = s.rows[f][s.col("N_r")];
    // The sample after the stop adds the spray up to the stop.
    const bool stopped = f > 0 && s.rows[f - 1][s.col("N_r")] >= spray_stop;
    for (const auto& p : frames[f]) {
      if (p[9] == 0.0 || wet.count(p[0]) > 0)
        continue;
      wet.insert(p[0]);
      ++wetted;
      if (stopped)
        ++after_stop;
      EXPECT_GT(p[1] + p[4], x0) << "particle " << p[0] << " wetted left of the band";
      EXPECT_LT(p[1] - p[4], x1) << "particle " << p[0] << " wetted right of the band";
      EXPECT_TRUE(on_top_somewhere(frames[f], p, band, 1e-9 * radius))
          << "particle " << p[0] << " wetted under the top of the bed at N_r = " << n_r;
    }
  }
  EXPECT_EQ(after_stop, 0u) << "wetted after the spray stopped";
  // The check is not empty: the lowest particle under the band is not met first, and not all
  // of them are (the bed is 3 to 4 particles deep here, so the rays through the gaps of the
  // top layer reach many of the particles below it: measured 155 of 228 at the end).
  std::size_t under = 0, on_top = 0;
  const std::vector<double>* lowest = nullptr;
  for (const auto& p : frames.back()) {
    if (p[1] + p[4] > x0 && p[1] - p[4] < x1) {
      ++under;
      on_top += on_top_somewhere(frames.back(), p, band, 1e-9 * radius) ? 1 : 0;
      if (lowest == nullptr || p[2] < (*lowest)[2])
        lowest = &p;
    }
  }
  std::cout << "[ spray ] at the end " << on_top << " of the " << under
            << " particles under the band are met first by a ray\n";
  EXPECT_LT(on_top, under);
  ASSERT_NE(lowest, nullptr);
  EXPECT_FALSE(on_top_somewhere(frames.back(), *lowest, band, 1e-9 * radius));
  EXPECT_GT(wetted, 20u);

  // The wetted particles bridge and granules nucleate.
  const auto events = read_csv_numeric(o.outdir / "events.csv");
  std::map<int, std::size_t> kinds;
  for (const auto& e : events)
    ++kinds[static_cast<int>(e[4])];
  std::cout << "[ spray ] " << wetted << " particles wetted; events by kind:";
  for (int k = 0; k < 6; ++k)
    std::cout << " " << kinds[k];
  std::cout << "\n";
  EXPECT_GT(kinds[0], 0u) << "nucleation";
}

TEST_F(SprayDrum, ADropletSprayLandsWholeDropletsOnFewParticles) {
  // Droplets of 2e-15 m^3 (16 um across, under a quarter of a particle's liquid): about two a
  // sample land at random in the band.
  const double v_d = 2e-15;
  Config c = spray_config(0.08, false);
  c = parse_config(to_toml(c), "spray.toml",
                   std::vector<std::string>{fmt::format("spray.droplet_volume_m3={}", v_d)});
  const RunOptions o = options("droplets");
  ASSERT_TRUE(run_drum(c, bed(), o).completed);
  const nlohmann::json summary = read_json(o.outdir / "summary.json");
  const double period = 2.0 * pi / summary["drum"]["omega_rad_s"].get<double>();
  const Series s = read_series(o.outdir / "timeseries.csv");
  const std::size_t t_col = s.col("t_s"), total = s.col("liquid_total_m3"),
                    added = s.col("liquid_added_m3");
  for (const auto& row : s.rows) {
    // Whole droplets: what was sprayed, less what is short of one more droplet.
    const double sprayed = rate * std::min(row[t_col], spray_stop * period);
    EXPECT_LE(row[added], sprayed * (1.0 + 1e-12)) << "t = " << row[t_col];
    // (Equal when the sprayed liquid is a whole number of droplets short by round-off.)
    EXPECT_GE(row[added], sprayed - v_d * (1.0 + 1e-9)) << "t = " << row[t_col];
    EXPECT_NEAR(row[added] / v_d, std::round(row[added] / v_d), 1e-9);
    EXPECT_NEAR(row[total], row[added], 1e-12 * row[added] + 1e-30) << "t = " << row[t_col];
  }
  const auto droplets = summary["liquid_added"]["droplets"].get<std::uint64_t>();
  EXPECT_NEAR(static_cast<double>(droplets) * v_d, s.rows.back()[added], 1e-9 * v_d);
  EXPECT_LT(summary["liquid_added"]["spray_pending_m3"].get<double>(), v_d);
  EXPECT_EQ(summary["liquid_added"]["missed_m3"].get<double>(), 0.0);
  // Each droplet wets the one or few particles under it: far fewer than the film's 197.
  std::size_t wet = 0;
  for (const auto& p : read_csv_numeric(o.outdir / "snapshots/frame_000001.csv"))
    wet += p[9] != 0.0 ? 1 : 0;
  std::cout << "[ droplets ] " << droplets << " droplets wetted " << wet << " particles\n";
  EXPECT_GT(wet, 0u);
  EXPECT_LE(wet, 2 * droplets);
}

TEST_F(SprayDrum, DropsLandAroundTheirPointAndTheirLiquidIsConserved) {
  const Config c = drip_config(0.08);
  const RunOptions o = options("drip");
  ASSERT_TRUE(run_drum(c, bed(), o).completed);
  const nlohmann::json summary = read_json(o.outdir / "summary.json");
  const double radius = 0.5 * summary["drum"]["diameter_m"].get<double>();
  const double length = summary["drum"]["length_m"].get<double>();
  const Series s = read_series(o.outdir / "timeseries.csv");
  const std::size_t total = s.col("liquid_total_m3"), added = s.col("liquid_added_m3");
  const double initial = s.rows.front()[total];
  EXPECT_EQ(s.rows.front()[added], 0.0);
  for (const auto& row : s.rows)
    EXPECT_NEAR(row[total], initial + row[added], 1e-12 * (initial + row[added]));
  // Drops at N_r = 0.01, 0.025, 0.04, 0.055: all four fall within the 0.08 rotations.
  EXPECT_EQ(summary["liquid_added"]["drops"].get<int>(), 4);
  EXPECT_NEAR(summary["liquid_added"]["drops_m3"].get<double>(), 4 * 2.5e-14, 1e-12 * 1e-13);
  EXPECT_NEAR(s.rows.back()[added], 4 * 2.5e-14, 1e-12 * 1e-13);
  // The added column steps by one drop at four samples.
  std::size_t steps = 0;
  for (std::size_t k = 1; k < s.rows.size(); ++k) {
    const double jump = s.rows[k][added] - s.rows[k - 1][added];
    if (jump != 0.0) {
      ++steps;
      EXPECT_NEAR(jump, 2.5e-14, 1e-12 * 2.5e-14);
    }
  }
  EXPECT_EQ(steps, 4u);
  // The particles a drop wets lie within the drop's radius of its landing point, across the
  // drum and along its axis (the drop's diameter is 36 um, particles 40 to 80 um).
  const auto frames = read_frames(o.outdir);
  ASSERT_EQ(frames.size(), s.rows.size());
  const double drop_radius = 0.5 * std::cbrt(6.0 * 2.5e-14 / pi);
  const double x = -0.2 * radius, z = 0.4 * length;
  std::set<double> wet;
  for (const auto& p : frames[0]) {
    if (p[9] != 0.0)
      wet.insert(p[0]);
  }
  EXPECT_EQ(wet.size(), 80u); // 0.2 of 400
  std::size_t wetted = 0;
  for (std::size_t f = 1; f < frames.size(); ++f) {
    for (const auto& p : frames[f]) {
      if (p[9] == 0.0 || wet.count(p[0]) > 0)
        continue;
      wet.insert(p[0]);
      ++wetted;
      EXPECT_LT(std::hypot(p[1] - x, p[3] - z), drop_radius + p[4]) << "particle " << p[0];
    }
  }
  std::cout << "[ drip ] " << wetted << " dry particles wetted by 4 drops\n";
  EXPECT_LE(wetted, 4u * 4u);
}

TEST_F(SprayDrum, StoppedAndResumedRunWritesTheSameFiles) {
  // A droplet spray and drops: every part of the added liquid's state crosses the stop.
  const Config c = parse_config(
      to_toml(spray_config(0.08, false)), "spray.toml",
      std::vector<std::string>{"spray.droplet_volume_m3=3e-15", "drip.drops=3",
                               "drip.start_rotations=0.01", "drip.interval_rotations=0.02"});
  const RunOptions whole = options("whole");
  ASSERT_TRUE(run_drum(c, bed(), whole).completed);
  RunOptions parts = options("parts");
  parts.stop_at_rotations = 0.04;
  ASSERT_FALSE(run_drum(c, bed(), parts).completed);
  RunOptions resume = options("parts");
  ASSERT_TRUE(resume_drum(resume).completed);
  for (const char* name :
       {"granules.csv", "events.csv", "granule_psd.csv", "timeseries.csv", "population.json"}) {
    EXPECT_EQ(testing::read_text(resume.outdir / name), testing::read_text(whole.outdir / name))
        << name;
  }
  const nlohmann::json added = read_json(whole.outdir / "summary.json")["liquid_added"];
  EXPECT_EQ(read_json(resume.outdir / "summary.json")["liquid_added"], added);
  EXPECT_GT(added["droplets"].get<int>(), 0);
  EXPECT_EQ(added["drops"].get<int>(), 3);
}

} // namespace
} // namespace granudrum
