// Config: the run configuration, parsed once from TOML into typed structs with every value
// checked for its unit and range; defaults are the study's table (docs/study.md §9), derived values
// are computed here and nowhere else. docs/config.md describes every key.
#pragma once

#include "granudrum/io/vtk_writer.hpp"
#include "granudrum/particles/size_distribution.hpp"

#include <nlohmann/json_fwd.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace granudrum {

/// Which of particles.d_min_m / particles.mean_diameter_m the user gave.
enum class SizeInput { d_min, mean_diameter };

/// liquid.distribution: how bridge volumes share the liquid (docs/study.md §3).
enum class LiquidDistribution { global, local };

/// liquid.capillary_law.
enum class CapillaryLaw {
  richefeu, ///< f_c = -kappa R exp(-delta_n/lambda), docs/study.md §3
  willett,
};

/// granulation.mode: what the granulation experiment wets and follows.
enum class GranulationMode {
  seed,       ///< the study's seed granule among free wet particles (docs/study.md §7)
  population, ///< random wet particles, every granule and its events (docs/population.md)
};

/// Which of drum.diameter_m / drum.fill_level sizes the drum.
enum class DrumSizeInput { diameter, fill_level };

/// Which of drum.froude / drum.omega_rad_s sets the rotation.
enum class RotationInput { froude, omega };

/// [particles]: the particle set (docs/study.md §1, 6).
struct ParticlesConfig {
  std::size_t count = 5000;      ///< N_p, >= 1
  double density_kg_m3 = 3500.0; ///< rho, > 0
  SizeInput size_input = SizeInput::d_min;
  /// d_min (m): given, or derived from mean_diameter_m.
  double d_min_m = 10e-6;
  /// <d> (m), the number-mean diameter of `distribution`: given, or derived from d_min_m.
  double mean_diameter_m = 0.0;
  double d_max_m = 0.0; ///< derived: alpha d_min
  double alpha = 5.0;   ///< size ratio d_max/d_min, >= 1
  /// particles.distribution: "volume_uniform" (number density ~ d^-3 on [d_min, d_max]) or
  /// "three_classes" (d_min, (d_min + d_max)/2, d_max holding equal total volumes).
  SizeDistributionKind distribution = SizeDistributionKind::VolumeUniform;
  std::uint64_t seed = 1; ///< seed of the size sampling and the insertion positions

  bool operator==(const ParticlesConfig&) const = default;
};

/// One contact law's parameters (docs/study.md §2), for particle pairs or for particle-wall pairs.
struct ContactLawConfig {
  double k_n_N_m = 100.0;        ///< k_n, > 0
  double k_t_N_m = 80.0;         ///< k_t, >= 0
  double gamma_n_Ns_m = 5e-5;    ///< gamma_n, >= 0
  double gamma_t_Ns_m = 5e-5;    ///< gamma_t, >= 0
  double friction = 0.5;         ///< mu, >= 0
  double rolling_friction = 0.0; ///< rolling resistance coefficient, >= 0; 0 = off (the study)

  bool operator==(const ContactLawConfig&) const = default;
};

/// [contact] and [contact.wall]: a wall key the user leaves out takes the particle value.
struct ContactConfig {
  ContactLawConfig particle;
  ContactLawConfig wall;

  bool operator==(const ContactConfig&) const = default;
};

/// [liquid]: liquid bridges between wet particles (docs/study.md §3).
struct LiquidConfig {
  double surface_tension_N_m = 0.072; ///< gamma_s, >= 0
  double contact_angle_deg = 4.0;     ///< theta, in [0, 90)
  double viscosity_Pa_s = 1e-3;       ///< eta, >= 0
  double liquid_content = 0.09;       ///< w = V_l/V_g of a wet particle, >= 0
  LiquidDistribution distribution = LiquidDistribution::global;
  CapillaryLaw capillary_law = CapillaryLaw::richefeu;
  double asperity_m = 0.0; ///< delta_n0 (m): given, or derived 5e-4 d_min
  /// Whether the Coulomb cap uses f_n + |f_c| instead of f_n alone (the study: f_n alone).
  bool coulomb_includes_capillary = false;

  double contact_angle_rad() const;

  bool operator==(const LiquidConfig&) const = default;
};

/// [drum]: the rotating drum (docs/study.md §5).
struct DrumConfig {
  DrumSizeInput size_input = DrumSizeInput::fill_level;
  /// d_c (m): given, or derived from particles, fill_level and fill.packing_fraction_guess.
  double diameter_m = 0.0;
  /// s_f = 2h/d_c: the target when it sizes the drum, otherwise the level expected from
  /// fill.packing_fraction_guess (the level reached is measured after the fill).
  double fill_level = 0.56;
  double length_m = 0.0; ///< L (m): given, or derived = d_c
  std::size_t n_facets = 96;
  RotationInput rotation_input = RotationInput::froude;
  double froude = 0.5;      ///< Fr = omega^2 d_c/(2g): given, or derived from omega_rad_s
  double omega_rad_s = 0.0; ///< omega: given, or derived sqrt(2 g Fr/d_c)
  std::string stl_file;     ///< empty: the built-in faceted cylinder
  double stl_scale_to_m = 1.0;
  double gravity_m_s2 = 9.81; ///< |g|, perpendicular to the axis

  bool operator==(const DrumConfig&) const = default;
};

/// [fill]: pouring the dry particles and letting the bed settle (docs/study.md §5).
struct FillConfig {
  /// The bed is at rest when the mean kinetic energy per particle falls below this (J).
  double ke_per_particle_J = 1e-18;
  double max_time_s = 0.05;               ///< the fill stops here even if not settled
  double insertion_height_fraction = 0.5; ///< upper fraction of the drum height used for insertion
  double packing_fraction_guess = 0.6;    ///< solid fraction of the bed, sizes the drum from s_f

