// Every configuration key documented in docs/config.md acts: the documented keys are the keys a
// resolved configuration holds, and changing any one of them from its value in a tiny wet run
// (40 particles, a few hundred steps) changes the bed, the time series, the snapshots, the
// velocity profile, the output files or a measured field of summary.json. The resolved
// config.toml, the copy of the configuration in summary.json, its stability report (computed
// from the values alone) and the wall-clock fields do not count: the value must do something.
#include "granudrum/io/config.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/walls/drum_mesh.hpp"
#include "granudrum/walls/stl_reader.hpp"

#include "support/files.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

const fs::path source_dir = GRANUDRUM_SOURCE_DIR;

// The keys of docs/config.md: the first column of each table under a "## [section]" heading;
// [contact.wall] says it has "the same ... keys as [contact]".
std::vector<std::string> documented_keys() {
  std::istringstream doc(testing::read_text(source_dir / "docs/config.md"));
  const std::regex heading(R"(^## \[([a-z.]+)\])");
  const std::regex row(R"(^\| `([a-z_A-Z0-9]+)` \|)");
  std::vector<std::string> keys;
  std::map<std::string, std::vector<std::string>> by_section;
  std::string section, line;
  while (std::getline(doc, line)) {
    std::smatch m;
    if (std::regex_search(line, m, heading)) {
      section = m[1];
    } else if (!section.empty() && std::regex_search(line, m, row)) {
      keys.push_back(section + "." + std::string(m[1]));
      by_section[section].push_back(m[1]);
    } else if (section == "contact.wall" && line.find("keys as `[contact]`") != std::string::npos) {
      for (const std::string& k : by_section["contact"])
        keys.push_back("contact.wall." + k);
    }
  }
  return keys;
}

// The keys a configuration accepts, read from a resolved configuration file (to_toml writes
// every key; the alternative keys of a pair as comments "# key = value", next to derived values
// such as particles.d_max_m that are no keys): each is tried as an override.
std::set<std::string> accepted_keys(const Config& c) {
  std::istringstream text(to_toml(c));
  const std::regex table(R"(^\[([a-z.]+)\])");
  const std::regex entry(R"(^(?:# )?([a-z_A-Z0-9]+) = )");
  std::set<std::string> keys;
  std::string section, line;
  while (std::getline(text, line)) {
    std::smatch m;
    if (std::regex_search(line, m, table)) {
      section = m[1];
    } else if (!section.empty() && std::regex_search(line, m, entry)) {
      const std::string key = section + "." + std::string(m[1]);
      try {
        parse_config("", "probe.toml", std::vector<std::string>{key + "=1"});
        keys.insert(key);
      } catch (const Error& e) {
        // Unknown keys are refused by name; any other refusal (a type, a range, a pair) is of a
        // key that exists.
        if (std::string(e.what()).find("unknown key") == std::string::npos)
          keys.insert(key);
      }
    }
  }
  return keys;
}

// The tiny run every key is changed in: examples/quick-wet.toml with 40 particles, a granule of 8
// and 20 wet particles, a fill to 1e-13 J per particle and about 400 steps, every output on but the
// pictures (which need tools/plot_drum.py and matplotlib; output.picture has its own check).
std::vector<std::string> tiny_overrides() {
  return {"particles.count=40",
          "granulation.n_granule=8",
          "granulation.n_wet=20",
          "granulation.disappear_threshold=2",
          "fill.ke_per_particle_J=1e-13",
          "fill.max_time_s=0.02",
          "run.rotations=0.003",
          "run.sample_every_steps=50",
          "run.snapshot_every_rotations=0.001",
          "run.checkpoint_every_rotations=0.002",
          "run.threads=1",
          "output.picture=false"};
}

Config tiny_config(const std::vector<std::string>& extra) {
  std::vector<std::string> o = tiny_overrides();
  o.insert(o.end(), extra.begin(), extra.end());
  return parse_config(testing::read_text(source_dir / "examples/quick-wet.toml"), "quick-wet.toml",
                      o);
}

// A run's outputs as one string per file, the way the comparison sees them: every file but the
// resolved config.toml and the pictures' log; checkpoint.bin by its presence only (its header
// holds the wall time); summary.json without the configuration, the stability report and the
// wall-clock fields.
std::map<std::string, std::string> fingerprint(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file())
      continue;
    const std::string name = fs::relative(e.path(), dir).generic_string();
    if (name == "config.toml" || name == "plot.log") {
      continue;
    } else if (name == "checkpoint.bin") {
      out[name] = "present";
    } else if (name == "summary.json") {
      nlohmann::json s = read_json(e.path());
      for (const char* k : {"config", "stability", "checkpoint_seconds", "ns_per_particle_step",
                            "phase_seconds", "wall_time_s"})
        s.erase(k);
      out[name] = s.dump();
    } else {
      out[name] = testing::read_text(e.path());
    }
  }
  return out;
}

