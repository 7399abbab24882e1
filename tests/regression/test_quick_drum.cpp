// End-to-end regression of the dry drum on a small version of examples/quick-drum.toml
// (300 particles): make_bed settles a bed that lies inside the faceted drum (explicit prism
// geometry, not only check_particles_inside) and whose drum size follows the fill-level formula,
// the bed round-trips through its file, run_drum writes every output with the documented
// columns, sampling and closed-form time axis (omega from the Froude number), no particle leaves
// the drum in two rotations, an existing output folder is refused, and the granudrum program
// itself answers --version, --help, an unknown key and a tiny fill + run.
#include "granudrum/analysis/bed_measures.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/core/source_id.hpp"
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sim/drum_setup.hpp"
#include "granudrum/walls/drum_mesh.hpp"

#include "support/bed_cache.hpp"
#include "support/files.hpp"
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <memory>
#include <regex>
#include <set>
#include <span>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

const fs::path example = fs::path(GRANUDRUM_SOURCE_DIR) / "examples" / "quick-drum.toml";
const fs::path program = fs::path(GRANUDRUM_BINARY_DIR) / "apps" / "granudrum";
const fs::path tools = fs::path(GRANUDRUM_SOURCE_DIR) / "tools";

using testing::read_text;

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << text;
}

// A fresh folder of its own, removed at the end.
class TempDir {
public:
  explicit TempDir(const std::string& tag) {
    path_ = fs::temp_directory_path() / fmt::format("granudrum-quick-drum-{}-{}", tag, ::getpid());
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

private:
  fs::path path_;
};

// The quick example made small and fast: 300 particles, 0.3 rotations, a sample every 500 steps,
// one thread (a bed this small gains nothing from more, and OpenMP barriers on a busy machine can
// make it many times slower).
Config quick_config(std::vector<std::string> extra = {}) {
  std::vector<std::string> overrides = {"particles.count=300", "run.rotations=0.3",
                                        "run.sample_every_steps=500",
                                        "run.snapshot_every_rotations=0.1", "run.threads=1"};
  overrides.insert(overrides.end(), extra.begin(), extra.end());
  return parse_config(read_text(example), example.string(), overrides);
}

// Exit status of a shell command.
int shell(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string quoted(const fs::path& p) {
  return "'" + p.string() + "'";
}

// Kinetic energy per particle, translation and rotation (I = 2/5 m r^2, docs/study.md §1).
double kinetic_energy_per_particle(const ParticleStore& p) {
  double e = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double inertia = 0.4 * p.mass()[i] * p.radius()[i] * p.radius()[i];
    e +=
        0.5 * p.mass()[i] * norm2(p.velocity()[i]) + 0.5 * inertia * norm2(p.angular_velocity()[i]);
  }
  return e / static_cast<double>(p.size());
}

// Explicit containment in the faceted drum turned by `angle`: the side facet k lies in the plane
// at distance R cos(pi/n) from the axis with inward normal -(cos t_k, sin t_k, 0),
// t_k = angle + 2 pi (k + 1/2)/n (make_drum_mesh: facet k spans 2 pi k/n .. 2 pi (k+1)/n), and
// the caps are z = 0 and z = L. A sphere is inside when its centre is at least r - tol from every
// plane. Returns the number of particles that are not, and reports the first one.
std::size_t count_outside(std::span<const Vec3> x, std::span<const double> r,
                          const DrumGeometry& drum, double angle, double tol_fraction) {
  const double R = 0.5 * drum.diameter_m;
  const double R_in = R * std::cos(pi / drum.n_facets);
  std::size_t outside = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double tol = tol_fraction * r[i];
    bool inside = std::isfinite(x[i].x) && std::isfinite(x[i].y) && std::isfinite(x[i].z);
    inside = inside && x[i].z >= r[i] - tol && x[i].z <= drum.length_m - r[i] + tol;
    for (int k = 0; k < drum.n_facets && inside; ++k) {
      const double t = angle + 2.0 * pi * (k + 0.5) / drum.n_facets;
      inside = R_in - (x[i].x * std::cos(t) + x[i].y * std::sin(t)) >= r[i] - tol;
    }
    if (!inside) {
      if (outside == 0) {
        ADD_FAILURE() << "particle at index " << i << " outside the drum: (" << x[i].x << ", "
                      << x[i].y << ", " << x[i].z << "), r = " << r[i];
      }
      ++outside;
    }
  }
  return outside;
}