  bool operator==(const FillConfig&) const = default;
};

/// [granulation]: the wetting and the granule measurement (docs/study.md §7).
struct GranulationConfig {
  bool enabled = true;
  GranulationMode mode = GranulationMode::seed;
  std::size_t n_granule = 100;          ///< N_g0
  std::size_t n_wet = 300;              ///< N_w, >= N_g0
  std::size_t disappear_threshold = 10; ///< the granule is gone at this size
  double wet_after_rotations = 0.0;     ///< 0: wet the settled bed before the drum turns
  double wet_fraction = 0.06;           ///< population: fraction of particles wetted at random
  std::size_t min_granule_size = 10;    ///< population: particles of the smallest granule

  bool operator==(const GranulationConfig&) const = default;
};

/// [spray]: liquid sprayed onto a band of the free surface during a run (docs/population.md).
struct SprayConfig {
  double rate_m3_s = 0.0;            ///< liquid reaching the bed per second; 0: no spray
  double x_over_radius = 0.0;        ///< centre of the band across the drum, x / R
  double width_over_radius = 0.4;    ///< width of the band across the drum over R
  double axial_start_fraction = 0.0; ///< the band along the axis from z = this L ...
  double axial_end_fraction = 1.0;   ///< ... to z = this L
  double start_rotations = 0.0;      ///< N_r at which the spray starts
  double stop_rotations = 0.0;       ///< N_r at which it stops; 0: at the end of the run
  double droplet_volume_m3 = 0.0;    ///< the liquid lands as droplets of this; 0: as a film

  bool operator==(const SprayConfig&) const = default;
};

/// [drip]: drops of liquid falling onto the free surface during a run (docs/population.md).
struct DripConfig {
  std::size_t drops = 0;           ///< drops in all; 0: no dripping
  double drop_volume_m3 = 1e-12;   ///< volume of one drop
  double start_rotations = 0.0;    ///< N_r of the first drop
  double interval_rotations = 0.1; ///< rotations between two drops
  double x_over_radius = 0.0;      ///< landing point across the drum, x / R
  double axial_fraction = 0.5;     ///< landing point along the axis, z / L

  bool operator==(const DripConfig&) const = default;
};

/// [run]: the time stepping and the periodic operations.
struct RunConfig {
  double rotations = 50.0;           ///< length of the run in drum rotations N_r
  std::optional<double> dt_s = 1e-7; ///< nullopt: "auto", chosen from the stiffest spring
  double dt_safety = 0.2;            ///< fraction of the Verlet limit used by "auto"
  std::size_t sample_every_steps = 500;
  double snapshot_every_rotations = 1.0;   ///< 0: no snapshots
  double checkpoint_every_rotations = 1.0; ///< 0: no checkpoints
  std::uint64_t seed = 1;                  ///< seed of the wetting draw and other run randomness
  int threads = 0;                         ///< 0: all hardware threads
  double skin_fraction = 0.1;              ///< neighbour-list skin as a fraction of d_min
  int sweep_substeps = 1; ///< odd: substeps of the sweep's kick-damp-kick window (docs/models.md)

  bool operator==(const RunConfig&) const = default;
};

/// [output]: optional outputs.
struct OutputConfig {
  bool vtk = true;
  /// How the .vtu snapshots store their arrays: "binary" (raw appended), "binary_zlib" or
  /// "ascii" (docs/outputs.md).
  VtkFormat vtk_format = VtkFormat::binary;
  bool picture = true;

  bool operator==(const OutputConfig&) const = default;
};

/// The fully resolved run configuration.
struct Config {
  ParticlesConfig particles;
  ContactConfig contact;
  LiquidConfig liquid;
  DrumConfig drum;
  FillConfig fill;
  GranulationConfig granulation;
  SprayConfig spray;
  DripConfig drip;
  RunConfig run;
  OutputConfig output;

  bool operator==(const Config&) const = default;
};

/// Refuses TOML text with a non-ASCII character outside a comment, naming its line, column and
/// code point: granudrum's keys and values are ASCII, and toml++ 3.3 reaches undefined behaviour
/// on some non-ASCII characters where it looks for whitespace (fuzz/crashers/config/). Comments
/// may hold any UTF-8. Called by every TOML reader before toml++ sees the text.
void check_toml_text(std::string_view toml_text, std::string_view source_name);

/// Parses and checks a TOML document; `source_name` prefixes every message. Each override is
/// "section.key=value" (value read as a TOML value; a bare word is a string) and is applied to
/// the document before it is checked. Throws granudrum::Error listing every problem found.
Config parse_config(std::string_view toml_text, std::string_view source_name,
                    std::span<const std::string> overrides = {});

/// Reads and parses a file; a relative drum.stl_file is taken relative to the file's folder.
Config load_config(const std::filesystem::path& path, std::span<const std::string> overrides);

/// The configuration with every default: parse_config of an empty document.
Config default_config();

/// The resolved configuration as TOML: every key, with the derived values and the keys that
/// follow another key written as comments, so that parse_config(to_toml(c)) == c.
std::string to_toml(const Config& config);

/// Every value, derived ones included, for result files.
nlohmann::json to_json(const Config& config);

/// Every key the configuration accepts, as full dotted paths ("contact.wall.friction").
std::span<const std::string_view> config_keys();

/// The configuration keyword of each choice ("volume_uniform", "global", "richefeu", ...).
std::string_view to_string(SizeDistributionKind value);
std::string_view to_string(LiquidDistribution value);
std::string_view to_string(CapillaryLaw value);
std::string_view to_string(GranulationMode value);
std::string_view to_string(VtkFormat value);

} // namespace granudrum