struct Outcome {
  std::string dir; // the run's folder under the scratch folder
  std::map<std::string, std::string> files;
  std::string error; // the message when the configuration or the run was refused
};

class EveryKey : public ::testing::Test {
protected:
  static fs::path scratch() {
    static const fs::path d =
        fs::temp_directory_path() / ("granudrum-every-key-" + std::to_string(getpid()));
    return d;
  }
  static void TearDownTestSuite() { fs::remove_all(scratch()); }

  // Fills the drum and turns it for the tiny configuration with `extra` overrides.
  static Outcome run(const std::vector<std::string>& extra, const fs::path& tools = {}) {
    static int count = 0;
    Outcome out;
    out.dir = fmt::format("run{:03d}", count++);
    const fs::path dir = scratch() / out.dir;
    try {
      const Config c = tiny_config(extra);
      RunOptions o;
      o.outdir = dir;
      o.tools_dir = tools;
      run_drum(c, make_bed(c), o);
      out.files = fingerprint(dir);
    } catch (const Error& e) {
      out.error = e.what();
    }
    return out;
  }

  // The files that differ between two outcomes (or the error that one of them gave).
  static std::string differences(const Outcome& a, const Outcome& b) {
    if (a.error != b.error)
      return "error: " + (a.error.empty() ? b.error : a.error);
    std::string d;
    std::set<std::string> names;
    for (const auto& [k, v] : a.files)
      names.insert(k);
    for (const auto& [k, v] : b.files)
      names.insert(k);
    for (const std::string& n : names) {
      const auto ia = a.files.find(n), ib = b.files.find(n);
      if (ia == a.files.end() || ib == b.files.end() || ia->second != ib->second)
        d += n + " ";
    }
    return d;
  }
};

TEST_F(EveryKey, TheDocumentedKeysAreTheKeysOfAResolvedConfiguration) {
  const std::vector<std::string> doc = documented_keys();
  const std::set<std::string> documented(doc.begin(), doc.end());
  EXPECT_EQ(documented.size(), doc.size()) << "a key is documented twice";
  const std::set<std::string> resolved = accepted_keys(parse_config("", "empty.toml"));
  for (const std::string& k : documented)
    EXPECT_EQ(resolved.count(k), 1U) << k << " is documented but not a key of the configuration";
  for (const std::string& k : resolved)
    EXPECT_EQ(documented.count(k), 1U) << k << " is a key of the configuration but not documented";
  EXPECT_GT(documented.size(), 50U); // the parser found the tables
}

// For each documented key, the change that is tried: the value it is set to and, for keys that
// act only together with another key, the other keys set in both runs of the comparison.
struct Change {
  std::string value;
  std::vector<std::string> both = {}; // set in the base run too
  std::string why = {};               // why the comparison needs `both`
  std::vector<std::string> with = {}; // set in the changed run only, after the key
};

