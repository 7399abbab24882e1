// Sweep files: grid expansion (lists, ranges, linked and derived keys, beds and seeds, stable
// order and ids), bed sharing, the --part split and the errors for bad input (issue #6).
#include "granudrum/core/error.hpp"
#include "granudrum/sweep/sweep_spec.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <string>

namespace granudrum::sweep {
namespace {

ExpandedSweep expand_text(const std::string& text) {
  return expand(
      parse_sweep(text, "test.toml", std::filesystem::path(GRANUDRUM_SOURCE_DIR) / "examples"));
}

std::string error_of(const std::string& text) {
  try {
    (void)expand_text(text);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(SweepSpec, ListsExpandAsACartesianProductFirstAxisSlowestBedsInnermost) {
  const auto s = expand_text(R"(
beds = 2
seed = 10
[grid]
"particles.alpha" = [1, 3]
"contact.friction" = [0.1, 0.5, 0.9]
)");
  ASSERT_EQ(s.points.size(), 6u);
  ASSERT_EQ(s.runs.size(), 12u);
  EXPECT_EQ(s.swept_keys, (std::vector<std::string>{"particles.alpha", "contact.friction"}));
  EXPECT_EQ(s.points[0].name, "p00-alpha1-friction0.1");
  EXPECT_EQ(s.points[1].name, "p01-alpha1-friction0.5");
  EXPECT_EQ(s.points[3].name, "p03-alpha3-friction0.1");
  EXPECT_EQ(s.runs[0].id, "p00-alpha1-friction0.1-s10");
  EXPECT_EQ(s.runs[1].id, "p00-alpha1-friction0.1-s11");
  EXPECT_EQ(s.runs[11].id, "p05-alpha3-friction0.9-s11");
  const Config c = run_config(s, s.runs[7]); // point 3, bed 1
  EXPECT_DOUBLE_EQ(c.particles.alpha, 3.0);
  EXPECT_DOUBLE_EQ(c.contact.particle.friction, 0.1);
  EXPECT_DOUBLE_EQ(c.contact.wall.friction, 0.1); // the walls follow [contact]
  EXPECT_EQ(c.particles.seed, 11u);
  EXPECT_EQ(c.run.seed, 11u);
  std::set<std::string> ids;
  for (const auto& r : s.runs)
    ids.insert(r.id);
  EXPECT_EQ(ids.size(), s.runs.size());
}

TEST(SweepSpec, ExpansionIsStable) {
  const std::string text = R"(
beds = 3
[grid]
"liquid.viscosity_Pa_s" = [0.01, 0.02, 0.04, 0.06]
)";
  const auto a = expand_text(text), b = expand_text(text);
  ASSERT_EQ(a.runs.size(), b.runs.size());
  for (std::size_t i = 0; i < a.runs.size(); ++i) {
    EXPECT_EQ(a.runs[i].id, b.runs[i].id);
    EXPECT_EQ(a.runs[i].overrides, b.runs[i].overrides);
    EXPECT_EQ(a.runs[i].bed_id, b.runs[i].bed_id);
  }
  EXPECT_EQ(manifest(a), manifest(b));
  EXPECT_EQ(manifest_difference(manifest(a), manifest(b)), "");
}

TEST(SweepSpec, RangesWithStepCountAndLogScale) {
  const auto s = expand_text(R"(
[grid]
"contact.friction" = {from = 0.1, to = 0.9, step = 0.2}
"particles.count" = {from = 1000, to = 3000, step = 1000}
"liquid.viscosity_Pa_s" = {from = 1e-3, to = 1e-1, count = 3, scale = "log"}
"drum.froude" = {values = [0.3, 0.5]}
)");
  ASSERT_EQ(s.spec.axes.size(), 4u);
  EXPECT_EQ(s.spec.axes[0].labels, (std::vector<std::string>{"0.1", "0.3", "0.5", "0.7", "0.9"}));
  EXPECT_EQ(s.spec.axes[1].labels, (std::vector<std::string>{"1000", "2000", "3000"}));
  EXPECT_EQ(s.spec.axes[1].values[1][0], "2000"); // integers stay integers
  EXPECT_EQ(s.spec.axes[2].labels, (std::vector<std::string>{"0.001", "0.01", "0.1"}));
  EXPECT_EQ(s.spec.axes[3].labels, (std::vector<std::string>{"0.3", "0.5"}));
  EXPECT_EQ(s.points.size(), 5u * 3u * 3u * 2u);
  const Config c = run_config(s, s.runs.back());
  EXPECT_DOUBLE_EQ(c.contact.particle.friction, 0.9);
  EXPECT_EQ(c.particles.count, 3000u);
  EXPECT_DOUBLE_EQ(c.liquid.viscosity_Pa_s, 0.1);
  EXPECT_DOUBLE_EQ(c.drum.froude, 0.5);
}

TEST(SweepSpec, NestedGridTablesAreSectionsAndKeepTheFileOrder) {
  const auto s = expand_text(R"(
[grid.contact]
friction = [0.2, 0.4]
[grid.contact.wall]
friction = [0.1]
[grid.particles]
count = [400, 500]
)");
  EXPECT_EQ(s.swept_keys, (std::vector<std::string>{"contact.friction", "contact.wall.friction",
                                                    "particles.count"}));
  const Config c = run_config(s, s.runs[1]);
  EXPECT_DOUBLE_EQ(c.contact.particle.friction, 0.2);
  EXPECT_DOUBLE_EQ(c.contact.wall.friction, 0.1);
  EXPECT_EQ(c.particles.count, 500u);
}

TEST(SweepSpec, DerivedMeanDiameterWithAlphaOnABaseGivingDmin) {
  // paper-baseline.toml gives d_min_m; sweeping <d> replaces it, and d_min = <d>(1+alpha)/(2
  // alpha).
  const auto s = expand_text(R"(
base = "paper-baseline.toml"
[grid]
"particles.mean_diameter_m" = [20e-6, 100e-6]
"particles.alpha" = [2, 5]
)");
  ASSERT_EQ(s.runs.size(), 4u);
  for (const auto& r : s.runs) {
    const Config c = run_config(s, r);
    EXPECT_EQ(c.particles.size_input, SizeInput::mean_diameter);
    EXPECT_NEAR(c.particles.d_min_m,
                c.particles.mean_diameter_m * (1 + c.particles.alpha) / (2 * c.particles.alpha),
                1e-18);
    EXPECT_EQ(c.particles.count, 5000u); // the rest of the base file stays
  }
  const Config last = run_config(s, s.runs[3]);
  EXPECT_DOUBLE_EQ(last.particles.mean_diameter_m, 100e-6);
  EXPECT_DOUBLE_EQ(last.particles.alpha, 5.0);
  EXPECT_NEAR(last.particles.d_min_m, 60e-6, 1e-18);
  // Different size distributions: four beds.
  std::set<std::string> beds;
  for (const auto& r : s.runs)
    beds.insert(r.bed_id);
  EXPECT_EQ(beds.size(), 4u);
}

TEST(SweepSpec, LinkedKeysFollowTheirAxisValueByValue) {
  const auto s = expand_text(R"(
[grid]
"particles.mean_diameter_m" = [20e-6, 200e-6]
"particles.alpha" = [2, 4]
[linked."particles.mean_diameter_m"]
"fill.ke_per_particle_J" = [1e-18, 1e-14]
"fill.max_time_s" = [0.05, 0.15]
)");
  ASSERT_EQ(s.points.size(), 4u);
  EXPECT_EQ(s.points[0].name, "p00-mean_diameter_m2e-05-alpha2");
  const Config c = run_config(s, s.runs[2]); // <d> = 200 um, alpha = 2
  EXPECT_DOUBLE_EQ(c.particles.mean_diameter_m, 200e-6);
  EXPECT_DOUBLE_EQ(c.fill.ke_per_particle_J, 1e-14);
  EXPECT_DOUBLE_EQ(c.fill.max_time_s, 0.15);
  EXPECT_EQ(s.swept_keys,
            (std::vector<std::string>{"particles.mean_diameter_m", "fill.ke_per_particle_J",
                                      "fill.max_time_s", "particles.alpha"}));
}

TEST(SweepSpec, BedsAreSharedByPointsThatDifferOnlyInRunKeys) {
  const auto s = expand_text(R"(
beds = 2
[base]
particles.count = 400
[grid]
"contact.friction" = [0.1, 0.5]
"drum.froude" = [0.3, 0.5]
"particles.alpha" = [2, 3]
)");
  std::set<std::string> beds;
  for (const auto& r : s.runs)
    beds.insert(r.bed_id);
  EXPECT_EQ(beds.size(), 4u); // alpha x seed; friction and Froude do not change the bed
  EXPECT_EQ(s.runs[0].bed_id, s.runs[4 * 2].bed_id);    // friction 0.1 vs 0.5, same alpha and seed
  EXPECT_NE(s.runs[0].bed_id, s.runs[1].bed_id);        // another seed
  EXPECT_NE(s.runs[0].bed_id, s.runs[2].bed_id);        // another alpha
  const Config bed = bed_config(s, s.runs[1]);          // friction 0.1
  EXPECT_DOUBLE_EQ(bed.contact.particle.friction, 0.5); // the base's, not the point's
  EXPECT_TRUE(is_bed_key("particles.alpha"));
  EXPECT_TRUE(is_bed_key("drum.fill_level"));
  EXPECT_TRUE(is_bed_key("fill.max_time_s"));
  EXPECT_FALSE(is_bed_key("drum.froude"));
  EXPECT_FALSE(is_bed_key("contact.friction"));
  EXPECT_TRUE(is_bed_key("contact.k_n_N_m")); // the bed's overlaps depend on it
  EXPECT_TRUE(is_bed_key("contact.k_t_N_m"));
  EXPECT_FALSE(is_bed_key("contact.gamma_n_Ns_m"));
}

TEST(SweepSpec, BaseTableAndSetOverrideTheBaseFile) {
  const std::vector<std::string> set = {"run.rotations=2", "drum.diameter_m=0.001"};
  const auto spec =
      parse_sweep(R"(
[base]
file = "paper-baseline.toml"
liquid.surface_tension_N_m = 0.021
[grid]
"liquid.viscosity_Pa_s" = [0.01]
)",
                  "test.toml", std::filesystem::path(GRANUDRUM_SOURCE_DIR) / "examples", set);
  const auto s = expand(spec);
  const Config c = run_config(s, s.runs[0]);
  EXPECT_DOUBLE_EQ(c.liquid.surface_tension_N_m, 0.021);
  EXPECT_DOUBLE_EQ(c.liquid.viscosity_Pa_s, 0.01);
  EXPECT_DOUBLE_EQ(c.run.rotations, 2.0);
  EXPECT_EQ(c.drum.size_input, DrumSizeInput::diameter); // replaces the file's fill_level
  EXPECT_EQ(c.particles.count, 5000u);
}

TEST(SweepSpec, NoGridIsOnePoint) {
  const auto s = expand_text("beds = 3\n");
  EXPECT_EQ(s.points.size(), 1u);
  EXPECT_EQ(s.runs.size(), 3u);
  EXPECT_EQ(s.runs[2].id, "p00-s3");
}

TEST(SweepSpec, PartsCoverEveryRunExactlyOnce) {
  const auto s = expand_text(R"(
beds = 3
[grid]
"particles.alpha" = [1, 2, 3, 4, 5]
"contact.friction" = [0.1, 0.5]
)");
  ASSERT_EQ(s.runs.size(), 30u);
  for (std::size_t n : {1u, 2u, 3u, 4u, 7u, 30u, 31u, 64u}) {
    std::vector<int> seen(s.runs.size(), 0);
    std::size_t largest = 0, smallest = s.runs.size();
    for (std::size_t k = 1; k <= n; ++k) {
      const auto part = part_runs(s, k, n);
      largest = std::max(largest, part.size());
      smallest = std::min(smallest, part.size());
      for (std::size_t i : part)
        ++seen.at(i);
    }
    for (std::size_t i = 0; i < seen.size(); ++i)
      EXPECT_EQ(seen[i], 1) << "run " << i << " with N = " << n;
    EXPECT_LE(largest - smallest, 1u) << "N = " << n; // balanced
  }
  EXPECT_THROW((void)part_runs(s, 0, 3), Error);
  EXPECT_THROW((void)part_runs(s, 4, 3), Error);
  EXPECT_EQ(parse_part("2/5"), (std::pair<std::size_t, std::size_t>{2, 5}));
  EXPECT_THROW((void)parse_part("0/5"), Error);
  EXPECT_THROW((void)parse_part("6/5"), Error);
  EXPECT_THROW((void)parse_part("2-5"), Error);
  EXPECT_THROW((void)parse_part("a/b"), Error);
}

TEST(SweepSpec, ManifestDifferenceNamesWhatChanged) {
  const auto a = expand_text("beds = 2\n[grid]\n\"particles.alpha\" = [1, 2]\n");
  const auto b = expand_text("beds = 2\n[grid]\n\"particles.alpha\" = [1, 2, 3]\n");
  const auto c = expand_text("beds = 3\n[grid]\n\"particles.alpha\" = [1, 2]\n");
  const auto d =
      expand_text("beds = 2\n[base]\nrun.rotations = 7\n[grid]\n\"particles.alpha\" = [1, 2]\n");
  EXPECT_NE(manifest_difference(manifest(a), manifest(b)).find("'particles.alpha' has values"),
            std::string::npos);
  EXPECT_NE(manifest_difference(manifest(a), manifest(c)).find("beds = 2 in the folder, 3 now"),
            std::string::npos);
  EXPECT_NE(manifest_difference(manifest(a), manifest(d)).find("run.rotations"), std::string::npos);
}

TEST(SweepSpec, AKeyAddedSinceTheFolderWasWrittenIsTheSameSweepAtItsDefault) {
  // A folder written by a granudrum that did not know a key yet: its manifest lacks the key.
  // At its default now, that is what the folder's runs ran with (as their config.toml, read
  // with today's defaults, says), so the folder holds the same sweep; set otherwise, it does not.
  const auto now = expand_text("beds = 2\n[grid]\n\"particles.alpha\" = [1, 2]\n");
  nlohmann::json older = manifest(now);
  ASSERT_TRUE(older["base_config"]["output"].contains("vtk"));
  older["base_config"]["output"].erase("vtk");
  EXPECT_EQ(manifest_difference(older, manifest(now)), "");
  const auto changed =
      expand_text("beds = 2\n[base]\noutput.vtk = false\n[grid]\n\"particles.alpha\" = [1, 2]\n");
  EXPECT_NE(manifest_difference(older, manifest(changed)).find("'output.vtk' = absent"),
            std::string::npos)
      << manifest_difference(older, manifest(changed));
}

TEST(SweepSpec, ErrorsNameTheKeyAndWhatIsValid) {
  EXPECT_NE(error_of("bads = 2\n").find("unknown sweep key 'bads'"), std::string::npos);
  EXPECT_NE(error_of("bads = 2\n").find("'beds'"), std::string::npos);
  const std::string typo = error_of("[grid]\n\"particles.alpah\" = [1, 2]\n");
  EXPECT_NE(typo.find("'particles.alpah' is not a configuration key"), std::string::npos) << typo;
  EXPECT_NE(typo.find("did you mean 'particles.alpha'"), std::string::npos) << typo;
  EXPECT_NE(typo.find("'particles.count'"), std::string::npos) << typo; // the section's keys
  EXPECT_NE(typo.find("test.toml:2:"), std::string::npos) << typo;
  EXPECT_NE(error_of("[base]\ncontact.fricton = 0.3\n").find("did you mean 'contact.friction'"),
            std::string::npos);
  EXPECT_NE(error_of("[grid]\n\"run.seed\" = [1, 2]\n").find("set per bed"), std::string::npos);
  EXPECT_NE(error_of("[grid]\n\"contact.friction\" = []\n").find("empty"), std::string::npos);
  EXPECT_NE(error_of("[grid]\n\"contact.friction\" = {from = 0.1, to = 0.5}\n")
                .find("exactly one of 'step' and 'count'"),
            std::string::npos);
  EXPECT_NE(error_of("[grid]\n\"contact.friction\" = {from = 0.1, to = 0.5, stp = 0.1}\n")
                .find("unknown range key 'stp'"),
            std::string::npos);
  EXPECT_NE(
      error_of("[grid]\n\"contact.friction\" = {from = 0.5, to = 0.1, step = 0.1}\n").find("below"),
      std::string::npos);
  EXPECT_NE(error_of("beds = 0\n").find("'beds' must be an integer"), std::string::npos);
  // An out-of-range value is found at expansion and names the run and the key.
  const std::string range = error_of("[grid]\n\"liquid.contact_angle_deg\" = [4, 95]\n");
  EXPECT_NE(range.find("1 of 2 runs"), std::string::npos) << range;
  EXPECT_NE(range.find("liquid.contact_angle_deg"), std::string::npos) << range;
  // Both keys of a pair swept: the configuration's own error.
  EXPECT_NE(
      error_of("[grid]\n\"particles.d_min_m\" = [1e-5]\n\"particles.mean_diameter_m\" = [2e-5]\n")
          .find("mean_diameter_m"),
      std::string::npos);
  EXPECT_NE(error_of("[linked.\"contact.friction\"]\n\"fill.max_time_s\" = [1]\n")
                .find("not a key of [grid]"),
            std::string::npos);
  EXPECT_NE(error_of("[grid]\n\"contact.friction\" = [0.1, "
                     "0.2]\n[linked.\"contact.friction\"]\n\"fill.max_time_s\" = [1]\n")
                .find("has 1 values, the grid key has 2"),
            std::string::npos);
  EXPECT_NE(error_of("base = \"no-such-file.toml\"\n").find("no-such-file.toml"),
            std::string::npos);
  EXPECT_NE(error_of("[grid\n").find("TOML syntax error"), std::string::npos);
}

TEST(SweepSpec, TomlDoubleReadsBackAsAFloat) {
  EXPECT_EQ(toml_double(5.0), "5.0");
  EXPECT_EQ(toml_double(0.5), "0.5");
  EXPECT_EQ(toml_double(1e-5), "1e-05");
  EXPECT_EQ(toml_double(1.7e-3), "0.0017");
}

} // namespace
} // namespace granudrum::sweep
