// The configuration schema, written once: one table per section (key, member, range, unit, doc
// line), from which config.cpp reads and checks, the writers write, and docs/config.md is checked.
#pragma once

#include "granudrum/io/config.hpp"

#include <nlohmann/json_fwd.hpp>

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

namespace granudrum::schema {

inline constexpr double inf = std::numeric_limits<double>::infinity();

/// The interval a number must lie in.
struct Range {
  double lo = -inf;
  bool lo_inclusive = true;
  double hi = inf;
  bool hi_inclusive = true;

  constexpr bool contains(double v) const {
    const bool above = lo_inclusive ? v >= lo : v > lo;
    const bool below = hi_inclusive ? v <= hi : v < hi;
    return above && below;
  }
  /// As the messages write it: "in [0, 90)", "> 0", ">= 1".
  std::string describe() const;
  /// As docs/config.md writes it: "[0, 90)", "> 0", "≥ 1", "(−1, 1)".
  std::string describe_for_docs() const;
};

inline constexpr Range positive{0.0, false};
inline constexpr Range non_negative{0.0, true};
inline constexpr Range at_least_one{1.0, true};
inline constexpr Range open_unit{0.0, false, 1.0, false};
inline constexpr Range unit_fraction{0.0, false, 1.0, true};
inline constexpr Range closed_unit{0.0, true, 1.0, true};
inline constexpr Range across_drum{-1.0, false, 1.0, false};

// Particle ids are 32-bit with one value reserved as invalid.
inline constexpr std::int64_t max_particle_count = 4'294'967'294;
inline constexpr std::int64_t max_count = std::numeric_limits<std::int64_t>::max();

/// The keywords of a string-valued key and the value each one stands for.
template <class E>
using Choices = std::span<const std::pair<std::string_view, E>>;

inline constexpr std::array<std::pair<std::string_view, SizeDistributionKind>, 2>
    size_distribution_names = {{
        {"volume_uniform", SizeDistributionKind::VolumeUniform},
        {"three_classes", SizeDistributionKind::ThreeClasses},
    }};
inline constexpr std::array<std::pair<std::string_view, LiquidDistribution>, 2>
    liquid_distribution_names = {{
        {"global", LiquidDistribution::global},
        {"local", LiquidDistribution::local},
    }};
inline constexpr std::array<std::pair<std::string_view, CapillaryLaw>, 2> capillary_law_names = {{
    {"richefeu", CapillaryLaw::richefeu},
    {"willett", CapillaryLaw::willett},
}};
inline constexpr std::array<std::pair<std::string_view, GranulationMode>, 2>
    granulation_mode_names = {{
        {"seed", GranulationMode::seed},
        {"population", GranulationMode::population},
    }};
inline constexpr std::array<std::pair<std::string_view, VtkFormat>, 3> vtk_format_names = {{
    {"binary", VtkFormat::binary},
    {"binary_zlib", VtkFormat::binary_zlib},
    {"ascii", VtkFormat::ascii},
}};

template <class E>
constexpr Choices<E> choices_of() {
  if constexpr (std::is_same_v<E, SizeDistributionKind>) {
    return size_distribution_names;
  } else if constexpr (std::is_same_v<E, LiquidDistribution>) {
    return liquid_distribution_names;
  } else if constexpr (std::is_same_v<E, CapillaryLaw>) {
    return capillary_law_names;
  } else if constexpr (std::is_same_v<E, GranulationMode>) {
    return granulation_mode_names;
  } else {
    static_assert(std::is_same_v<E, VtkFormat>, "an enum without its keywords");
    return vtk_format_names;
  }
}

/// What docs/config.md shows of a key beyond what the schema computes (unit, range, default).
struct FieldDoc {
  std::string_view meaning;           ///< the "meaning" cell, markdown
  std::string_view symbol = {};       ///< the "symbol" cell
  std::string_view default_text = {}; ///< the "default" cell of a default that follows other keys
  std::string_view unit = {};         ///< the "unit" cell where it is not the message unit
};

class TomlWriter;
/// Writes a key whose TOML lines are not "key = value" (a pair, a derived comment).
using TomlLines = void (*)(TomlWriter&, const Config&);

/// One key: its TOML name, its member of the section's struct S and what its value may be.
/// Members of type double and std::optional<double> (a number or "auto") use `range` and `unit`;
/// integer members use [lo, hi]; bool, std::string and enum members are checked by type alone.
template <class S, class T>
struct Field {
  std::string_view key;
  T S::*member;
  FieldDoc doc;
  Range range = {};
  std::string_view unit = {}; ///< as the messages write it: "kg/m^3", "N s/m"
  std::int64_t lo = 0;
  std::int64_t hi = 0;
  TomlLines toml = nullptr;       ///< nullptr: "key = value"
  std::string_view excludes = {}; ///< the other key of a pair, in the same section
  std::string_view exclusive_hint = {};