TEST_F(EveryKey, ChangingAnyDocumentedKeyChangesTheRun) {
  const Outcome base = run({});
  ASSERT_TRUE(base.error.empty()) << base.error;
  // The drum the base run sized from the fill level, for the keys that set it directly.
  const nlohmann::json summary = read_json(scratch() / "run000/summary.json");
  const double d_c = summary["drum"]["diameter_m"].get<double>();
  const double omega = summary["drum"]["omega_rad_s"].get<double>();
  // An STL drum: the 24-facet prism of the same size.
  fs::create_directories(scratch());
  const fs::path stl_m = scratch() / "drum_m.stl";
  {
    std::ofstream out(stl_m);
    write_stl_ascii(make_drum_mesh(d_c, d_c, 24), out, "drum");
  }
  const std::string dc = fmt::format("drum.diameter_m={}", d_c);
  const std::string stl_set = fmt::format("drum.stl_file={}", stl_m.string());

  // Mode "population" refuses the seed keys at values other than their defaults, which the tiny
  // run sets.
  const std::vector<std::string> population_defaults = {
      "granulation.n_granule=100", "granulation.n_wet=300", "granulation.disappear_threshold=10"};
  std::vector<std::string> population_base = population_defaults;
  population_base.push_back("granulation.mode=population");
  // The keys of a spray and of dripping act when there is one (three drops: the interval acts).
  std::vector<std::string> spray_base = population_base, drip_base = population_base;
  spray_base.push_back("spray.rate_m3_s=1e-10");
  drip_base.push_back("drip.drops=3");
  const std::map<std::string, Change> changes = {
      {"particles.count", {"50"}},
      {"particles.density_kg_m3", {"2500"}},
      {"particles.d_min_m", {"45e-6"}},
      {"particles.mean_diameter_m", {"60e-6"}}, // d_min = 45 um instead of 40
      {"particles.alpha", {"1.5"}},
      {"particles.distribution", {"three_classes"}},
      {"particles.seed", {"8"}},
      {"contact.k_n_N_m", {"150"}},
      {"contact.k_t_N_m", {"40"}},
      {"contact.gamma_n_Ns_m", {"1e-4"}},
      {"contact.gamma_t_Ns_m", {"1e-4"}},
      {"contact.friction", {"0.2"}},
      {"contact.rolling_friction", {"0.2"}},
      {"contact.wall.k_n_N_m", {"150"}},
      {"contact.wall.k_t_N_m", {"40"}},
      {"contact.wall.gamma_n_Ns_m", {"1e-4"}},
      {"contact.wall.gamma_t_Ns_m", {"1e-4"}},
      {"contact.wall.friction", {"0.2"}},
      {"contact.wall.rolling_friction", {"0.2"}},
      {"liquid.surface_tension_N_m", {"0.021"}},
      {"liquid.contact_angle_deg", {"30"}},
      {"liquid.viscosity_Pa_s", {"1e-2"}},
      {"liquid.liquid_content", {"0.05"}},
      {"liquid.distribution",
       {"local",
        {"run.rotations=0.03"},
        "the bridge volumes act beyond contact only: 400 steps stretch no bridge"}},
      {"liquid.capillary_law", {"willett"}},
      {"liquid.asperity_m", {"1e-7"}},
      {"liquid.coulomb_includes_capillary", {"true"}},
      {"drum.diameter_m", {fmt::format("{}", 1.1 * d_c)}},
      {"drum.fill_level", {"0.7"}},
      {"drum.length_m", {fmt::format("{}", 0.8 * d_c)}},
      {"drum.n_facets", {"24"}},
      {"drum.froude", {"0.3"}},
      {"drum.omega_rad_s", {fmt::format("{}", 0.8 * omega)}},
      {"drum.stl_file", {stl_m.string(), {dc}, "an STL drum needs drum.diameter_m"}},
      {"drum.stl_scale_to_m", {"0.95", {dc, stl_set}, "the scale acts on an STL mesh only"}},
      {"drum.gravity_m_s2", {"5"}},
      {"fill.ke_per_particle_J", {"1e-12"}}, // the fill stops earlier
      {"fill.max_time_s", {"0.001"}},        // the fill stops before the bed is at rest: refused
      {"fill.insertion_height_fraction", {"0.3"}},
      {"fill.packing_fraction_guess", {"0.5"}},
      {"granulation.enabled", {"false"}},
      {"granulation.n_granule", {"5"}},
      {"granulation.n_wet", {"30"}},
      {"granulation.disappear_threshold", {"8"}}, // the seed size: gone at the first sample
      {"granulation.wet_after_rotations", {"0.001"}},
      {"granulation.mode",
       {"population",
        {},
        "the tiny run's seed keys go back to their defaults, which mode \"population\" accepts",
        population_defaults}},
      {"granulation.wet_fraction", {"0.5", population_base, "a key of mode \"population\""}},
      {"granulation.min_granule_size", {"3", population_base, "a key of mode \"population\""}},
      {"spray.rate_m3_s", {"1e-10", population_base, "a spray needs mode \"population\""}},
      {"spray.x_over_radius", {"-0.3", spray_base, "a key of a spray"}},
      {"spray.width_over_radius", {"0.8", spray_base, "a key of a spray"}},
      {"spray.axial_start_fraction", {"0.5", spray_base, "a key of a spray"}},
      {"spray.axial_end_fraction", {"0.5", spray_base, "a key of a spray"}},
      {"spray.start_rotations", {"0.001", spray_base, "a key of a spray"}},
      {"spray.stop_rotations", {"0.001", spray_base, "a key of a spray"}},
      {"spray.droplet_volume_m3", {"1e-15", spray_base, "a key of a spray"}},
      {"drip.drops", {"2", population_base, "drops need mode \"population\""}},
      {"drip.drop_volume_m3", {"3e-12", drip_base, "a key of dripping"}},
      {"drip.start_rotations", {"0.001", drip_base, "a key of dripping"}},
      {"drip.interval_rotations", {"0.0005", drip_base, "a key of dripping (3 drops)"}},
      {"drip.x_over_radius", {"-0.3", drip_base, "a key of dripping"}},
      {"drip.axial_fraction", {"0.1", drip_base, "a key of dripping"}},
      {"run.rotations", {"0.0045"}},
      {"run.dt_s", {"3e-7"}},
      {"run.dt_safety", {"0.1", {"run.dt_s=auto"}, "dt_safety sets the step of dt_s = \"auto\""}},
      {"run.sample_every_steps", {"40"}},
      {"run.snapshot_every_rotations", {"0"}},
      {"run.seed", {"2"}},
      {"run.threads", {"2"}},
      {"run.skin_fraction", {"0.3"}},
      {"run.sweep_substeps", {"3"}},
      {"output.vtk", {"false"}},
      {"output.vtk_format", {"ascii"}},
      // output.picture and run.checkpoint_every_rotations: their own tests below.
  };
  std::vector<std::string> inert;
  for (const std::string& key : documented_keys()) {
    if (key == "output.picture" || key == "run.checkpoint_every_rotations")
      continue; // own tests below
    const auto it = changes.find(key);
    if (it == changes.end()) {
      ADD_FAILURE() << key << " is documented but has no change in this test";
      continue;
    }
    const Change& c = it->second;
    const Outcome reference = c.both.empty() ? base : run(c.both);
    ASSERT_TRUE(reference.error.empty()) << key << " (" << c.why << "): " << reference.error;
    std::vector<std::string> set = c.both;
    set.push_back(key + "=" + c.value);
    set.insert(set.end(), c.with.begin(), c.with.end());
    const std::string diff = differences(reference, run(set));
    std::cout << "[ every key ] " << key << " = " << c.value << ": " << diff << "\n";
    if (diff.empty())
      inert.push_back(key);
  }
  EXPECT_TRUE(inert.empty()) << "keys that changed nothing: " << fmt::format("{}", inert.size())
                             << " " << (inert.empty() ? "" : inert.front());
}

