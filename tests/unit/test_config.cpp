// Unit tests of the configuration: the study's defaults, every kind of error naming its key,
// the derived values against their closed forms, overrides, and the TOML round trip.
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/config.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <string>
#include <vector>

namespace granudrum {
namespace {

Config parse(std::string_view text, std::vector<std::string> overrides = {}) {
  return parse_config(text, "test.toml", overrides);
}

// The message of the error that parsing raises; fails the test if none is raised.
std::string error_of(std::string_view text, std::vector<std::string> overrides = {}) {
  try {
    parse(text, std::move(overrides));
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return {};
}

void expect_error(std::string_view text, std::initializer_list<std::string_view> parts,
                  std::vector<std::string> overrides = {}) {
  const std::string message = error_of(text, std::move(overrides));
  for (const auto part : parts) {
    EXPECT_NE(message.find(part), std::string::npos) << "message lacks '" << part << "':\n"
                                                     << message;
  }
}

// Bed cross-section over R^2 at fill level s (circular segment of height s R).
double segment_ratio(double s) {
  return std::acos(1.0 - s) - (1.0 - s) * std::sqrt(s * (2.0 - s));
}

TEST(Config, DefaultsAreTheStudyTable) {
  const Config c = default_config();
  EXPECT_EQ(c, parse(""));

  EXPECT_EQ(c.particles.count, 5000u);
  EXPECT_EQ(c.particles.density_kg_m3, 3500.0);
  EXPECT_EQ(c.particles.size_input, SizeInput::d_min);
  EXPECT_EQ(c.particles.d_min_m, 10e-6);
  EXPECT_EQ(c.particles.alpha, 5.0);
  EXPECT_DOUBLE_EQ(c.particles.d_max_m, 50e-6);
  EXPECT_DOUBLE_EQ(c.particles.mean_diameter_m, 10e-6 * 10.0 / 6.0);
  EXPECT_EQ(c.particles.distribution, SizeDistributionKind::VolumeUniform);
  EXPECT_EQ(c.particles.seed, 1u);

  for (const auto* law : {&c.contact.particle, &c.contact.wall}) {
    EXPECT_EQ(law->k_n_N_m, 100.0);
    EXPECT_EQ(law->k_t_N_m, 80.0);
    EXPECT_EQ(law->gamma_n_Ns_m, 5e-5);
    EXPECT_EQ(law->gamma_t_Ns_m, 5e-5);
    EXPECT_EQ(law->friction, 0.5);
    EXPECT_EQ(law->rolling_friction, 0.0);
  }

  EXPECT_EQ(c.liquid.surface_tension_N_m, 0.072);
  EXPECT_EQ(c.liquid.contact_angle_deg, 4.0);
  EXPECT_DOUBLE_EQ(c.liquid.contact_angle_rad(), 4.0 * pi / 180.0);
  EXPECT_EQ(c.liquid.viscosity_Pa_s, 1e-3);
  EXPECT_EQ(c.liquid.liquid_content, 0.09);
  EXPECT_EQ(c.liquid.distribution, LiquidDistribution::global);
  EXPECT_EQ(c.liquid.capillary_law, CapillaryLaw::richefeu);
  EXPECT_DOUBLE_EQ(c.liquid.asperity_m, 5e-4 * 10e-6);
  EXPECT_FALSE(c.liquid.coulomb_includes_capillary);

  EXPECT_EQ(c.drum.size_input, DrumSizeInput::fill_level);
  EXPECT_EQ(c.drum.fill_level, 0.56);
  EXPECT_EQ(c.drum.length_m, c.drum.diameter_m);
  EXPECT_EQ(c.drum.n_facets, 96u);
  EXPECT_EQ(c.drum.rotation_input, RotationInput::froude);
  EXPECT_EQ(c.drum.froude, 0.5);
  EXPECT_TRUE(c.drum.stl_file.empty());
  EXPECT_EQ(c.drum.stl_scale_to_m, 1.0);
  EXPECT_EQ(c.drum.gravity_m_s2, 9.81);

  EXPECT_EQ(c.fill.ke_per_particle_J, 1e-18);
  EXPECT_EQ(c.fill.max_time_s, 0.05);
  EXPECT_EQ(c.fill.insertion_height_fraction, 0.5);
  EXPECT_EQ(c.fill.packing_fraction_guess, 0.6);

  EXPECT_TRUE(c.granulation.enabled);
  EXPECT_EQ(c.granulation.n_granule, 100u);
  EXPECT_EQ(c.granulation.n_wet, 300u);
  EXPECT_EQ(c.granulation.disappear_threshold, 10u);
  EXPECT_EQ(c.granulation.wet_after_rotations, 0.0);

  EXPECT_EQ(c.run.rotations, 50.0);
  ASSERT_TRUE(c.run.dt_s.has_value());
  EXPECT_EQ(*c.run.dt_s, 1e-7);
  EXPECT_EQ(c.run.dt_safety, 0.2);
  EXPECT_EQ(c.run.sample_every_steps, 500u);
  EXPECT_EQ(c.run.snapshot_every_rotations, 1.0);
  EXPECT_EQ(c.run.checkpoint_every_rotations, 1.0);
  EXPECT_EQ(c.run.seed, 1u);
  EXPECT_EQ(c.run.threads, 0);
  EXPECT_EQ(c.run.skin_fraction, 0.1);
  EXPECT_EQ(c.run.sweep_substeps, 1);

  EXPECT_TRUE(c.output.vtk);
  EXPECT_EQ(c.output.vtk_format, VtkFormat::binary);
  EXPECT_TRUE(c.output.picture);
}

TEST(Config, DrumSizedFromFillLevel) {
  // 5000 particles, <d^3> = 2 alpha^2/(1+alpha) d_min^3, packing 0.6, L = d_c:
  // V_bed = R^2 A(s_f) 2R.
  const Config c = default_config();
  const double bed = 5000.0 * pi / 6.0 * (2.0 * 25.0 / 6.0) * 1e-15 / 0.6;
  const double radius = std::cbrt(bed / (2.0 * segment_ratio(0.56)));
  EXPECT_NEAR(c.drum.diameter_m, 2.0 * radius, 1e-12 * radius);
  EXPECT_GT(c.drum.diameter_m, 0.4e-3);
  EXPECT_LT(c.drum.diameter_m, 0.8e-3);
  EXPECT_NEAR(c.drum.omega_rad_s, std::sqrt(2.0 * 9.81 * 0.5 / c.drum.diameter_m), 1e-12);

  // A given length: V_bed = R^2 A(s_f) L.
  const Config l = parse("[drum]\nlength_m = 2e-3\nfill_level = 0.8\n");
  EXPECT_NEAR(l.drum.diameter_m, 2.0 * std::sqrt(bed / (segment_ratio(0.8) * 2e-3)), 1e-15);
  EXPECT_EQ(l.drum.length_m, 2e-3);
}

TEST(Config, AFillLevelThinnerThanAParticleIsRefused) {
  // s_f = 1e-9: A(s_f) = 5.9628479391050120e-14 (50-digit value; the closed form's two terms
  // cancel there and gave a negative diameter and a NaN rotation rate). The drum it asks for is
  // metres wide, its bed nanometres deep: refused, naming the smallest level that holds a
  // particle (d_max = 50 um).
  expect_error("[drum]\nfill_level = 1e-9\n",
               {"drum.fill_level = 1e-09", "thinner than its largest particle", "5e-05 m",
                "drum.fill_level >="});
  // The level the message names is admissible, a thinner one is not: the depth of the bed is
  // sqrt(s_f)-like, and the default's 5000 particles need s_f >= 0.0549.
  expect_error("[drum]\nfill_level = 0.0548\n", {"drum.fill_level >= 0.0549"});
  const Config c = parse("[drum]\nfill_level = 0.0549\n");
  const double bed = 5000.0 * pi / 6.0 * (2.0 * 25.0 / 6.0) * 1e-15 / 0.6;
  const double diameter = 2.0 * std::cbrt(bed / (2.0 * segment_ratio(0.0549)));
  EXPECT_NEAR(c.drum.diameter_m, diameter, 1e-12 * diameter);
  EXPECT_GE(0.5 * 0.0549 * diameter, 50e-6);
}

TEST(Config, FillLevelExpectedFromAGivenDiameter) {
  const Config c = parse("[drum]\ndiameter_m = 1e-3\n");
  EXPECT_EQ(c.drum.size_input, DrumSizeInput::diameter);
  EXPECT_EQ(c.drum.diameter_m, 1e-3);
  EXPECT_EQ(c.drum.length_m, 1e-3);
  const double bed = 5000.0 * pi / 6.0 * (2.0 * 25.0 / 6.0) * 1e-15 / 0.6;
  EXPECT_NEAR(segment_ratio(c.drum.fill_level) * 0.25e-6 * 1e-3, bed, 1e-9 * bed);
  EXPECT_GT(c.drum.fill_level, 0.0);
  EXPECT_LT(c.drum.fill_level, 0.56);

  expect_error("[drum]\ndiameter_m = 1e-4\n",
               {"drum.diameter_m", "do not fit", "fill.packing_fraction_guess"});
}

TEST(Config, MeanDiameterConvertsToDMin) {
  // <d> = d_min 2 alpha/(1+alpha) (docs/study.md §6).
  const Config c = parse("[particles]\nmean_diameter_m = 20e-6\nalpha = 3\n");
  EXPECT_EQ(c.particles.size_input, SizeInput::mean_diameter);
  EXPECT_EQ(c.particles.mean_diameter_m, 20e-6);
  EXPECT_DOUBLE_EQ(c.particles.d_min_m, 20e-6 * (1.0 + 3.0) / (2.0 * 3.0));
  EXPECT_DOUBLE_EQ(c.particles.d_min_m * 2.0 * 3.0 / (1.0 + 3.0), 20e-6);
  EXPECT_DOUBLE_EQ(c.particles.d_max_m, 3.0 * c.particles.d_min_m);
  EXPECT_DOUBLE_EQ(c.liquid.asperity_m, 5e-4 * c.particles.d_min_m);

  // The phase diagram's largest mean size at alpha = 5.
  const Config big = parse("[particles]\nmean_diameter_m = 1.7e-3\n");
  EXPECT_DOUBLE_EQ(big.particles.d_min_m, 1.7e-3 * 6.0 / 10.0);

  // alpha = 1 is monodisperse.
  const Config mono = parse("[particles]\nmean_diameter_m = 1e-4\nalpha = 1\n");
  EXPECT_DOUBLE_EQ(mono.particles.d_min_m, 1e-4);
  EXPECT_DOUBLE_EQ(mono.particles.d_max_m, 1e-4);

  // The three classes' own number mean: counts proportional to d^-3 (10/30/50 um: 4785/177/38).
  const Config three = parse("[particles]\ndistribution = \"three_classes\"\n");
  const double w[3] = {1.0 / 1e3, 1.0 / 27e3, 1.0 / 125e3};
  const double mean = 1e-6 * (w[0] * 10 + w[1] * 30 + w[2] * 50) / (w[0] + w[1] + w[2]);
  EXPECT_DOUBLE_EQ(three.particles.mean_diameter_m, mean);
  const Config back = parse("[particles]\ndistribution = \"three_classes\"\nmean_diameter_m = " +
                            fmt::format("{}", mean) + "\n");
  EXPECT_NEAR(back.particles.d_min_m, 10e-6, 1e-12);
}

TEST(Config, OmegaFromFroude) {
  // Fr = omega^2 d_c/(2g) (docs/study.md §5).
  const Config c = parse("[drum]\ndiameter_m = 0.01\nfroude = 0.3\ngravity_m_s2 = 9.8\n");
  EXPECT_EQ(c.drum.rotation_input, RotationInput::froude);
  EXPECT_DOUBLE_EQ(c.drum.omega_rad_s, std::sqrt(2.0 * 9.8 * 0.3 / 0.01));
  EXPECT_DOUBLE_EQ(c.drum.omega_rad_s * c.drum.omega_rad_s * 0.01 / (2.0 * 9.8), 0.3);

  const Config w = parse("[drum]\ndiameter_m = 0.01\nomega_rad_s = 20\n");
  EXPECT_EQ(w.drum.rotation_input, RotationInput::omega);
  EXPECT_EQ(w.drum.omega_rad_s, 20.0);
  EXPECT_DOUBLE_EQ(w.drum.froude, 400.0 * 0.01 / (2.0 * 9.81));
}

TEST(Config, WallParametersFollowTheParticleValues) {
  const Config c = parse("[contact]\nfriction = 0.3\nk_n_N_m = 200\n");
  EXPECT_EQ(c.contact.wall.friction, 0.3);
  EXPECT_EQ(c.contact.wall.k_n_N_m, 200.0);
  const Config w = parse("[contact]\nfriction = 0.3\n[contact.wall]\nfriction = 0.9\n");
  EXPECT_EQ(w.contact.particle.friction, 0.3);
  EXPECT_EQ(w.contact.wall.friction, 0.9);
  EXPECT_EQ(w.contact.wall.k_t_N_m, 80.0);
}

TEST(Config, IntegerAcceptedWhereAFloatIsExpected) {
  const Config c = parse("[particles]\ndensity_kg_m3 = 2500\nalpha = 2\n");
  EXPECT_EQ(c.particles.density_kg_m3, 2500.0);
  EXPECT_EQ(c.particles.alpha, 2.0);
}

TEST(Config, TimeStepAuto) {
  const Config c = parse("[run]\ndt_s = \"auto\"\ndt_safety = 0.1\n");
  EXPECT_FALSE(c.run.dt_s.has_value());
  EXPECT_EQ(c.run.dt_safety, 0.1);
  EXPECT_NE(to_toml(c).find("dt_s = \"auto\""), std::string::npos);
  EXPECT_EQ(to_json(c)["run"]["dt_s"], "auto");
  EXPECT_EQ(parse(to_toml(c)), c);
  EXPECT_EQ(*parse("[run]\ndt_s = 2e-8\n").run.dt_s, 2e-8);

  expect_error("[run]\ndt_s = \"fast\"\n", {"run.dt_s", "\"fast\"", "\"auto\""});
  expect_error("[run]\ndt_s = -1e-7\n", {"run.dt_s", "> 0"});
  expect_error("[run]\ndt_s = true\n", {"run.dt_s", "wrong type", "\"auto\""});
  expect_error("[run]\ndt_safety = 1.0\n", {"run.dt_safety", "(0, 1)"});
}

TEST(ConfigErrors, UnknownKeyWithSuggestion) {
  expect_error("[drum]\ndiamter_m = 0.01\n",
               {"test.toml:2:", "unknown key 'drum.diamter_m'", "did you mean 'drum.diameter_m'?"});
  // A key in the wrong section points to where it belongs.
  expect_error("friction = 0.3\n", {"unknown key 'friction'", "'contact.friction'"});
  expect_error("[drum]\nseed = 3\n", {"unknown key 'drum.seed'", "'particles.seed'", "'run.seed'"});
  expect_error("\"drum.froude\" = 0.3\n", {"unknown key 'drum.froude'", "quoted"});
  expect_error("[contact.wall]\nfrction = 0.3\n",
               {"unknown key 'contact.wall.frction'", "'contact.wall.friction'"});
}

TEST(ConfigErrors, UnknownSection) {
  expect_error("[dum]\ndiameter_m = 0.01\n",
               {"test.toml:1:", "unknown section 'dum'", "did you mean 'drum'?"});
  expect_error("[contact.wal]\nfriction = 0.3\n",
               {"unknown section 'contact.wal'", "'contact.wall'"});
  expect_error("drum = 5\n", {"'drum' must be a section", "integer 5"});
}

TEST(ConfigErrors, WrongType) {
  expect_error("[drum]\nfroude = \"fast\"\n",
               {"test.toml:2:", "drum.froude", "wrong type", "a number", "string \"fast\""});
  expect_error("[particles]\ncount = 5000.5\n", {"particles.count", "an integer", "float 5000.5"});
  expect_error("[output]\nvtk = 1\n", {"output.vtk", "a boolean", "integer 1"});
  expect_error("[liquid]\ndistribution = 1\n", {"liquid.distribution", "'global', 'local'"});
  expect_error("[drum]\nstl_file = 3\n", {"drum.stl_file", "a string"});
  expect_error("[drum.froude]\nx = 1\n", {"drum.froude", "wrong type", "a table"});
}

TEST(ConfigErrors, OutOfRange) {
  expect_error("[liquid]\ncontact_angle_deg = 90\n",
               {"test.toml:2:", "liquid.contact_angle_deg = 90", "[0, 90)", "deg"});
  expect_error("[particles]\nd_min_m = -1e-5\n", {"particles.d_min_m = -1e-05", "> 0 m"});
  expect_error("[particles]\nalpha = 0.5\n", {"particles.alpha = 0.5", ">= 1"});
  expect_error("[particles]\ncount = 0\n", {"particles.count = 0", "[1,"});
  expect_error("[drum]\nn_facets = 2\n", {"drum.n_facets = 2", "[3,"});
  expect_error("[contact]\nfriction = -0.1\n", {"contact.friction = -0.1", ">= 0"});
  expect_error("[contact.wall]\nfriction = -0.1\n", {"contact.wall.friction = -0.1", ">= 0"});
  expect_error("[liquid]\nviscosity_Pa_s = -1\n", {"liquid.viscosity_Pa_s", ">= 0 Pa s"});
  expect_error("[drum]\nfroude = nan\n", {"drum.froude = nan", "> 0"});
  expect_error("[run]\nrotations = 0\n", {"run.rotations = 0", "> 0"});
  expect_error("[liquid]\ndistribution = \"globall\"\n",
               {"liquid.distribution = \"globall\"", "one of 'global', 'local'"});
  expect_error("[liquid]\ncapillary_law = \"laplace\"\n", {"'richefeu', 'willett'"});
  expect_error("[output]\nvtk_format = \"vtk\"\n",
               {"output.vtk_format", "'binary', 'binary_zlib', 'ascii'"});
  expect_error("[granulation]\nn_wet = 50\n",
               {"granulation.n_wet = 50", "granulation.n_granule = 100"});
  expect_error("[particles]\ncount = 200\n", {"granulation.n_wet = 300", "particles.count = 200"});
  expect_error("[liquid]\nasperity_m = 1e-3\n", {"liquid.asperity_m", "particles.d_min_m"});
  expect_error("[run]\nsweep_substeps = 2\n", {"run.sweep_substeps = 2", "odd"});
  expect_error("[run]\nsweep_substeps = 0\n", {"run.sweep_substeps = 0", "[1,"});
  // Dry-only runs may have fewer particles than n_wet.
  EXPECT_NO_THROW(parse("[particles]\ncount = 200\n[granulation]\nenabled = false\n"));
}

TEST(ConfigErrors, BothDMinAndMeanDiameter) {
  expect_error("[particles]\nd_min_m = 1e-5\nmean_diameter_m = 2e-5\n",
               {"test.toml:3:", "particles.d_min_m", "particles.mean_diameter_m", "only one"});
}

TEST(ConfigErrors, BothFroudeAndOmega) {
  expect_error("[drum]\nfroude = 0.5\nomega_rad_s = 10\n",
               {"drum.froude", "drum.omega_rad_s", "only one"});
  expect_error("[drum]\ndiameter_m = 0.01\nfill_level = 0.5\n",
               {"drum.diameter_m", "drum.fill_level", "only one"});
}

TEST(ConfigErrors, StlNeedsADiameter) {
  expect_error("[drum]\nstl_file = \"lifters.stl\"\n", {"drum.stl_file", "drum.diameter_m"});
  EXPECT_NO_THROW(parse("[drum]\nstl_file = \"lifters.stl\"\ndiameter_m = 0.01\n"));
}

TEST(ConfigErrors, SyntaxErrorGivesLineAndColumn) {
  const std::string message = error_of("[drum]\nfroude = = 1\n");
  EXPECT_NE(message.find("test.toml:2:"), std::string::npos) << message;
  EXPECT_NE(message.find("syntax error"), std::string::npos) << message;
}

TEST(ConfigErrors, EveryProblemIsListed) {
  const std::string message =
      error_of("[drum]\nfroude = -1\n[run]\nthreads = -2\n[output]\nvtk = \"yes\"\n");
  EXPECT_NE(message.find("3 problems"), std::string::npos) << message;
  EXPECT_NE(message.find("drum.froude"), std::string::npos) << message;
  EXPECT_NE(message.find("run.threads"), std::string::npos) << message;
  EXPECT_NE(message.find("output.vtk"), std::string::npos) << message;
}

TEST(ConfigOverrides, NumberStringBoolNested) {
  const Config c = parse("[drum]\nfroude = 0.5\n",
                         {"drum.froude=0.3", "liquid.distribution=local",
                          "liquid.capillary_law=\"willett\"", "output.vtk=false",
                          "contact.wall.friction=0.3", "particles.count = 6000", "run.dt_s=auto"});
  EXPECT_EQ(c.drum.froude, 0.3);
  EXPECT_EQ(c.liquid.distribution, LiquidDistribution::local);
  EXPECT_EQ(c.liquid.capillary_law, CapillaryLaw::willett);
  EXPECT_FALSE(c.output.vtk);
  EXPECT_EQ(c.contact.wall.friction, 0.3);
  EXPECT_EQ(c.contact.particle.friction, 0.5);
  EXPECT_EQ(c.particles.count, 6000u);
  EXPECT_FALSE(c.run.dt_s.has_value());
}

TEST(ConfigOverrides, ParticleOverrideCarriesTheWall) {
  const Config c = parse("", {"contact.friction=0.2"});
  EXPECT_EQ(c.contact.wall.friction, 0.2);
}

TEST(ConfigOverrides, ReplaceTheExclusiveAlternativeOfTheFile) {
  const Config c = parse("[particles]\nd_min_m = 1e-5\n[drum]\nfroude = 0.5\n",
                         {"particles.mean_diameter_m=1e-4", "drum.omega_rad_s=30"});
  EXPECT_EQ(c.particles.size_input, SizeInput::mean_diameter);
  EXPECT_EQ(c.particles.mean_diameter_m, 1e-4);
  EXPECT_EQ(c.drum.rotation_input, RotationInput::omega);
  expect_error("", {"drum.froude", "drum.omega_rad_s", "only one"},
               {"drum.froude=0.4", "drum.omega_rad_s=30"});
}

TEST(ConfigOverrides, Errors) {
  expect_error("", {"override 'drum.frude=0.3'", "unknown key 'drum.frude'", "'drum.froude'"},
               {"drum.frude=0.3"});
  expect_error("", {"override 'particles.count=many'", "particles.count", "string \"many\""},
               {"particles.count=many"});
  expect_error("", {"override 'contact.wall=3'", "section"}, {"contact.wall=3"});
  expect_error("", {"'drum.froude'", "section.key=value"}, {"drum.froude"});
  expect_error("", {"override 'liquid.contact_angle_deg=95'", "[0, 90)"},
               {"liquid.contact_angle_deg=95"});
}

TEST(ConfigRoundTrip, DefaultsAndEveryAlternative) {
  const Config d = default_config();
  EXPECT_EQ(parse_config(to_toml(d), "resolved.toml"), d);

  const Config c = parse(R"(
[particles]
count = 1234
mean_diameter_m = 3.3e-5
alpha = 2.7
distribution = "three_classes"
seed = 99
[contact]
k_n_N_m = 123.4
friction = 0.1
rolling_friction = 0.01
[contact.wall]
friction = 0.7
gamma_n_Ns_m = 0
[liquid]
surface_tension_N_m = 0.021
viscosity_Pa_s = 0.06
asperity_m = 1.234e-8
distribution = "local"
capillary_law = "willett"
coulomb_includes_capillary = true
[drum]
diameter_m = 0.0031
length_m = 0.0017
omega_rad_s = 31.7
n_facets = 7
stl_file = "C:\\drums\\a \"lifter\".stl"
stl_scale_to_m = 0.001
[fill]
ke_per_particle_J = 3e-17
[granulation]
enabled = false
n_granule = 50
n_wet = 150
disappear_threshold = 0
wet_after_rotations = 2.5
[run]
rotations = 3.3
dt_s = "auto"
sample_every_steps = 7
snapshot_every_rotations = 0
threads = 4
[output]
picture = false
vtk_format = "binary_zlib"
)");
  const std::string text = to_toml(c);
  EXPECT_EQ(parse_config(text, "resolved.toml"), c) << text;
  EXPECT_EQ(c.drum.stl_file, "C:\\drums\\a \"lifter\".stl");

  const Config sized = parse("[drum]\nfill_level = 0.9\nlength_m = 1e-3\n");
  EXPECT_EQ(parse(to_toml(sized)), sized);
}

TEST(ConfigRoundTrip, EveryKeyIsWritten) {
  const std::string text = to_toml(default_config());
  for (const auto key : config_keys()) {
    const auto leaf = key.substr(key.rfind('.') + 1);
    EXPECT_NE(text.find(std::string(leaf) + " = "), std::string::npos) << key;
  }
}

TEST(ConfigDocs, ExampleFileIsTheDefaults) {
  // docs/config.md's complete example lists every default: keep it honest.
  std::ifstream in(std::filesystem::path(GRANUDRUM_SOURCE_DIR) / "docs" / "config.md");
  ASSERT_TRUE(in) << "docs/config.md not found";
  std::string doc((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto start = doc.find("```toml\n");
  ASSERT_NE(start, std::string::npos);
  const auto end = doc.find("```", start + 8);
  ASSERT_NE(end, std::string::npos);
  EXPECT_EQ(parse_config(doc.substr(start + 8, end - start - 8), "docs/config.md"),
            default_config());
}

TEST(ConfigJson, HoldsResolvedValues) {
  const Config c = default_config();
  const auto j = to_json(c);
  EXPECT_EQ(j["particles"]["count"], 5000);
  EXPECT_EQ(j["particles"]["distribution"], "volume_uniform");
  EXPECT_EQ(j["drum"]["omega_rad_s"].get<double>(), c.drum.omega_rad_s);
  EXPECT_EQ(j["drum"]["diameter_m"].get<double>(), c.drum.diameter_m);
  EXPECT_EQ(j["contact"]["wall"]["friction"].get<double>(), 0.5);
  EXPECT_EQ(j["liquid"]["distribution"], "global");
  EXPECT_EQ(j["run"]["dt_s"].get<double>(), 1e-7);
  EXPECT_EQ(j["output"]["vtk_format"], "binary");
}

TEST(ConfigFile, LoadWithOverridesAndRelativeStl) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("granudrum_test_config_" +
                    std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
  std::filesystem::create_directories(dir);
  const auto path = dir / "run.toml";
  {
    std::ofstream out(path);
    out << "[drum]\ndiameter_m = 0.01\nstl_file = \"meshes/lifters.stl\"\n";
  }
  const std::vector<std::string> overrides = {"drum.froude=0.25"};
  const Config c = load_config(path, overrides);
  EXPECT_EQ(c.drum.froude, 0.25);
  const std::filesystem::path stl(c.drum.stl_file);
  EXPECT_TRUE(stl.is_absolute());
  EXPECT_EQ(stl, std::filesystem::absolute(dir / "meshes" / "lifters.stl").lexically_normal());

  {
    std::ofstream out(path);
    out << "[drum]\nfroude = \"x\"\n";
  }
  try {
    load_config(path, {});
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path.string() + ":2:"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
  EXPECT_THROW(load_config(dir / "missing.toml", {}), Error);
}

} // namespace
} // namespace granudrum

namespace granudrum {
namespace {

TEST(ConfigText, NonAsciiIsRefusedOutsideCommentsOnly) {
  // UTF-8 anywhere in a comment is fine, including a '#' inside a string that is not a comment.
  EXPECT_NO_THROW(check_toml_text(
      "# d = 10 \xc2\xb5m\n[particles]\nd_min_m = 10e-6 # 10 \xc2\xb5m\n", "a.toml"));
  EXPECT_NO_THROW(check_toml_text("s = \"a # b\"\nt = '''x\ny'''\n", "a.toml"));
  // A micro sign after a number (fuzz/crashers/config/toml-unreachable-micro-sign.toml).
  try {
    check_toml_text("[particles]\nd_min_m = 10\xc2\xb5m\n", "a.toml");
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("a.toml:2:13"), std::string::npos) << m;
    EXPECT_NE(m.find("U+00B5"), std::string::npos) << m;
  }
  // Inside strings of every kind, and after a line-ending backslash in a multi-line string.
  EXPECT_THROW(check_toml_text("s = \"\xc2\xa7\"\n", "a.toml"), Error);
  EXPECT_THROW(check_toml_text("s = 'x\xc2\xa7'\n", "a.toml"), Error);
  EXPECT_THROW(check_toml_text("s = \"\"\"\\\n\xc2\xa7\"\"\"\n", "a.toml"), Error);
  EXPECT_THROW(check_toml_text("s = '''\n\xe2\x80\x83'''\n", "a.toml"), Error);
  // An escape does not hide the character after it; an escaped quote does not end the string.
  EXPECT_THROW(check_toml_text("s = \"\\\xc2\xa7\"\n", "a.toml"), Error);
  EXPECT_NO_THROW(check_toml_text("s = \"a \\\" # b\" # \xc2\xa7\n", "a.toml"));
  // A '#' inside a string does not open a comment, so what follows on the line is still checked.
  EXPECT_THROW(check_toml_text("s = \"#\" \xc2\xa0\n", "a.toml"), Error);
  // The whole reader refuses it too, as does a --set value.
  EXPECT_THROW(parse_config("[particles]\nd_min_m = 10\xc2\xb5m\n", "a.toml"), Error);
  EXPECT_THROW(
      parse_config("", "a.toml", std::vector<std::string>{"particles.d_min_m=10\xc2\xb5m"}), Error);
}

} // namespace
} // namespace granudrum