  /// Written by `lines` instead of "key = value".
  constexpr Field written_by(TomlLines lines) const {
    Field f = *this;
    f.toml = lines;
    return f;
  }
  /// At most one of this key and `other` may be given; checked before this key is read.
  constexpr Field excluding(std::string_view other, std::string_view hint) const {
    Field f = *this;
    f.excludes = other;
    f.exclusive_hint = hint;
    return f;
  }
};

template <class S>
constexpr Field<S, double> number(std::string_view key, double S::*member, Range range,
                                  std::string_view unit, FieldDoc doc) {
  return {.key = key, .member = member, .doc = doc, .range = range, .unit = unit};
}

/// An integer key; `unit` appears in docs/config.md only (the messages name none).
template <class S, class T>
constexpr Field<S, T> integer(std::string_view key, T S::*member, std::int64_t lo, std::int64_t hi,
                              FieldDoc doc, std::string_view unit = {}) {
  return {.key = key, .member = member, .doc = doc, .unit = unit, .lo = lo, .hi = hi};
}

/// A bool, string or enum key, or run.dt_s (a number > 0 s or "auto").
template <class S, class T>
constexpr Field<S, T> plain(std::string_view key, T S::*member, FieldDoc doc,
                            std::string_view unit = {}) {
  return {.key = key, .member = member, .doc = doc, .range = positive, .unit = unit};
}

// The keys whose TOML lines follow other keys (config_schema.cpp).
void write_particle_size(TomlWriter& w, const Config& c);
void write_alpha(TomlWriter& w, const Config& c);
void write_asperity(TomlWriter& w, const Config& c);
void write_drum_size(TomlWriter& w, const Config& c);
void write_drum_length(TomlWriter& w, const Config& c);
void write_rotation(TomlWriter& w, const Config& c);
/// The second key of a pair: written with the first.
inline void written_with_its_pair(TomlWriter&, const Config&) {}

// The tables, one per section in file order; each row's order is the order of reading and of
// writing. Short aliases of the section structs keep the member pointers on one line.
using P = ParticlesConfig;
inline constexpr auto particles_fields = std::tuple{
    integer("count", &P::count, 1, max_particle_count, {"number of particles", "N_p"}),
    number("density_kg_m3", &P::density_kg_m3, positive, "kg/m^3", {"particle density", "ρ"}),
    number("d_min_m", &P::d_min_m, positive, "m", {"smallest diameter", "d_min"})
        .excluding("mean_diameter_m", "the number-mean <d> sets d_min = <d>(1+alpha)/(2 alpha)")
        .written_by(write_particle_size),
    number("mean_diameter_m", &P::mean_diameter_m, positive, "m",
           {"number-mean diameter; sets `d_min`", "⟨d⟩", "(derived)"})
        .written_by(written_with_its_pair),
    number("alpha", &P::alpha, at_least_one, "", {"size ratio d_max/d_min; 1 = monodisperse", "α"})
        .written_by(write_alpha),
    plain("distribution", &P::distribution,
          {"`\"volume_uniform\"` or `\"three_classes\"`", "docs/study.md §6"}),
    integer("seed", &P::seed, 0, max_count,
            {"seed of the size draw and of the insertion positions"}),
};

// [contact] and [contact.wall]: the same keys; a wall key left out follows the particle one.
using L = ContactLawConfig;
inline constexpr auto contact_fields = std::tuple{
    number("k_n_N_m", &L::k_n_N_m, positive, "N/m", {"normal stiffness", "k_n"}),
    number("k_t_N_m", &L::k_t_N_m, non_negative, "N/m", {"tangential stiffness", "k_t"}),
    number("gamma_n_Ns_m", &L::gamma_n_Ns_m, non_negative, "N s/m",
           {"normal damping coefficient", "γ_n"}),
    number("gamma_t_Ns_m", &L::gamma_t_Ns_m, non_negative, "N s/m",
           {"tangential damping coefficient", "γ_t"}),
    number("friction", &L::friction, non_negative, "", {"Coulomb friction coefficient", "μ"}),
    number("rolling_friction", &L::rolling_friction, non_negative, "",
           {"rolling resistance coefficient; 0 = off (the study)"}),
};

using Q = LiquidConfig;
inline constexpr auto liquid_fields = std::tuple{
    number("surface_tension_N_m", &Q::surface_tension_N_m, non_negative, "N/m",
           {"liquid surface tension (0.021 in the viscosity study)", "γ_s"}),
    number("contact_angle_deg", &Q::contact_angle_deg, Range{0.0, true, 90.0, false}, "deg",
           {"liquid–solid contact angle", "θ"}),
    number("viscosity_Pa_s", &Q::viscosity_Pa_s, non_negative, "Pa s",
           {"liquid viscosity (10–60e-3 in the viscosity study)", "η"}),
    number("liquid_content", &Q::liquid_content, non_negative, "",
           {"liquid volume of a wet particle over its volume", "w"}),
    plain("distribution", &Q::distribution,
          {"bridge volumes: `\"global\"` or `\"local\"`", "docs/study.md §3"}),
    plain("capillary_law", &Q::capillary_law,
          {"capillary force law: `\"richefeu\"` or `\"willett\"`", "f_c"}),
    number("asperity_m", &Q::asperity_m, positive, "m",
           {"asperity size of the lubrication force", "δ_n0", "5e-4 d_min"})
        .written_by(write_asperity),
    plain("coulomb_includes_capillary", &Q::coulomb_includes_capillary,
          {"the Coulomb cap uses f_n + |f_c| instead of f_n"}),
};

using D = DrumConfig;
inline constexpr auto drum_fields = std::tuple{
    number("diameter_m", &D::diameter_m, positive, "m",
           {"drum diameter", "d_c", "(sized from `fill_level`)"})
        .excluding("fill_level",
                   "diameter_m fixes the drum, fill_level sizes it from the particles")
        .written_by(write_drum_size),
    number("fill_level", &D::fill_level, Range{0.0, false, 2.0, false}, "",
           {"target fill level 2h/d_c; sizes the drum", "s_f"})
        .written_by(written_with_its_pair),
    number("length_m", &D::length_m, positive, "m", {"drum length along the axis", "L", "= d_c"})
        .written_by(write_drum_length),
    integer("n_facets", &D::n_facets, 3, 1'000'000, {"planar facets around the axis"}),
    number("froude", &D::froude, positive, "", {"Froude number ω²d_c/(2g)", "Fr"})
        .excluding("omega_rad_s", "Fr = omega^2 d_c/(2g) sets one from the other")
        .written_by(write_rotation),
    number("omega_rad_s", &D::omega_rad_s, positive, "rad/s",
           {"angular velocity", "ω", "sqrt(2g Fr/d_c)"})
        .written_by(written_with_its_pair),
    plain("stl_file", &D::stl_file,
          {"STL mesh of an arbitrary drum; `\"\"` = the built-in cylinder"}, "path"),
    number("stl_scale_to_m", &D::stl_scale_to_m, positive, "m",
           {.meaning = "factor from the STL's unit to metres (1e-3 for mm)", .unit = "m/unit"}),
    number("gravity_m_s2", &D::gravity_m_s2, positive, "m/s^2",
           {"gravitational acceleration, perpendicular to the axis", "g"}),
};

using F = FillConfig;
inline constexpr auto fill_fields = std::tuple{
    number("ke_per_particle_J", &F::ke_per_particle_J, positive, "J",
           {"the bed is at rest when the mean kinetic energy per particle falls below this"}),
    number("max_time_s", &F::max_time_s, positive, "s",
           {"the fill stops after this time even if not at rest"}),
    number("insertion_height_fraction", &F::insertion_height_fraction, unit_fraction, "",
           {"upper fraction of the drum height where particles are inserted"}),
    number("packing_fraction_guess", &F::packing_fraction_guess, open_unit, "",
           {"solid fraction of the settled bed, sizes the drum from `fill_level`"}),
};

using G = GranulationConfig;
inline constexpr auto granulation_fields = std::tuple{
    plain("enabled", &G::enabled, {"wet particles and follow the granule; false = a dry run"}),
    integer("n_granule", &G::n_granule, 1, max_particle_count,
            {"particles of the initial granule (probe at the bed's centre of mass)", "N_g0"}),
    integer("n_wet", &G::n_wet, 1, max_particle_count,
            {"wet particles in all, granule included", "N_w"}),
    integer("disappear_threshold", &G::disappear_threshold, 0, max_particle_count,
            {"the granule has disappeared at this size"}),
    number("wet_after_rotations", &G::wet_after_rotations, non_negative, "rotations",
           {"rotations of dry flow before wetting; 0 = wet the settled bed"}),
    plain("mode", &G::mode,
          {"`\"seed\"`: the study's seed granule among free wet particles (the keys `n_granule`, "
           "`n_wet`, `disappear_threshold`); `\"population\"`: `wet_fraction` of the particles "
           "wet at random, every granule followed with its events "
           "([population.md](population.md))"}),
    // 0 only with liquid added during the run (check_liquid_addition in config.cpp).
    number("wet_fraction", &G::wet_fraction, closed_unit, "",
           {"mode `\"population\"`: the fraction of the particles wetted, drawn at random "
            "(seeded by `run.seed`); their number is rounded to the nearest integer, at least 1; "
            "0: none (a bed that only a spray or drops wet)"}),
    integer("min_granule_size", &G::min_granule_size, 2, max_particle_count,
            {"mode `\"population\"`: a granule is a cluster of at least this many bridged "
             "particles"}),
};

using Y = SprayConfig;
inline constexpr auto spray_fields = std::tuple{
    number("rate_m3_s", &Y::rate_m3_s, non_negative, "m^3/s",
           {"liquid added to the bed per second; 0 = no spray"}),
    number("x_over_radius", &Y::x_over_radius, across_drum, "",
           {"centre of the band across the drum, x / R (0 under the axis, +1 at the wall on the "
            "side where the bed rises)"}),
    number("width_over_radius", &Y::width_over_radius, Range{0.0, false, 2.0, true}, "",
           {"width of the band across the drum, over R"}),
    number("axial_start_fraction", &Y::axial_start_fraction, closed_unit, "",
           {"the band along the axis starts at z = this × L"}),
    number("axial_end_fraction", &Y::axial_end_fraction, closed_unit, "",
           {"... and ends at z = this × L"}),
    number("start_rotations", &Y::start_rotations, non_negative, "rotations",
           {"N_r at which the spray starts"}),
    number("stop_rotations", &Y::stop_rotations, non_negative, "rotations",
           {"N_r at which it stops; 0 = at the end of the run"}),
    number("droplet_volume_m3", &Y::droplet_volume_m3, non_negative, "m^3",
           {"the liquid lands as droplets of this volume at random points of the band (seeded by "
            "`run.seed`); 0 = as a film over the whole band"}),
};

using R = DripConfig;
inline constexpr auto drip_fields = std::tuple{
    integer("drops", &R::drops, 0, max_count, {"drops in all; 0 = no dripping"}),
    number("drop_volume_m3", &R::drop_volume_m3, positive, "m^3", {"volume of one drop"}),
    number("start_rotations", &R::start_rotations, non_negative, "rotations",
           {"N_r of the first drop"}),
    number("interval_rotations", &R::interval_rotations, positive, "rotations",
           {"rotations between two drops"}),
    number("x_over_radius", &R::x_over_radius, across_drum, "",
           {"landing point across the drum, x / R"}),
    number("axial_fraction", &R::axial_fraction, closed_unit, "",
           {"landing point along the axis, z / L"}),
};

using U = RunConfig;
inline constexpr auto run_fields = std::tuple{
    number("rotations", &U::rotations, positive, "rotations", {"length of the run", "N_r"}),
    plain("dt_s", &U::dt_s, {"time step, or `\"auto\"`", "dt"}, "s"),
    number("dt_safety", &U::dt_safety, open_unit, "",
           {"with `\"auto\"`: dt = `dt_safety` × the Verlet limit 2/ω of the stiffest spring",
            "docs/study.md §4"}),
    integer("sample_every_steps", &U::sample_every_steps, 1, max_count,
            {"steps between two measurements"}, "steps"),
    number("snapshot_every_rotations", &U::snapshot_every_rotations, non_negative, "rotations",
           {"rotations between two snapshots; 0 = none"}),
    number("checkpoint_every_rotations", &U::checkpoint_every_rotations, non_negative, "rotations",
           {"rotations between two checkpoints; 0 = none"}),
    integer("seed", &U::seed, 0, max_count,
            {"seed of the wetting draw and the other randomness of the run"}),
    integer("threads", &U::threads, 0, 65536, {"worker threads; 0 = all hardware threads"}),
    number("skin_fraction", &U::skin_fraction, positive, "",
           {"neighbour-list skin as a fraction of d_min"}),
    integer("sweep_substeps", &U::sweep_substeps, 1, 99,
            {"substeps of the dissipative sweep's kick-damp-kick window with the step's forces "
             "frozen (odd): the over-damped creep of contact networks converges with them; "
             "1 = none; docs/models.md, \"networks\""}),
};

using O = OutputConfig;
inline constexpr auto output_fields = std::tuple{
    plain("vtk", &O::vtk, {"write VTK particle snapshots"}),
    plain("vtk_format", &O::vtk_format,
          {"how the `.vtu` snapshots store their arrays: `\"binary\"` (every value exact, raw "
           "little-endian bytes appended after the XML), `\"binary_zlib\"` (the same, "
           "zlib-compressed), `\"ascii\"` (text, 9 significant digits); docs/outputs.md"}),
    plain("picture", &O::picture, {"write pictures of the bed"}),
};

/// Whether the `wall` a section visitor gets is a [contact.wall] struct (else a nullptr_t).
template <class Wall>
inline constexpr bool has_wall = !std::is_same_v<std::remove_cvref_t<Wall>, std::nullptr_t>;

/// Calls visit(name, section, fields, wall) for each section in file order, with `section` the
/// struct of `c` (Config or const Config) that the fields point into; `wall` points to the struct
/// of [contact.wall] for [contact], which has the same fields, and is nullptr for the others.
template <class C, class Visit>
void for_each_section(C& c, Visit&& visit) {
  visit("particles", c.particles, particles_fields, nullptr);
  visit("contact", c.contact.particle, contact_fields, &c.contact.wall);
  visit("liquid", c.liquid, liquid_fields, nullptr);
  visit("drum", c.drum, drum_fields, nullptr);
  visit("fill", c.fill, fill_fields, nullptr);
  visit("granulation", c.granulation, granulation_fields, nullptr);
  visit("spray", c.spray, spray_fields, nullptr);
  visit("drip", c.drip, drip_fields, nullptr);
  visit("run", c.run, run_fields, nullptr);
  visit("output", c.output, output_fields, nullptr);
}

/// Calls fn(field) for each field of a section's table.
template <class Fields, class Fn>
void for_each_field(const Fields& fields, Fn&& fn) {
  std::apply([&](const auto&... field) { (fn(field), ...); }, fields);
}

/// Every section name ("contact.wall" included) and every key as its full dotted path.
std::span<const std::string_view> section_names();
std::span<const std::string_view> key_names();

/// The pairs of keys of which at most one may be given, as full dotted paths.
std::span<const std::pair<std::string, std::string>> exclusive_pairs();

/// One key as docs/config.md's table of its section must show it (tests/unit/test_config_docs).
struct DocRow {
  std::string section;
  std::string key;
  std::string meaning;
  std::string unit;    ///< "kg/m³", "–" for none
  std::string symbol;  ///< "" for none
  std::string allowed; ///< the range, "boolean", the keywords: the cell starts with it
  /// The default: the cell starts with this number, or else equals default_text.
  std::optional<double> default_number;
  std::string default_text;
};
std::vector<DocRow> doc_rows();

} // namespace granudrum::schema