DrumGeometry geometry_of(const Bed& bed, const Config& config) {
  DrumGeometry d;
  d.diameter_m = bed.drum_diameter_m;
  d.length_m = bed.drum_length_m;
  d.n_facets = bed.drum_n_facets;
  d.omega_rad_s = std::sqrt(2.0 * config.drum.gravity_m_s2 * config.drum.froude /
                            d.diameter_m); // Fr = w^2 d/(2g)
  return d;
}

class QuickDrum : public ::testing::Test {
protected:
  static void SetUpTestSuite() {
    config_ = std::make_unique<Config>(quick_config());
    bed_ = std::make_unique<Bed>(testing::cached_bed(*config_));
  }
  static void TearDownTestSuite() {
    bed_.reset();
    config_.reset();
  }
  static const Config& config() { return *config_; }
  static const Bed& bed() { return *bed_; }

private:
  static inline std::unique_ptr<Config> config_;
  static inline std::unique_ptr<Bed> bed_;
};

TEST_F(QuickDrum, MakeBedGivesSettledBedInsideTheDrumThatRoundTrips) {
  // make_bed itself here; the other tests of the suite share the cached copy, which must be
  // this bed exactly.
  const Bed made = make_bed(config());
  EXPECT_EQ(format_bed(made), format_bed(bed()));
  const Bed& b = made;
  const ParticleStore& p = b.particles;
  ASSERT_EQ(p.size(), 300u);
  // The drum as configured: 48 facets, L = d_c, sized from s_f = 0.56 at the packing guess 0.6:
  // solid volume V = R^2 a(s_f) L phi with L = 2R -> d_c = 2 cbrt(V / (2 a phi)).
  EXPECT_EQ(b.drum_n_facets, 48);
  EXPECT_EQ(b.drum_length_m, b.drum_diameter_m);
  double volume = 0.0;
  for (const double r : p.radius())
    volume += 4.0 / 3.0 * pi * r * r * r;
  const double s = 0.56;
  const double a =
      std::acos(1.0 - s) - (1.0 - s) * std::sqrt(s * (2.0 - s)); // segment area over R^2
  EXPECT_NEAR(b.drum_diameter_m, 2.0 * std::cbrt(volume / (2.0 * a * 0.6)),
              1e-12 * b.drum_diameter_m);
  // Sizes within [d_min, d_max] = [40, 80] um, masses rho 4/3 pi r^3, ids 0..299 unique.
  std::set<ParticleId> ids;
  for (std::size_t i = 0; i < p.size(); ++i) {
    EXPECT_GE(p.radius()[i], 20e-6 * (1.0 - 1e-12));
    EXPECT_LE(p.radius()[i], 40e-6 * (1.0 + 1e-12));
    EXPECT_NEAR(p.mass()[i], 3500.0 * 4.0 / 3.0 * pi * std::pow(p.radius()[i], 3),
                1e-12 * p.mass()[i]);
    ids.insert(p.id()[i]);
  }
  EXPECT_EQ(ids.size(), 300u);
  EXPECT_EQ(*ids.rbegin(), 299u);
  // Settled: mean kinetic energy per particle below fill.ke_per_particle_J = 1e-16 J.
  EXPECT_EQ(config().fill.ke_per_particle_J, 1e-16);
  EXPECT_LT(kinetic_energy_per_particle(p), config().fill.ke_per_particle_J);
  // Inside: the library's check and the explicit prism test (overlap with a wall < 2 % of r).
  const DrumGeometry drum = geometry_of(b, config());
  EXPECT_NO_THROW(check_particles_inside(p, drum));
  EXPECT_EQ(count_outside(p.position(), p.radius(), drum, 0.0, 0.02), 0u);
  // At rest under gravity -y: the bed lies in the lower half (its solid centroid below the axis).
  double yc = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i)
    yc += p.position()[i].y * p.mass()[i];
  EXPECT_LT(yc / p.total_mass(), -0.2 * 0.5 * b.drum_diameter_m);
  // No pair overlaps by more than 1 % of the smaller radius (k_n = 100 N/m against microgram
  // weights).
  for (std::size_t i = 0; i < p.size(); ++i) {
    for (std::size_t j = i + 1; j < p.size(); ++j) {
      const double gap = norm(p.position()[i] - p.position()[j]) - p.radius()[i] - p.radius()[j];
      ASSERT_GT(gap, -0.01 * std::min(p.radius()[i], p.radius()[j])) << i << ", " << j;
    }
  }
  // The reported fill level is 2h/d_c of the bed's measured height.
  const double h = bed_height(p.position(), p.radius(), 0.5 * b.drum_diameter_m);
  EXPECT_NEAR(b.fill_level, 2.0 * h / b.drum_diameter_m, 1e-12);
  EXPECT_GT(b.fill_level, 0.3);
  EXPECT_LT(b.fill_level, 1.0);
  EXPECT_EQ(b.seed, 7u);
  EXPECT_EQ(b.density_kg_m3, 3500.0);

  // The bed round-trips through its file bit for bit (one fill per test process, so here).
  TempDir dir("bed");
  const fs::path path = dir.path() / "bed.txt";
  write_bed(path, bed());
  const Bed back = read_bed(path);
  EXPECT_EQ(back.drum_diameter_m, bed().drum_diameter_m);
  EXPECT_EQ(back.drum_length_m, bed().drum_length_m);
  EXPECT_EQ(back.drum_n_facets, bed().drum_n_facets);
  EXPECT_EQ(back.fill_level, bed().fill_level);
  EXPECT_EQ(back.packing_fraction, bed().packing_fraction);
  EXPECT_EQ(back.seed, bed().seed);
  ASSERT_EQ(back.particles.size(), bed().particles.size());
  for (std::size_t i = 0; i < back.particles.size(); ++i) {
    EXPECT_EQ(back.particles.id()[i], bed().particles.id()[i]);
    EXPECT_EQ(back.particles.radius()[i], bed().particles.radius()[i]);
    EXPECT_EQ(back.particles.mass()[i], bed().particles.mass()[i]);
    EXPECT_EQ(back.particles.position()[i], bed().particles.position()[i]);
    EXPECT_EQ(back.particles.velocity()[i], bed().particles.velocity()[i]);
    EXPECT_EQ(back.particles.angular_velocity()[i], bed().particles.angular_velocity()[i]);
  }
}

