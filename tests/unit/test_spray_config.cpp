// The [spray] and [drip] keys (docs/config.md): read, range-checked with messages that name the
// key and the way out, refused where they would do nothing, written back by the TOML and JSON
// writers; hostile values (wrong types, nan, a band outside the drum, a start after the run).
#include "granudrum/core/error.hpp"
#include "granudrum/io/config.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>

#include <string>
#include <vector>

namespace granudrum {
namespace {

const std::vector<std::string> population = {"granulation.mode=population"};

std::vector<std::string> with(std::vector<std::string> base, const std::vector<std::string>& more) {
  base.insert(base.end(), more.begin(), more.end());
  return base;
}

// The message of the refusal, or "accepted".
std::string refusal(const std::vector<std::string>& overrides, const std::string& toml = "") {
  try {
    parse_config(toml, "t.toml", overrides);
    return "accepted";
  } catch (const Error& e) {
    return e.what();
  }
}

void expect_refused(const std::vector<std::string>& overrides,
                    const std::vector<std::string>& words, const std::string& toml = "") {
  const std::string what = refusal(overrides, toml);
  ASSERT_NE(what, "accepted");
  for (const std::string& w : words)
    EXPECT_NE(what.find(w), std::string::npos) << "'" << w << "' not in: " << what;
}

TEST(SprayConfig, DefaultsAreOffAndReadBack) {
  const Config d = default_config();
  EXPECT_EQ(d.spray.rate_m3_s, 0.0);
  EXPECT_EQ(d.drip.drops, 0u);
  const Config c = parse_config(
      "", "t.toml",
      with(population,
           {"granulation.wet_fraction=0", "spray.rate_m3_s=2e-10", "spray.x_over_radius=-0.3",
            "spray.width_over_radius=0.5", "spray.axial_start_fraction=0.25",
            "spray.axial_end_fraction=0.75", "spray.start_rotations=0.5", "spray.stop_rotations=2",
            "spray.droplet_volume_m3=4e-15", "drip.drops=5", "drip.drop_volume_m3=3e-13",
            "drip.start_rotations=1", "drip.interval_rotations=0.2", "drip.x_over_radius=0.4",
            "drip.axial_fraction=0.3", "run.rotations=3"}));
  EXPECT_EQ(c.spray.rate_m3_s, 2e-10);
  EXPECT_EQ(c.spray.x_over_radius, -0.3);
  EXPECT_EQ(c.spray.width_over_radius, 0.5);
  EXPECT_EQ(c.spray.axial_start_fraction, 0.25);
  EXPECT_EQ(c.spray.axial_end_fraction, 0.75);
  EXPECT_EQ(c.spray.start_rotations, 0.5);
  EXPECT_EQ(c.spray.stop_rotations, 2.0);
  EXPECT_EQ(c.spray.droplet_volume_m3, 4e-15);
  EXPECT_EQ(c.drip.drops, 5u);
  EXPECT_EQ(c.drip.drop_volume_m3, 3e-13);
  EXPECT_EQ(c.drip.start_rotations, 1.0);
  EXPECT_EQ(c.drip.interval_rotations, 0.2);
  EXPECT_EQ(c.drip.x_over_radius, 0.4);
  EXPECT_EQ(c.drip.axial_fraction, 0.3);
  EXPECT_EQ(c.granulation.wet_fraction, 0.0);
  // The resolved file reads back to the same configuration; the JSON copy has every key.
  EXPECT_EQ(parse_config(to_toml(c), "resolved.toml"), c);
  EXPECT_EQ(parse_config(to_toml(d), "resolved.toml"), d);
  const nlohmann::json j = to_json(c);
  EXPECT_EQ(j["spray"]["rate_m3_s"], 2e-10);
  EXPECT_EQ(j["spray"]["stop_rotations"], 2.0);
  EXPECT_EQ(j["drip"]["drops"], 5);
  EXPECT_EQ(j["drip"]["axial_fraction"], 0.3);
  EXPECT_EQ(j["spray"]["droplet_volume_m3"], 4e-15);
  EXPECT_EQ(j["spray"].size(), 8u);
  EXPECT_EQ(j["drip"].size(), 6u);
}

TEST(SprayConfig, ValuesOutOfRangeAreRefusedByName) {
  const auto on = [](std::vector<std::string> more) {
    return with(with(population, {"spray.rate_m3_s=1e-10"}), more);
  };
  expect_refused(with(population, {"spray.rate_m3_s=-1e-10"}), {"spray.rate_m3_s", ">= 0"});
  expect_refused(on({"spray.x_over_radius=1"}), {"spray.x_over_radius", "(-1, 1)"});
  expect_refused(on({"spray.width_over_radius=0"}), {"spray.width_over_radius", "(0, 2]"});
  expect_refused(on({"spray.axial_start_fraction=-0.1"}), {"spray.axial_start_fraction"});
  expect_refused(on({"spray.axial_end_fraction=1.5"}), {"spray.axial_end_fraction", "[0, 1]"});
  expect_refused(on({"spray.start_rotations=-1"}), {"spray.start_rotations"});
  expect_refused(on({"spray.stop_rotations=-1"}), {"spray.stop_rotations"});
  expect_refused(on({"spray.droplet_volume_m3=-1e-15"}), {"spray.droplet_volume_m3", ">= 0"});
  expect_refused(with(population, {"drip.drops=-1"}), {"drip.drops", "integer"});
  expect_refused(with(population, {"drip.drops=2", "drip.drop_volume_m3=0"}),
                 {"drip.drop_volume_m3", "> 0"});
  expect_refused(with(population, {"drip.drops=2", "drip.interval_rotations=0"}),
                 {"drip.interval_rotations", "> 0"});
  expect_refused(with(population, {"drip.drops=2", "drip.x_over_radius=-1"}),
                 {"drip.x_over_radius"});
  expect_refused(with(population, {"drip.drops=2", "drip.axial_fraction=2"}),
                 {"drip.axial_fraction"});
}

TEST(SprayConfig, HostileValuesAreRefusedWithTheirType) {
  expect_refused(with(population, {"spray.rate_m3_s=\"fast\""}),
                 {"spray.rate_m3_s", "wrong type", "a number"});
  expect_refused(with(population, {"spray.rate_m3_s=nan"}), {"spray.rate_m3_s", "finite"});
  expect_refused(with(population, {"spray.rate_m3_s=inf"}), {"spray.rate_m3_s", "finite"});
  expect_refused(with(population, {"drip.drops=1.5"}), {"drip.drops", "an integer"});
  expect_refused(with(population, {"drip.drops=true"}), {"drip.drops", "an integer"});
  expect_refused({}, {"'spray' must be a section"}, "spray = 1\n");
  expect_refused({}, {"unknown key 'spray.rate_m3s'", "did you mean 'spray.rate_m3_s'"},
                 "[spray]\nrate_m3s = 1\n");
  expect_refused({}, {"unknown section 'sprays'", "spray"}, "[sprays]\nrate_m3_s = 1\n");
  expect_refused({"drip.count=3"}, {"unknown key 'drip.count'"});
}

TEST(SprayConfig, TheBandMustLieInTheDrumAndTheTimesInTheRun) {
  const auto on = with(population, {"spray.rate_m3_s=1e-10"});
  expect_refused(with(on, {"spray.x_over_radius=0.8", "spray.width_over_radius=0.6"}),
                 {"spray.width_over_radius", "leaves the drum", "<= 1"});
  expect_refused(with(on, {"spray.axial_start_fraction=0.6", "spray.axial_end_fraction=0.6"}),
                 {"spray.axial_end_fraction", "above spray.axial_start_fraction"});
  expect_refused(with(on, {"run.rotations=2", "spray.start_rotations=2"}),
                 {"spray.start_rotations", "below run.rotations"});
  expect_refused(with(on, {"granulation.wet_after_rotations=1", "spray.start_rotations=0.5"}),
                 {"spray.start_rotations", "granulation.wet_after_rotations"});
  expect_refused(with(on, {"spray.start_rotations=1", "spray.stop_rotations=1"}),
                 {"spray.stop_rotations", "or 0 (no stop)"});
  expect_refused(with(population, {"drip.drops=1", "run.rotations=2", "drip.start_rotations=3"}),
                 {"drip.start_rotations", "below run.rotations"});
  // At the edge: a band touching the wall, stop 0 (no stop).
  EXPECT_EQ(refusal(with(on, {"spray.x_over_radius=0.7", "spray.width_over_radius=0.6"})),
            "accepted");
}

TEST(SprayConfig, KeysThatWouldDoNothingAreRefused) {
  // The band's keys without a rate, the drop's without drops.
  expect_refused(with(population, {"spray.x_over_radius=0.3"}),
                 {"spray.x_over_radius acts only with spray.rate_m3_s > 0"});
  expect_refused(with(population, {"spray.stop_rotations=3"}), {"spray.stop_rotations"});
  expect_refused(with(population, {"spray.droplet_volume_m3=1e-15"}),
                 {"spray.droplet_volume_m3 acts only with spray.rate_m3_s > 0"});
  expect_refused(with(population, {"drip.drop_volume_m3=1e-13"}),
                 {"drip.drop_volume_m3 acts only with drip.drops > 0"});
  expect_refused(with(population, {"drip.axial_fraction=0.2"}), {"drip.axial_fraction"});
  // Liquid added outside mode "population" (or in a dry run) would not be followed.
  expect_refused({"spray.rate_m3_s=1e-10"}, {"spray.rate_m3_s", "granulation.mode", "population"});
  expect_refused({"drip.drops=3"}, {"drip.drops", "population"});
  expect_refused(with(population, {"granulation.enabled=false", "spray.rate_m3_s=1e-10"}),
                 {"spray.rate_m3_s", "granulation.enabled = true"});
  // A population with no liquid at all.
  expect_refused(with(population, {"granulation.wet_fraction=0"}),
                 {"granulation.wet_fraction = 0", "spray.rate_m3_s", "drip.drops"});
  EXPECT_EQ(refusal(with(population, {"granulation.wet_fraction=0", "drip.drops=1"})), "accepted");
}

TEST(SprayConfig, TheExampleSpraysADryPopulationBed) {
  const Config c = load_config(
      std::filesystem::path(GRANUDRUM_SOURCE_DIR) / "examples/population-spray.toml", {});
  EXPECT_EQ(c.granulation.mode, GranulationMode::population);
  EXPECT_EQ(c.granulation.wet_fraction, 0.0);
  EXPECT_GT(c.spray.rate_m3_s, 0.0);
  EXPECT_GE(c.particles.count, 10000u);
  EXPECT_EQ(parse_config(to_toml(c), "resolved.toml"), c);
}

} // namespace
} // namespace granudrum