TEST_F(EveryKey, CheckpointCadenceSetsHowOftenTheStateIsWritten) {
  // A run writes checkpoint.bin at step 0, every run.checkpoint_every_rotations and at the end,
  // so the file a finished run leaves is the same whatever the cadence: the cadence shows in the
  // time spent writing (summary.json checkpoint_seconds) and in what a run that dies between
  // two checkpoints leaves. The first is checked, as a wall time: a checkpoint every step (about
  // 270) against the 2 of cadence 0. A stall of the machine only lengthens a time, so cadence 0
  // is timed three times and the shortest is taken.
  const auto seconds = [](const std::string& cadence) {
    // Checkpoints fall on sample boundaries: a sample every step.
    const Outcome o =
        run({"run.sample_every_steps=1", "run.checkpoint_every_rotations=" + cadence});
    EXPECT_TRUE(o.error.empty()) << o.error;
    return o.error.empty()
               ? read_json(scratch() / o.dir / "summary.json")["checkpoint_seconds"].get<double>()
               : 0.0;
  };
  const double every_step = seconds("0.000003");
  const double none = std::min({seconds("0"), seconds("0"), seconds("0")});
  std::cout << "[ every key ] checkpoint_seconds: " << every_step << " s every step, " << none
            << " s with cadence 0\n";
  EXPECT_GT(every_step, 4.0 * none);
}

TEST_F(EveryKey, OutputPictureRunsThePlottingScriptOnlyWhenTrue) {
  // The pictures are drawn by tools/plot_drum.py, found in RunOptions::tools_dir. A stand-in
  // script that leaves a mark shows whether the run asked for them.
  const fs::path tools = scratch() / "tools";
  fs::create_directories(tools);
  {
    std::ofstream script(tools / "plot_drum.py");
    script << "import pathlib, sys\npathlib.Path(sys.argv[1], 'picture-made').write_text('x')\n";
  }
  const Outcome on = run({"output.picture=true"}, tools);
  const Outcome off = run({"output.picture=false"}, tools);
  ASSERT_TRUE(on.error.empty()) << on.error;
  EXPECT_EQ(on.files.count("picture-made"), 1U);
  EXPECT_EQ(off.files.count("picture-made"), 0U);
}

} // namespace
} // namespace granudrum