TEST(QuickDrumChecks, CheckParticlesInsideRefusesParticlesOutside) {
  DrumGeometry drum;
  drum.diameter_m = 1e-3;
  drum.length_m = 2e-3;
  drum.n_facets = 48;
  ParticleStore p;
  p.add({0.0, -0.4e-3, 1e-3}, 20e-6, 3500.0);
  p.add({0.0, 0.0, 1e-3}, 20e-6, 3500.0);
  EXPECT_NO_THROW(check_particles_inside(p, drum));
  const auto message = [&]() -> std::string {
    try {
      check_particles_inside(p, drum);
    } catch (const SimulationError& e) {
      return e.what();
    }
    return "no error";
  };
  p.position()[1] = {0.5e-3 + 41e-6, 0.0, 1e-3}; // beyond R + r
  EXPECT_NE(message().find("particle 1 left the drum"), std::string::npos) << message();
  p.position()[1] = {0.0, 0.0, 2e-3 + 41e-6}; // beyond the far cap
  EXPECT_NE(message().find("particle 1 left the drum"), std::string::npos) << message();
  p.position()[1] = {0.0, 0.0, -41e-6}; // beyond the near cap
  EXPECT_NE(message().find("particle 1 left the drum"), std::string::npos) << message();
  p.position()[1] = {std::nan(""), 0.0, 1e-3};
  EXPECT_NE(message().find("particle 1 left the drum"), std::string::npos) << message();
}

TEST_F(QuickDrum, RunDrumWritesEveryOutput) {
  TempDir dir("run");
  const fs::path out = dir.path() / "out";
  RunOptions options;
  options.outdir = out;
  options.tools_dir = tools;
  std::string log;
  options.log = [&](const std::string& s) { log += s + "\n"; };
  const RunResult result = run_drum(config(), bed(), options);

  // The time axis in closed form: omega = sqrt(2 g Fr / d_c), steps = round(N_r 2 pi / (omega dt)).
  const DrumGeometry drum = geometry_of(bed(), config());
  const double dt = 4e-7, omega = drum.omega_rad_s;
  const auto total_steps = static_cast<std::uint64_t>(std::llround(0.3 * 2.0 * pi / omega / dt));
  EXPECT_EQ(result.steps, total_steps);
  EXPECT_NEAR(result.simulated_rotations, 0.3, 0.5 * omega * dt / (2.0 * pi) + 1e-9);

  // timeseries.csv: the columns, a row at step 0, every 500 steps and at the end; t = step dt,
  // N_r = omega t / (2 pi), monotone up to run.rotations.
  std::vector<std::string> header;
  const auto rows = read_csv_numeric(out / "timeseries.csv", &header);
  // The dry-drum columns come first (later columns, e.g. of the liquid model, may follow).
  const std::vector<std::string> columns = {
      "step",           "t_s",      "N_r",      "kinetic_energy_J",
      "mean_speed_m_s", "beta_deg", "contacts", "wall_contacts"};
  ASSERT_GE(header.size(), columns.size());
  EXPECT_EQ(std::vector<std::string>(header.begin(), header.begin() + 8), columns);
  ASSERT_EQ(rows.size(), 1 + (total_steps + 499) / 500);
  double late_beta = 0.0;
  int late = 0;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const auto& row = rows[k];
    ASSERT_EQ(row.size(), header.size());
    const double step =
        k + 1 < rows.size() ? 500.0 * static_cast<double>(k) : static_cast<double>(total_steps);
    EXPECT_EQ(row[0], step) << "row " << k;
    EXPECT_NEAR(row[1], step * dt, 1e-9 * step * dt + 1e-15) << "row " << k;
    EXPECT_NEAR(row[2], omega * row[1] / (2.0 * pi), 1e-12) << "row " << k;
    if (k > 0) {
      EXPECT_GT(row[2], rows[k - 1][2]) << "N_r not increasing at row " << k;
    }
    EXPECT_GE(row[3], 0.0);
    EXPECT_GE(row[4], 0.0);
    EXPECT_GT(row[7], 0.0) << "the bed always touches the drum";
    if (row[2] > 0.15) {
      late_beta += row[5];
      ++late;
    }
  }
  EXPECT_EQ(rows.front()[2], 0.0);
  EXPECT_NEAR(rows.back()[2], 0.3, 0.5 * omega * dt / (2.0 * pi) + 1e-9);
  // The drum turns counter-clockwise about +z, so the free surface rises toward +x: beta > 0.
  ASSERT_GT(late, 0);
  EXPECT_GT(late_beta / late, 5.0);

  // summary.json
  const nlohmann::json summary = read_json(out / "summary.json");
  for (const char* key :
       {"version", "config", "drum", "steps", "wall_time_s", "ns_per_particle_step", "stability"}) {
    EXPECT_TRUE(summary.contains(key)) << key;
  }
  EXPECT_EQ(summary["version"].get<std::string>(), GRANUDRUM_VERSION);
  // The commit of the build: a git hash (at least 12 hex digits, maybe "-dirty") or "unknown".
  const std::string commit = summary.value("commit", std::string());
  EXPECT_EQ(commit, source_id());
  const std::string hash =
      commit.ends_with("-dirty") ? commit.substr(0, commit.size() - 6) : commit;
  EXPECT_TRUE(
      commit == "unknown" ||
      (hash.size() >= 12 && hash.find_first_not_of("0123456789abcdef") == std::string::npos))
      << commit;
  EXPECT_EQ(summary["steps"].get<std::uint64_t>(), total_steps);
  EXPECT_EQ(summary["config"]["particles"]["count"].get<std::size_t>(), 300u);
  EXPECT_EQ(summary["config"]["run"]["rotations"].get<double>(), 0.3);
  EXPECT_NEAR(summary["drum"]["omega_rad_s"].get<double>(), omega, 1e-12 * omega);
  EXPECT_EQ(summary["drum"]["diameter_m"].get<double>(), bed().drum_diameter_m);
  EXPECT_EQ(summary["drum"]["n_facets"].get<int>(), 48);
  EXPECT_NEAR(summary["drum"]["angle_rad"].get<double>(),
              std::remainder(omega * static_cast<double>(total_steps) * dt, 2.0 * pi), 1e-6);
  const double wall_s = summary["wall_time_s"].get<double>();
  EXPECT_GT(wall_s, 0.0);
  EXPECT_NEAR(summary["ns_per_particle_step"].get<double>(),
              wall_s * 1e9 / (static_cast<double>(total_steps) * 300.0),
              1e-9 * summary["ns_per_particle_step"].get<double>());
  // Stability figures: omega dt = sqrt(k_n / m_eff) dt with m_eff = m_min/2 for two of the lightest
  // particles and m_eff = m_min against a wall (k_n = 100 N/m, dt = 4e-7 s).
  const double m_min =
      *std::min_element(bed().particles.mass().begin(), bed().particles.mass().end());
  EXPECT_EQ(summary["stability"]["dt_s"].get<double>(), dt);
  int springs = 0;
  for (const auto& e : summary["stability"]["entries"]) {
    const std::string name = e["name"].get<std::string>();
    if (name.find("normal spring") == std::string::npos)
      continue;
    const bool wall = name.find("particle-wall") != std::string::npos;
    const double expected = std::sqrt(100.0 / (wall ? m_min : 0.5 * m_min)) * dt;
    EXPECT_NEAR(e["value"].get<double>(), expected, 1e-9 * expected) << name;
    ++springs;
  }
  EXPECT_EQ(springs, 2);
  // The resolved configuration reads back to the same configuration.
  EXPECT_EQ(parse_config(read_text(out / "config.toml"), "config.toml"), config());

  // Snapshots: a frame at the start, about every 0.1 rotation and at the end, CSV and VTU, all
  // listed in particles.pvd; every frame has the 300 particles inside the drum.
  std::vector<fs::path> csv_frames, vtu_frames;
  for (const auto& entry : fs::directory_iterator(out / "snapshots")) {
    const std::string name = entry.path().filename().string();
    if (name.starts_with("frame_") && name.ends_with(".csv"))
      csv_frames.push_back(entry.path());
    if (name.starts_with("frame_") && name.ends_with(".vtu"))
      vtu_frames.push_back(entry.path());
  }
  std::sort(csv_frames.begin(), csv_frames.end());
  EXPECT_GE(csv_frames.size(), 4u);
  EXPECT_LE(csv_frames.size(), 5u);
  EXPECT_EQ(vtu_frames.size(), csv_frames.size());
  const std::string pvd = read_text(out / "particles.pvd");
  for (const auto& vtu : vtu_frames) {
    EXPECT_NE(pvd.find("snapshots/" + vtu.filename().string()), std::string::npos) << vtu;
    EXPECT_NE(read_text(vtu).find("NumberOfPoints=\"300\""), std::string::npos) << vtu;
  }
  EXPECT_TRUE(fs::exists(out / "drum.pvd"));
  for (const auto& csv : csv_frames) {
    std::vector<std::string> cols;
    const auto frame = read_csv_numeric(csv, &cols);
    ASSERT_EQ(frame.size(), 300u) << csv;
    ASSERT_EQ(cols[1], "x");
    ASSERT_EQ(cols[4], "radius");
    std::vector<Vec3> x;
    std::vector<double> r;
    for (const auto& row : frame) {
      x.push_back({row[1], row[2], row[3]});
      r.push_back(row[4]);
    }
    // The facets turn with the drum; the frame's angle is unknown here, so test against the
    // circumscribed cylinder (radius R, sphere wholly inside up to 2 % of r) and the caps.
    for (std::size_t i = 0; i < x.size(); ++i) {
      EXPECT_LE(std::hypot(x[i].x, x[i].y) + r[i], 0.5 * drum.diameter_m + 0.02 * r[i])
          << csv << " row " << i;
      EXPECT_GE(x[i].z - r[i], -0.02 * r[i]) << csv << " row " << i;
      EXPECT_LE(x[i].z + r[i], drum.length_m + 0.02 * r[i]) << csv << " row " << i;
    }
  }
  // The last frame is the final state: its time is the last entry of particles.pvd.
  const std::regex last_time(R"re(timestep="([^"]+)"[^\n]*frame_[0-9]+\.vtu"/>\s*</Collection>)re");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(pvd, m, last_time)) << pvd;
  EXPECT_NEAR(std::stod(m[1].str()), rows.back()[1], 1e-9);

  // The picture (tools/plot_drum.py needs matplotlib).
  const bool matplotlib =
      shell("/usr/bin/python3 -c 'import matplotlib, numpy' > /dev/null 2>&1") == 0 ||
      shell("python3 -c 'import matplotlib, numpy' > /dev/null 2>&1") == 0;
  if (matplotlib) {
    EXPECT_TRUE(result.picture_written) << read_text(out / "plot.log");
    ASSERT_TRUE(fs::exists(out / "cross_section.png"));
    EXPECT_GT(fs::file_size(out / "cross_section.png"), 1000u);
    EXPECT_EQ(read_text(out / "cross_section.png").substr(0, 8),
              std::string("\x89PNG\r\n\x1a\n", 8));
  } else {
    std::cout << "note: matplotlib is not installed; the picture is not checked\n";
  }
  // The start-up report names the stability figures and the step count.
  EXPECT_NE(log.find("omega dt"), std::string::npos) << log;
  EXPECT_NE(log.find(fmt::format("{} steps", total_steps)), std::string::npos) << log;

  // Again into the same folder: refused without force, naming the folder, outputs untouched.
  const auto size_before = fs::file_size(out / "timeseries.csv");
  try {
    run_drum(config(), bed(), options);
    ADD_FAILURE() << "a second run into the same folder was not refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(out.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("already exists"), std::string::npos) << e.what();
  }
  EXPECT_EQ(fs::file_size(out / "timeseries.csv"), size_before);
  // With force the folder is replaced by the new (shorter) run.
  RunOptions forced = options;
  forced.force = true;
  forced.tools_dir.clear();
  const Config short_config = quick_config({"run.rotations=0.01"});
  const RunResult again = run_drum(short_config, bed(), forced);
  EXPECT_EQ(again.steps, static_cast<std::uint64_t>(std::llround(0.01 * 2.0 * pi / omega / dt)));
  EXPECT_EQ(read_csv_numeric(out / "timeseries.csv").size(), 1 + (again.steps + 499) / 500);
  EXPECT_FALSE(fs::exists(out / "cross_section.png"));
}

TEST_F(QuickDrum, NoParticleLeavesTheDrumInTwoRotations) {
  // The bed in the turning drum for two rotations, checked at every sample (500 steps) against
  // the facets at their current angle, the end caps, and check_particles_inside.
  const DrumGeometry drum = geometry_of(bed(), config());
  const SimulationParameters params = simulation_parameters(config(), bed().particles);
  ASSERT_EQ(params.dt, 4e-7);
  Simulation sim(bed().particles, params);
  sim.add_wall(make_drum_wall(drum));
  const auto total =
      static_cast<std::uint64_t>(std::llround(2.0 * 2.0 * pi / drum.omega_rad_s / params.dt));
  std::size_t samples = 0, outside = 0;
  double max_speed = 0.0;
  while (sim.step_count() < total) {
    sim.run(std::min<std::uint64_t>(500, total - sim.step_count()));
    ++samples;
    const double angle = sim.walls()[0].motion.angle();
    EXPECT_NEAR(angle, std::remainder(drum.omega_rad_s * sim.time(), 2.0 * pi), 1e-9);
    ASSERT_NO_THROW(check_particles_inside(sim.particles(), drum))
        << "at step " << sim.step_count();
    outside +=
        count_outside(sim.particles().position(), sim.particles().radius(), drum, angle, 0.02);
    ASSERT_EQ(outside, 0u) << "at step " << sim.step_count();
    for (const Vec3& v : sim.particles().velocity())
      max_speed = std::max(max_speed, norm(v));
  }
  EXPECT_EQ(samples, (total + 499) / 500);
  EXPECT_NEAR(rotations(drum.omega_rad_s, sim.time()), 2.0, 1e-3);
  // The bed was carried by the drum (speeds of order omega R) without blowing up: no particle
  // faster than free fall across the drum plus the wall speed, sqrt(2 g d_c) + omega R.
  const double R = 0.5 * drum.diameter_m;
  EXPECT_GT(max_speed, 0.3 * drum.omega_rad_s * R);
  EXPECT_LT(max_speed, std::sqrt(2.0 * 9.81 * drum.diameter_m) + drum.omega_rad_s * R);
}

// The program itself.
class QuickDrumProgram : public ::testing::Test {
protected:
  QuickDrumProgram() : dir_("program") {}
  const fs::path& dir() const { return dir_.path(); }
  // Runs granudrum with the arguments, stdout and stderr to files; returns the exit status.
  int run(const std::string& args) {
    return shell(fmt::format("{} {} > {} 2> {}", quoted(program), args,
                             quoted(dir() / "stdout.txt"), quoted(dir() / "stderr.txt")));
  }
  std::string out() const { return read_text(dir() / "stdout.txt"); }
  std::string err() const { return read_text(dir() / "stderr.txt"); }

private:
  TempDir dir_;
};

TEST_F(QuickDrumProgram, Version) {
  ASSERT_TRUE(fs::exists(program)) << program;
  EXPECT_EQ(run("--version"), 0) << err();
  EXPECT_NE(out().find(std::string("granudrum ") + GRANUDRUM_VERSION), std::string::npos) << out();
  // The test is built with the program, from the same tree: the same commit.
  EXPECT_NE(out().find(std::string("(commit ") + source_id() + ")"), std::string::npos) << out();
}

TEST_F(QuickDrumProgram, Help) {
  EXPECT_EQ(run("--help"), 0) << err();
  const std::string text = out();
  for (const char* part : {"fill", "run", "--set", "--version", "quick-drum.toml"}) {
    EXPECT_NE(text.find(part), std::string::npos) << part << " missing from:\n" << text;
  }
  EXPECT_EQ(run("fill --help"), 0);
  EXPECT_NE(out().find("--output"), std::string::npos) << out();
  // No subcommand is an error.
  EXPECT_NE(run(""), 0);
}

TEST_F(QuickDrumProgram, UnknownKeyIsRefused) {
  const fs::path cfg = dir() / "bad.toml";
  write_text(cfg, "[particles]\ncount = 10\nbogus_speed = 3\n");
  const fs::path bed_path = dir() / "bed.txt";
  const int status = run(fmt::format("fill {} -o {}", quoted(cfg), quoted(bed_path)));
  EXPECT_NE(status, 0);
  EXPECT_NE(err().find("particles.bogus_speed"), std::string::npos) << err();
  EXPECT_NE(err().find("bad.toml"), std::string::npos) << err();
  EXPECT_FALSE(fs::exists(bed_path));
  // An unknown key given with --set is refused the same way.
  EXPECT_NE(
      run(fmt::format("fill {} -o {} --set drum.no_such_key=1", quoted(example), quoted(bed_path))),
      0);
  EXPECT_NE(err().find("drum.no_such_key"), std::string::npos) << err();
  EXPECT_FALSE(fs::exists(bed_path));
}

TEST_F(QuickDrumProgram, FillThenRunTinyDrum) {
  const fs::path bed_path = dir() / "bed.txt";
  const fs::path out = dir() / "out";
  const std::string sets = "--set particles.count=100 --set run.rotations=0.05 --set "
                           "output.picture=false --set output.vtk=false --set run.threads=1";
  ASSERT_EQ(run(fmt::format("fill {} -o {} {}", quoted(example), quoted(bed_path), sets)), 0)
      << err();
  const Bed bed = read_bed(bed_path);
  EXPECT_EQ(bed.particles.size(), 100u);
  // The same bed again without --force is refused.
  EXPECT_NE(run(fmt::format("fill {} -o {} {}", quoted(example), quoted(bed_path), sets)), 0);
  EXPECT_NE(err().find("already exists"), std::string::npos) << err();

  ASSERT_EQ(run(fmt::format("run {} --bed {} -o {} {}", quoted(example), quoted(bed_path),
                            quoted(out), sets)),
            0)
      << err();
  const auto rows = read_csv_numeric(out / "timeseries.csv");
  ASSERT_GE(rows.size(), 2u);
  const double omega = std::sqrt(2.0 * 9.81 * 0.5 / bed.drum_diameter_m);
  EXPECT_NEAR(rows.back()[2], 0.05, 0.5 * omega * 4e-7 / (2.0 * pi) + 1e-9);
  EXPECT_TRUE(fs::exists(out / "summary.json"));
  EXPECT_FALSE(fs::exists(out / "particles.pvd")); // output.vtk = false
  EXPECT_NE(err().find("done:"), std::string::npos) << err();
  // Into the same folder again: refused, naming it.
  EXPECT_NE(run(fmt::format("run {} --bed {} -o {} {}", quoted(example), quoted(bed_path),
                            quoted(out), sets)),
            0);
  EXPECT_NE(err().find(out.string()), std::string::npos) << err();
  // In stages: --stop-at-rotations stops with a checkpoint (exit status 3), --resume goes on.
  const fs::path staged = dir() / "staged";
  EXPECT_EQ(run(fmt::format("run {} --bed {} -o {} {} --stop-at-rotations 0.02", quoted(example),
                            quoted(bed_path), quoted(staged), sets)),
            3)
      << err();
  EXPECT_NE(err().find("stopped at --stop-at-rotations"), std::string::npos) << err();
  EXPECT_LT(read_csv_numeric(staged / "timeseries.csv").back()[2], 0.05);
  EXPECT_EQ(run(fmt::format("run --resume {} --stop-at-rotations 0", quoted(staged))), 1);
  EXPECT_NE(err().find("give N_r > 0"), std::string::npos) << err();
  EXPECT_EQ(run(fmt::format("run --resume {} --stop-at-rotations 0.01", quoted(staged))), 1);
  EXPECT_NE(err().find("not short of --stop-at-rotations 0.01"), std::string::npos) << err();
  ASSERT_EQ(run(fmt::format("run --resume {}", quoted(staged))), 0) << err();
  EXPECT_EQ(read_text(staged / "timeseries.csv"), read_text(out / "timeseries.csv"));
}

} // namespace
} // namespace granudrum
