// Config parsing: the key schema, the checked readers, the overrides, the derived values and
// the writers back to TOML and JSON. Every problem of a document is collected and reported at
// once, each message naming the key by its full dotted path, the value and what is allowed.
#include "granudrum/io/config.hpp"
#include "granudrum/io/run_folder.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <type_traits>
#include <utility>
#include <vector>

namespace granudrum {
namespace {

// ---------------------------------------------------------------------------------------------
// The schema: every section and every key, as full dotted paths.

constexpr std::array<std::string_view, 11> section_names = {
    "particles",   "contact", "contact.wall", "liquid", "drum",   "fill",
    "granulation", "spray",   "drip",         "run",    "output",
};

constexpr auto key_names = std::to_array<std::string_view>({
    "particles.count",
    "particles.density_kg_m3",
    "particles.d_min_m",
    "particles.mean_diameter_m",
    "particles.alpha",
    "particles.distribution",
    "particles.seed",
    "contact.k_n_N_m",
    "contact.k_t_N_m",
    "contact.gamma_n_Ns_m",
    "contact.gamma_t_Ns_m",
    "contact.friction",
    "contact.rolling_friction",
    "contact.wall.k_n_N_m",
    "contact.wall.k_t_N_m",
    "contact.wall.gamma_n_Ns_m",
    "contact.wall.gamma_t_Ns_m",
    "contact.wall.friction",
    "contact.wall.rolling_friction",
    "liquid.surface_tension_N_m",
    "liquid.contact_angle_deg",
    "liquid.viscosity_Pa_s",
    "liquid.liquid_content",
    "liquid.distribution",
    "liquid.capillary_law",
    "liquid.asperity_m",
    "liquid.coulomb_includes_capillary",
    "drum.diameter_m",
    "drum.fill_level",
    "drum.length_m",
    "drum.n_facets",
    "drum.froude",
    "drum.omega_rad_s",
    "drum.stl_file",
    "drum.stl_scale_to_m",
    "drum.gravity_m_s2",
    "fill.ke_per_particle_J",
    "fill.max_time_s",
    "fill.insertion_height_fraction",
    "fill.packing_fraction_guess",
    "granulation.enabled",
    "granulation.n_granule",
    "granulation.n_wet",
    "granulation.disappear_threshold",
    "granulation.wet_after_rotations",
    "granulation.mode",
    "granulation.wet_fraction",
    "granulation.min_granule_size",
    "spray.rate_m3_s",
    "spray.x_over_radius",
    "spray.width_over_radius",
    "spray.axial_start_fraction",
    "spray.axial_end_fraction",
    "spray.start_rotations",
    "spray.stop_rotations",
    "spray.droplet_volume_m3",
    "drip.drops",
    "drip.drop_volume_m3",
    "drip.start_rotations",
    "drip.interval_rotations",
    "drip.x_over_radius",
    "drip.axial_fraction",
    "run.rotations",
    "run.dt_s",
    "run.dt_safety",
    "run.sample_every_steps",
    "run.snapshot_every_rotations",
    "run.checkpoint_every_rotations",
    "run.seed",
    "run.threads",
    "run.skin_fraction",
    "output.vtk",
    "output.vtk_format",
    "output.picture",
});

std::span<const std::string_view> known_keys() {
  return key_names;
}

// Pairs of keys of which at most one may be given.
constexpr std::array<std::pair<std::string_view, std::string_view>, 3> exclusive_keys = {{
    {"particles.d_min_m", "particles.mean_diameter_m"},
    {"drum.diameter_m", "drum.fill_level"},
    {"drum.froude", "drum.omega_rad_s"},
}};

bool is_section(std::string_view path) {
  return std::find(section_names.begin(), section_names.end(), path) != section_names.end();
}

bool is_key(std::string_view path) {
  const auto keys = known_keys();
  return std::find(keys.begin(), keys.end(), path) != keys.end();
}

// The choices of the string-valued keys.
template <class E>
using Choices = std::span<const std::pair<std::string_view, E>>;

constexpr std::array<std::pair<std::string_view, SizeDistributionKind>, 2> size_distribution_names =
    {{
        {"volume_uniform", SizeDistributionKind::VolumeUniform},
        {"three_classes", SizeDistributionKind::ThreeClasses},
    }};
constexpr std::array<std::pair<std::string_view, LiquidDistribution>, 2> liquid_distribution_names =
    {{
        {"global", LiquidDistribution::global},
        {"local", LiquidDistribution::local},
    }};
constexpr std::array<std::pair<std::string_view, CapillaryLaw>, 2> capillary_law_names = {{
    {"richefeu", CapillaryLaw::richefeu},
    {"willett", CapillaryLaw::willett},
}};

constexpr std::array<std::pair<std::string_view, GranulationMode>, 2> granulation_mode_names = {{
    {"seed", GranulationMode::seed},
    {"population", GranulationMode::population},
}};

constexpr std::array<std::pair<std::string_view, VtkFormat>, 3> vtk_format_names = {{
    {"binary", VtkFormat::binary},
    {"binary_zlib", VtkFormat::binary_zlib},
    {"ascii", VtkFormat::ascii},
}};

template <class E, std::size_t N>
std::string_view name_of(const std::array<std::pair<std::string_view, E>, N>& names, E value) {
  for (const auto& [name, e] : names) {
    if (e == value) {
      return name;
    }
  }
  return "?";
}

// ---------------------------------------------------------------------------------------------
// Suggestions for misspelt keys.

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) {
    row[j] = j;
  }
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      const std::size_t substitution = diagonal + (a[i - 1] == b[j - 1] ? 0 : 1);
      row[j] = std::min({above + 1, row[j - 1] + 1, substitution});
      diagonal = above;
    }
  }
  return row[b.size()];
}

std::string_view leaf_of(std::string_view path) {
  const auto dot = path.rfind('.');
  return dot == std::string_view::npos ? path : path.substr(dot + 1);
}

std::string join_quoted(const std::vector<std::string_view>& names, std::string_view separator) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i > 0) {
      out += separator;
    }
    out += fmt::format("'{}'", names[i]);
  }
  return out;
}

// " — did you mean 'x'?" for the closest candidate(s), or the same key in another section.
std::string suggestion(std::string_view unknown, std::span<const std::string_view> candidates) {
  const std::size_t threshold = std::max<std::size_t>(2, unknown.size() / 4);
  std::size_t best = std::numeric_limits<std::size_t>::max();
  std::vector<std::string_view> closest;
  for (const auto c : candidates) {
    const std::size_t d = edit_distance(unknown, c);
    if (d < best) {
      best = d;
      closest.assign(1, c);
    } else if (d == best) {
      closest.push_back(c);
    }
  }
  if (best > threshold) {
    closest.clear();
  }
  // The same key in another section is likely what was meant too.
  for (const auto c : candidates) {
    if (leaf_of(c) == leaf_of(unknown) &&
        std::find(closest.begin(), closest.end(), c) == closest.end()) {
      closest.push_back(c);
    }
  }
  if (closest.empty()) {
    return {};
  }
  return fmt::format(" — did you mean {}?", join_quoted(closest, " or "));
}

// ---------------------------------------------------------------------------------------------
// Ranges and value descriptions for messages.

constexpr double inf = std::numeric_limits<double>::infinity();

struct Range {
  double lo = -inf;
  bool lo_inclusive = true;
  double hi = inf;
  bool hi_inclusive = true;

  bool contains(double v) const {
    const bool above = lo_inclusive ? v >= lo : v > lo;
    const bool below = hi_inclusive ? v <= hi : v < hi;
    return above && below;
  }

  std::string describe() const {
    if (lo != -inf && hi != inf) {
      return fmt::format("in {}{}, {}{}", lo_inclusive ? '[' : '(', lo, hi,
                         hi_inclusive ? ']' : ')');
    }
    if (lo != -inf) {
      return fmt::format("{} {}", lo_inclusive ? ">=" : ">", lo);
    }
    if (hi != inf) {
      return fmt::format("{} {}", hi_inclusive ? "<=" : "<", hi);
    }
    return "finite";
  }
};

constexpr Range positive{0.0, false};
constexpr Range non_negative{0.0, true};
constexpr Range at_least_one{1.0, true};
constexpr Range open_unit{0.0, false, 1.0, false};
constexpr Range unit_fraction{0.0, false, 1.0, true};
constexpr Range closed_unit{0.0, true, 1.0, true};

std::string format_double(double v) {
  return fmt::format("{}", v);
}

std::string describe_node(const toml::node& node) {
  if (const auto* s = node.as_string()) {
    return fmt::format("string \"{}\"", s->get());
  }
  if (const auto* i = node.as_integer()) {
    return fmt::format("integer {}", i->get());
  }
  if (const auto* f = node.as_floating_point()) {
    return fmt::format("float {}", f->get());
  }
  if (const auto* b = node.as_boolean()) {
    return fmt::format("boolean {}", b->get());
  }
  if (node.is_table()) {
    return "a table";
  }
  if (node.is_array()) {
    return "an array";
  }
  return "a date/time";
}

std::string with_unit(std::string_view unit) {
  return unit.empty() ? std::string{} : fmt::format(" {}", unit);
}

// ---------------------------------------------------------------------------------------------
// The reader: typed, range-checked access to the document, collecting every problem.

using OverrideOrigins = std::map<std::string, std::string, std::less<>>;

class Reader {
public:
  Reader(const toml::table& root, std::string_view source, const OverrideOrigins& origins,
         std::vector<std::string>& errors)
      : root_(root), source_(source), origins_(origins), errors_(errors) {}

  const toml::node* find(std::string_view key) const {
    const toml::node* node = &root_;
    std::size_t start = 0;
    while (true) {
      const auto dot = key.find('.', start);
      const auto part = key.substr(start, dot == std::string_view::npos ? key.npos : dot - start);
      const auto* table = node->as_table();
      if (table == nullptr) {
        return nullptr;
      }
      node = table->get(part);
      if (node == nullptr || dot == std::string_view::npos) {
        return node;
      }
      start = dot + 1;
    }
  }

  bool has(std::string_view key) const { return find(key) != nullptr; }

  std::string location(std::string_view key, const toml::node* node) const {
    if (const auto it = origins_.find(key); it != origins_.end()) {
      return fmt::format("{}: override '{}'", source_, it->second);
    }
    if (node != nullptr && node->source().begin.line > 0) {
      return fmt::format("{}:{}:{}", source_, node->source().begin.line,
                         node->source().begin.column);
    }
    return std::string(source_);
  }

  void fail(std::string_view key, std::string_view message) {
    errors_.push_back(fmt::format("{}: {}", location(key, find(key)), message));
  }

  void wrong_type(std::string_view key, const toml::node& node, std::string_view expected) {
    fail(key, fmt::format("{} has the wrong type: expected {}, got {}", key, expected,
                          describe_node(node)));
  }

  std::optional<double> number_opt(std::string_view key, Range range, std::string_view unit) {
    const auto* node = find(key);
    if (node == nullptr) {
      return std::nullopt;
    }
    double v = 0.0;
    if (const auto* f = node->as_floating_point()) {
      v = f->get();
    } else if (const auto* i = node->as_integer()) {
      v = static_cast<double>(i->get());
    } else {
      wrong_type(key, *node, fmt::format("a number{}", with_unit(unit)));
      return std::nullopt;
    }
    if (!std::isfinite(v) || !range.contains(v)) {
      // inf and nan are never allowed: say "finite", not "> 0" (which inf is).
      const std::string rule = range.describe();
      fail(key, fmt::format("{} = {} is out of range: it must be {}{}{}", key, format_double(v),
                            std::isfinite(v) || rule == "finite" ? "" : "finite and ", rule,
                            with_unit(unit)));
      return std::nullopt;
    }
    return v;
  }

  double number(std::string_view key, double fallback, Range range, std::string_view unit) {
    return number_opt(key, range, unit).value_or(fallback);
  }

  std::int64_t integer(std::string_view key, std::int64_t fallback, std::int64_t lo,
                       std::int64_t hi) {
    const auto* node = find(key);
    if (node == nullptr) {
      return fallback;
    }
    const auto* i = node->as_integer();
    if (i == nullptr) {
      wrong_type(key, *node, "an integer");
      return fallback;
    }
    const std::int64_t v = i->get();
    if (v < lo || v > hi) {
      const std::string allowed = hi == std::numeric_limits<std::int64_t>::max()
                                      ? fmt::format(">= {}", lo)
                                      : fmt::format("in [{}, {}]", lo, hi);
      fail(key, fmt::format("{} = {} is out of range: it must be an integer {}", key, v, allowed));
      return fallback;
    }
    return v;
  }

  std::size_t count(std::string_view key, std::size_t fallback, std::int64_t lo, std::int64_t hi) {
    return static_cast<std::size_t>(integer(key, static_cast<std::int64_t>(fallback), lo, hi));
  }

  std::uint64_t seed(std::string_view key, std::uint64_t fallback) {
    return static_cast<std::uint64_t>(integer(key, static_cast<std::int64_t>(fallback), 0,
                                              std::numeric_limits<std::int64_t>::max()));
  }

  bool boolean(std::string_view key, bool fallback) {
    const auto* node = find(key);
    if (node == nullptr) {
      return fallback;
    }
    if (const auto* b = node->as_boolean()) {
      return b->get();
    }
    wrong_type(key, *node, "a boolean (true or false)");
    return fallback;
  }

  std::string string(std::string_view key, std::string fallback) {
    const auto* node = find(key);
    if (node == nullptr) {
      return fallback;
    }
    if (const auto* s = node->as_string()) {
      return s->get();
    }
    wrong_type(key, *node, "a string");
    return fallback;
  }

  template <class E>
  E choice(std::string_view key, E fallback, Choices<E> choices) {
    const auto* node = find(key);
    if (node == nullptr) {
      return fallback;
    }
    std::vector<std::string_view> names;
    for (const auto& [name, e] : choices) {
      names.push_back(name);
    }
    const auto allowed = join_quoted(names, ", ");
    const auto* s = node->as_string();
    if (s == nullptr) {
      wrong_type(key, *node, fmt::format("a string, one of {}", allowed));
      return fallback;
    }
    for (const auto& [name, e] : choices) {
      if (name == s->get()) {
        return e;
      }
    }
    fail(key, fmt::format("{} = \"{}\" is not a valid choice: it must be one of {}", key, s->get(),
                          allowed));
    return fallback;
  }

  /// run.dt_s: a positive number of seconds, or "auto" (nullopt).
  std::optional<double> time_step(std::string_view key, std::optional<double> fallback) {
    const auto* node = find(key);
    if (node == nullptr) {
      return fallback;
    }
    if (const auto* s = node->as_string()) {
      if (s->get() == "auto") {
        return std::nullopt;
      }
      fail(key, fmt::format("{} = \"{}\" is not valid: it must be a number > 0 s or \"auto\"", key,
                            s->get()));
      return fallback;
    }
    if (!node->is_number()) {
      wrong_type(key, *node, "a number (s) or the string \"auto\"");
      return fallback;
    }
    return number(key, fallback.value_or(1e-7), positive, "s");
  }

private:
  const toml::table& root_;
  std::string_view source_;
  const OverrideOrigins& origins_;
  std::vector<std::string>& errors_;
};

// ---------------------------------------------------------------------------------------------
// Structure: unknown sections and keys, sections that are not tables.

void check_structure(const toml::table& table, const std::string& prefix, Reader& reader) {
  for (auto&& [k, node] : table) {
    const std::string path =
        prefix.empty() ? std::string(k.str()) : fmt::format("{}.{}", prefix, k.str());
    if (k.str().find('.') != std::string_view::npos) {
      // A quoted key such as "drum.froude" = 1 is one key named with a dot, not drum.froude.
      reader.fail(path, fmt::format("unknown key '{}': a quoted key cannot contain '.'", path));
    } else if (is_section(path)) {
      if (const auto* sub = node.as_table()) {
        check_structure(*sub, path, reader);
      } else {
        reader.fail(path, fmt::format("'{}' must be a section ([{}]), got {}", path, path,
                                      describe_node(node)));
      }
    } else if (is_key(path)) {
      continue; // its type is checked where it is read
    } else if (node.is_table()) {
      reader.fail(path,
                  fmt::format("unknown section '{}'{}", path,
                              suggestion(path, std::span<const std::string_view>(
                                                   section_names.data(), section_names.size()))));
    } else {
      reader.fail(path, fmt::format("unknown key '{}'{}", path, suggestion(path, known_keys())));
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Overrides: "section.key=value", applied to the document before it is checked.

std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t");
  if (first == std::string_view::npos) {
    return {};
  }
  const auto last = s.find_last_not_of(" \t");
  return s.substr(first, last - first + 1);
}

// The value as TOML (number, boolean, quoted string, array...), or else the text as a string,
// so that --set liquid.distribution=local works without quotes.
toml::table parse_override_value(std::string_view value) {
  check_toml_text(value, "--set value");
  try {
    auto parsed = toml::parse(fmt::format("v = {}", value));
    if (parsed.size() == 1 && parsed.contains("v")) {
      return parsed;
    }
  } catch (const toml::parse_error&) {
    // Not a TOML value: a bare string.
  }
  toml::table t;
  t.insert_or_assign("v", std::string(value));
  return t;
}

void apply_overrides(toml::table& root, std::span<const std::string> overrides,
                     std::string_view source, OverrideOrigins& origins,
                     std::vector<std::string>& errors) {
  for (const auto& text : overrides) {
    const auto eq = text.find('=');
    if (eq == std::string::npos) {
      errors.push_back(
          fmt::format("{}: override '{}' is not of the form section.key=value", source, text));
      continue;
    }
    const auto key = std::string(trim(std::string_view(text).substr(0, eq)));
    const auto value = trim(std::string_view(text).substr(eq + 1));
    if (!is_key(key)) {
      if (is_section(key)) {
        errors.push_back(
            fmt::format("{}: override '{}' names the section '{}', not a key", source, text, key));
      } else {
        errors.push_back(fmt::format("{}: override '{}': unknown key '{}'{}", source, text, key,
                                     suggestion(key, known_keys())));
      }
      continue;
    }
    toml::table* table = &root;
    std::string_view rest = key;
    bool reachable = true;
    for (auto dot = rest.find('.'); dot != std::string_view::npos; dot = rest.find('.')) {
      const auto part = rest.substr(0, dot);
      if (!table->contains(part)) {
        table->insert_or_assign(part, toml::table{});
      }
      auto* sub = table->get(part)->as_table();
      if (sub == nullptr) {
        errors.push_back(fmt::format("{}: override '{}' cannot be applied: '{}' in the document "
                                     "is not a section",
                                     source, text, key.substr(0, key.size() - rest.size() + dot)));
        reachable = false;
        break;
      }
      table = sub;
      rest = rest.substr(dot + 1);
    }
    if (!reachable) {
      continue;
    }
    auto parsed = parse_override_value(value);
    table->insert_or_assign(rest, std::move(*parsed.get("v")));
    // An override of one of two exclusive keys replaces the other one given by the document
    // (so a sweep over mean_diameter_m works on a file giving d_min_m); two overrides of both
    // remain an error.
    for (const auto& [a, b] : exclusive_keys) {
      const std::string_view other = key == a ? b : key == b ? a : std::string_view{};
      if (!other.empty() && !origins.contains(other)) {
        table->erase(leaf_of(other));
      }
    }
    origins.insert_or_assign(key, text);
  }
}

// ---------------------------------------------------------------------------------------------
// Reading the sections. Keys whose defaults follow other keys are kept apart (Given) until
// derive() resolves them.

struct LawKey {
  std::string_view name;
  double ContactLawConfig::*field;
  Range range;
  std::string_view unit;
};

constexpr std::array<LawKey, 6> law_keys = {{
    {"k_n_N_m", &ContactLawConfig::k_n_N_m, positive, "N/m"},
    {"k_t_N_m", &ContactLawConfig::k_t_N_m, non_negative, "N/m"},
    {"gamma_n_Ns_m", &ContactLawConfig::gamma_n_Ns_m, non_negative, "N s/m"},
    {"gamma_t_Ns_m", &ContactLawConfig::gamma_t_Ns_m, non_negative, "N s/m"},
    {"friction", &ContactLawConfig::friction, non_negative, ""},
    {"rolling_friction", &ContactLawConfig::rolling_friction, non_negative, ""},
}};

struct Given {
  std::optional<double> mean_diameter_m;
  std::optional<double> asperity_m;
  std::optional<double> diameter_m;
  std::optional<double> fill_level;
  std::optional<double> length_m;
  std::optional<double> froude;
  std::optional<double> omega_rad_s;
  std::array<std::optional<double>, law_keys.size()> wall;
};

// Particle ids are 32-bit with one value reserved as invalid.
constexpr std::int64_t max_particle_count = 4'294'967'294;
constexpr std::int64_t max_count = std::numeric_limits<std::int64_t>::max();

void check_exclusive(Reader& r, std::string_view a, std::string_view b, std::string_view hint) {
  if (r.has(a) && r.has(b)) {
    r.fail(b, fmt::format("both {} and {} are given; give only one of them ({})", a, b, hint));
  }
}

Config read(Reader& r, Given& g) {
  Config c;
  const Config d;

  auto& p = c.particles;
  p.count = r.count("particles.count", d.particles.count, 1, max_particle_count);
  p.density_kg_m3 =
      r.number("particles.density_kg_m3", d.particles.density_kg_m3, positive, "kg/m^3");
  check_exclusive(r, "particles.d_min_m", "particles.mean_diameter_m",
                  "the number-mean <d> sets d_min = <d>(1+alpha)/(2 alpha)");
  p.d_min_m = r.number("particles.d_min_m", d.particles.d_min_m, positive, "m");
  g.mean_diameter_m = r.number_opt("particles.mean_diameter_m", positive, "m");
  p.alpha = r.number("particles.alpha", d.particles.alpha, at_least_one, "");
  p.distribution = r.choice<SizeDistributionKind>(
      "particles.distribution", d.particles.distribution, size_distribution_names);
  p.seed = r.seed("particles.seed", d.particles.seed);

  for (std::size_t k = 0; k < law_keys.size(); ++k) {
    const auto& lk = law_keys[k];
    c.contact.particle.*lk.field = r.number(fmt::format("contact.{}", lk.name),
                                            d.contact.particle.*lk.field, lk.range, lk.unit);
    g.wall[k] = r.number_opt(fmt::format("contact.wall.{}", lk.name), lk.range, lk.unit);
  }

  auto& l = c.liquid;
  l.surface_tension_N_m =
      r.number("liquid.surface_tension_N_m", d.liquid.surface_tension_N_m, non_negative, "N/m");
  l.contact_angle_deg = r.number("liquid.contact_angle_deg", d.liquid.contact_angle_deg,
                                 Range{0.0, true, 90.0, false}, "deg");
  l.viscosity_Pa_s =
      r.number("liquid.viscosity_Pa_s", d.liquid.viscosity_Pa_s, non_negative, "Pa s");
  l.liquid_content = r.number("liquid.liquid_content", d.liquid.liquid_content, non_negative, "");
  l.distribution = r.choice<LiquidDistribution>("liquid.distribution", d.liquid.distribution,
                                                liquid_distribution_names);
  l.capillary_law =
      r.choice<CapillaryLaw>("liquid.capillary_law", d.liquid.capillary_law, capillary_law_names);
  g.asperity_m = r.number_opt("liquid.asperity_m", positive, "m");
  l.coulomb_includes_capillary =
      r.boolean("liquid.coulomb_includes_capillary", d.liquid.coulomb_includes_capillary);

  auto& dr = c.drum;
  check_exclusive(r, "drum.diameter_m", "drum.fill_level",
                  "diameter_m fixes the drum, fill_level sizes it from the particles");
  g.diameter_m = r.number_opt("drum.diameter_m", positive, "m");
  g.fill_level = r.number_opt("drum.fill_level", Range{0.0, false, 2.0, false}, "");
  g.length_m = r.number_opt("drum.length_m", positive, "m");
  dr.n_facets = r.count("drum.n_facets", d.drum.n_facets, 3, 1'000'000);
  check_exclusive(r, "drum.froude", "drum.omega_rad_s",
                  "Fr = omega^2 d_c/(2g) sets one from the other");
  g.froude = r.number_opt("drum.froude", positive, "");
  g.omega_rad_s = r.number_opt("drum.omega_rad_s", positive, "rad/s");
  dr.stl_file = r.string("drum.stl_file", d.drum.stl_file);
  dr.stl_scale_to_m = r.number("drum.stl_scale_to_m", d.drum.stl_scale_to_m, positive, "m");
  dr.gravity_m_s2 = r.number("drum.gravity_m_s2", d.drum.gravity_m_s2, positive, "m/s^2");

  auto& f = c.fill;
  f.ke_per_particle_J = r.number("fill.ke_per_particle_J", d.fill.ke_per_particle_J, positive, "J");
  f.max_time_s = r.number("fill.max_time_s", d.fill.max_time_s, positive, "s");
  f.insertion_height_fraction = r.number("fill.insertion_height_fraction",
                                         d.fill.insertion_height_fraction, unit_fraction, "");
  f.packing_fraction_guess =
      r.number("fill.packing_fraction_guess", d.fill.packing_fraction_guess, open_unit, "");

  auto& gr = c.granulation;
  gr.enabled = r.boolean("granulation.enabled", d.granulation.enabled);
  gr.n_granule = r.count("granulation.n_granule", d.granulation.n_granule, 1, max_particle_count);
  gr.n_wet = r.count("granulation.n_wet", d.granulation.n_wet, 1, max_particle_count);
  gr.disappear_threshold = r.count("granulation.disappear_threshold",
                                   d.granulation.disappear_threshold, 0, max_particle_count);
  gr.wet_after_rotations = r.number("granulation.wet_after_rotations",
                                    d.granulation.wet_after_rotations, non_negative, "rotations");
  gr.mode =
      r.choice<GranulationMode>("granulation.mode", d.granulation.mode, granulation_mode_names);
  // 0 only with liquid added during the run (check_liquid_addition).
  gr.wet_fraction =
      r.number("granulation.wet_fraction", d.granulation.wet_fraction, closed_unit, "");
  gr.min_granule_size = r.count("granulation.min_granule_size", d.granulation.min_granule_size, 2,
                                max_particle_count);

  auto& sp = c.spray;
  constexpr Range across{-1.0, false, 1.0, false};
  sp.rate_m3_s = r.number("spray.rate_m3_s", d.spray.rate_m3_s, non_negative, "m^3/s");
  sp.x_over_radius = r.number("spray.x_over_radius", d.spray.x_over_radius, across, "");
  sp.width_over_radius = r.number("spray.width_over_radius", d.spray.width_over_radius,
                                  Range{0.0, false, 2.0, true}, "");
  sp.axial_start_fraction =
      r.number("spray.axial_start_fraction", d.spray.axial_start_fraction, closed_unit, "");
  sp.axial_end_fraction =
      r.number("spray.axial_end_fraction", d.spray.axial_end_fraction, closed_unit, "");
  sp.start_rotations =
      r.number("spray.start_rotations", d.spray.start_rotations, non_negative, "rotations");
  sp.stop_rotations =
      r.number("spray.stop_rotations", d.spray.stop_rotations, non_negative, "rotations");
  sp.droplet_volume_m3 =
      r.number("spray.droplet_volume_m3", d.spray.droplet_volume_m3, non_negative, "m^3");

  auto& dp = c.drip;
  dp.drops = r.count("drip.drops", d.drip.drops, 0, max_count);
  dp.drop_volume_m3 = r.number("drip.drop_volume_m3", d.drip.drop_volume_m3, positive, "m^3");
  dp.start_rotations =
      r.number("drip.start_rotations", d.drip.start_rotations, non_negative, "rotations");
  dp.interval_rotations =
      r.number("drip.interval_rotations", d.drip.interval_rotations, positive, "rotations");
  dp.x_over_radius = r.number("drip.x_over_radius", d.drip.x_over_radius, across, "");
  dp.axial_fraction = r.number("drip.axial_fraction", d.drip.axial_fraction, closed_unit, "");

  auto& ru = c.run;
  ru.rotations = r.number("run.rotations", d.run.rotations, positive, "rotations");
  ru.dt_s = r.time_step("run.dt_s", d.run.dt_s);
  ru.dt_safety = r.number("run.dt_safety", d.run.dt_safety, open_unit, "");
  ru.sample_every_steps = r.count("run.sample_every_steps", d.run.sample_every_steps, 1, max_count);
  ru.snapshot_every_rotations = r.number("run.snapshot_every_rotations",
                                         d.run.snapshot_every_rotations, non_negative, "rotations");
  ru.checkpoint_every_rotations =
      r.number("run.checkpoint_every_rotations", d.run.checkpoint_every_rotations, non_negative,
               "rotations");
  ru.seed = r.seed("run.seed", d.run.seed);
  ru.threads = static_cast<int>(r.integer("run.threads", d.run.threads, 0, 65536));
  ru.skin_fraction = r.number("run.skin_fraction", d.run.skin_fraction, positive, "");

  c.output.vtk = r.boolean("output.vtk", d.output.vtk);
  c.output.vtk_format =
      r.choice<VtkFormat>("output.vtk_format", d.output.vtk_format, vtk_format_names);
  c.output.picture = r.boolean("output.picture", d.output.picture);
  return c;
}

// ---------------------------------------------------------------------------------------------
// Derived values: the one place where a value follows from others.

// The bed's cross-section over R^2 at fill level s = 2h/d_c = h/R: a circular segment.
double segment_area_ratio(double s) {
  const double c = 1.0 - s;
  return std::acos(c) - c * std::sqrt(s * (2.0 - s));
}

// The fill level whose segment area ratio is `ratio` (in (0, pi)), by bisection: the ratio grows
// monotonically with s on (0, 2).
double fill_level_for(double ratio) {
  double lo = 0.0;
  double hi = 2.0;
  for (int i = 0; i < 200 && hi - lo > 1e-15; ++i) {
    const double mid = 0.5 * (lo + hi);
    (segment_area_ratio(mid) < ratio ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// Relative diameters of the three_classes distribution and their number weights (equal class
// volumes, so number proportional to d^-3).
constexpr std::array<double, 3> class_diameters(double alpha) {
  return {1.0, 0.5 * (1.0 + alpha), alpha};
}

// The number-mean diameter over d_min, <d>/d_min (docs/study.md §6), of a distribution.
double mean_diameter_ratio(double alpha, SizeDistributionKind distribution) {
  if (distribution == SizeDistributionKind::VolumeUniform) {
    return 2.0 * alpha / (1.0 + alpha); // docs/study.md §6
  }
  double number = 0.0;
  double length = 0.0;
  for (const double d : class_diameters(alpha)) {
    number += 1.0 / (d * d * d);
    length += 1.0 / (d * d);
  }
  return length / number;
}

// The mean particle volume over d_min^3, <pi d^3/6>/d_min^3, of a distribution.
double mean_volume_ratio(double alpha, SizeDistributionKind distribution) {
  double cube = 0.0; // <d^3>/d_min^3
  if (distribution == SizeDistributionKind::VolumeUniform) {
    // Number density ~ d^-3 on [1, alpha]: <d^3> = 2 alpha^2/(1 + alpha).
    cube = 2.0 * alpha * alpha / (1.0 + alpha);
  } else {
    double number = 0.0;
    for (const double d : class_diameters(alpha)) {
      number += 1.0 / (d * d * d);
    }
    cube = 3.0 / number;
  }
  return pi / 6.0 * cube;
}

void derive(Config& c, const Given& g, Reader& r) {
  auto& p = c.particles;
  const double ratio = mean_diameter_ratio(p.alpha, p.distribution);
  if (g.mean_diameter_m) {
    p.size_input = SizeInput::mean_diameter;
    p.mean_diameter_m = *g.mean_diameter_m;
    p.d_min_m = p.mean_diameter_m / ratio;
  } else {
    p.size_input = SizeInput::d_min;
    p.mean_diameter_m = p.d_min_m * ratio;
  }
  p.d_max_m = p.alpha * p.d_min_m;

  for (std::size_t k = 0; k < law_keys.size(); ++k) {
    const auto field = law_keys[k].field;
    c.contact.wall.*field = g.wall[k].value_or(c.contact.particle.*field);
  }

  // docs/study.md §3: delta_n0 = 5e-4 d_min.
  c.liquid.asperity_m = g.asperity_m.value_or(5e-4 * p.d_min_m);
  if (g.asperity_m && *g.asperity_m >= p.d_min_m) {
    r.fail("liquid.asperity_m",
           fmt::format("liquid.asperity_m = {} is out of range: it must be below "
                       "particles.d_min_m = {} m (the default is 5e-4 d_min)",
                       *g.asperity_m, p.d_min_m));
  }

  auto& dr = c.drum;
  const double bed_volume = static_cast<double>(p.count) *
                            mean_volume_ratio(p.alpha, p.distribution) * p.d_min_m * p.d_min_m *
                            p.d_min_m / c.fill.packing_fraction_guess;
  if (g.diameter_m) {
    dr.size_input = DrumSizeInput::diameter;
    dr.diameter_m = *g.diameter_m;
    dr.length_m = g.length_m.value_or(dr.diameter_m);
    const double radius = 0.5 * dr.diameter_m;
    const double area_ratio = bed_volume / (radius * radius * dr.length_m);
    if (area_ratio >= pi && dr.stl_file.empty()) {
      r.fail("drum.diameter_m",
             fmt::format("the particles do not fit in the drum: {} particles at "
                         "fill.packing_fraction_guess = {} make a bed of {:.4g} m^3, the drum "
                         "(drum.diameter_m = {} m, drum.length_m = {} m) holds {:.4g} m^3; "
                         "enlarge the drum or give drum.fill_level instead of drum.diameter_m",
                         p.count, c.fill.packing_fraction_guess, bed_volume, dr.diameter_m,
                         dr.length_m, pi * radius * radius * dr.length_m));
    }
    // With an STL drum the cylinder of d_c and L is only an indication: cap at full.
    dr.fill_level = area_ratio >= pi ? 2.0 : fill_level_for(area_ratio);
  } else {
    dr.size_input = DrumSizeInput::fill_level;
    dr.fill_level = g.fill_level.value_or(DrumConfig{}.fill_level);
    if (!dr.stl_file.empty()) {
      r.fail("drum.stl_file",
             "drum.stl_file is given but drum.diameter_m is not: give drum.diameter_m (the d_c "
             "of the Froude number); drum.fill_level sizes the built-in cylinder only");
    }
    const double area_ratio = segment_area_ratio(dr.fill_level);
    if (g.length_m) {
      // V_bed = R^2 A(s_f) L.
      dr.length_m = *g.length_m;
      dr.diameter_m = 2.0 * std::sqrt(bed_volume / (area_ratio * dr.length_m));
    } else {
      // V_bed = R^2 A(s_f) 2R with L = d_c.
      dr.diameter_m = 2.0 * std::cbrt(bed_volume / (2.0 * area_ratio));
      dr.length_m = dr.diameter_m;
    }
  }

  // docs/study.md §5: Fr = omega^2 d_c/(2g).
  if (g.omega_rad_s) {
    dr.rotation_input = RotationInput::omega;
    dr.omega_rad_s = *g.omega_rad_s;
    dr.froude = dr.omega_rad_s * dr.omega_rad_s * dr.diameter_m / (2.0 * dr.gravity_m_s2);
  } else {
    dr.rotation_input = RotationInput::froude;
    dr.froude = g.froude.value_or(DrumConfig{}.froude);
    dr.omega_rad_s = std::sqrt(2.0 * dr.gravity_m_s2 * dr.froude / dr.diameter_m);
  }
}

void cross_check(const Config& c, Reader& r) {
  const auto& gr = c.granulation;
  // Each mode has its own keys. The other mode's keys at their defaults are accepted, since the
  // resolved config.toml lists every key; another value would be silently ignored, so it is an
  // error.
  const GranulationConfig d{};
  const bool population = gr.mode == GranulationMode::population;
  const auto other_mode = [&](std::string_view key, bool differs, std::string_view mode,
                              std::string_view hint) {
    if (differs) {
      r.fail(key, fmt::format("{} applies to granulation.mode = \"{}\" only; {}", key, mode, hint));
    }
  };
  if (population) {
    const std::string_view hint =
        "with mode = \"population\" the wet particles are granulation.wet_fraction of the bed; "
        "remove the key";
    other_mode("granulation.n_granule", gr.n_granule != d.n_granule, "seed", hint);
    other_mode("granulation.n_wet", gr.n_wet != d.n_wet, "seed", hint);
    other_mode("granulation.disappear_threshold", gr.disappear_threshold != d.disappear_threshold,
               "seed", hint);
    if (gr.enabled && gr.min_granule_size > c.particles.count) {
      r.fail("granulation.min_granule_size",
             fmt::format("granulation.min_granule_size = {} is out of range: it must be <= "
                         "particles.count = {}",
                         gr.min_granule_size, c.particles.count));
    }
  } else {
    const std::string_view hint = "set granulation.mode = \"population\" or remove the key";
    other_mode("granulation.wet_fraction", gr.wet_fraction != d.wet_fraction, "population", hint);
    other_mode("granulation.min_granule_size", gr.min_granule_size != d.min_granule_size,
               "population", hint);
  }
  if (gr.enabled && gr.wet_after_rotations >= c.run.rotations) {
    r.fail("granulation.wet_after_rotations",
           fmt::format("granulation.wet_after_rotations = {} is out of range: it must be below "
                       "run.rotations = {}",
                       gr.wet_after_rotations, c.run.rotations));
  }
  if (population)
    return;
  if (gr.n_wet < gr.n_granule) {
    r.fail("granulation.n_wet",
           fmt::format("granulation.n_wet = {} is out of range: it must be >= "
                       "granulation.n_granule = {} (the granule's particles are wet too)",
                       gr.n_wet, gr.n_granule));
  }
  if (gr.disappear_threshold >= gr.n_granule) {
    r.fail("granulation.disappear_threshold",
           fmt::format("granulation.disappear_threshold = {} is out of range: it must be below "
                       "granulation.n_granule = {}",
                       gr.disappear_threshold, gr.n_granule));
  }
  if (gr.enabled && gr.n_wet > c.particles.count) {
    r.fail("granulation.n_wet",
           fmt::format("granulation.n_wet = {} is out of range: it must be <= particles.count = {}",
                       gr.n_wet, c.particles.count));
  }
}

// [spray] and [drip]: the liquid added during a run goes to the granule population, so both
// need mode "population"; their keys act only when the spray or the dripping is on.
void check_liquid_addition(const Config& c, Reader& r) {
  const SprayConfig& sp = c.spray;
  const DripConfig& dp = c.drip;
  const GranulationConfig& gr = c.granulation;
  const bool spray = sp.rate_m3_s > 0.0, drip = dp.drops > 0;
  const auto inert = [&](std::string_view key, bool differs, std::string_view what) {
    if (differs)
      r.fail(key, fmt::format("{} acts only with {}; give that or remove the key", key, what));
  };
  const SprayConfig ds{};
  if (!spray) {
    const std::string_view on = "spray.rate_m3_s > 0";
    inert("spray.x_over_radius", sp.x_over_radius != ds.x_over_radius, on);
    inert("spray.width_over_radius", sp.width_over_radius != ds.width_over_radius, on);
    inert("spray.axial_start_fraction", sp.axial_start_fraction != ds.axial_start_fraction, on);
    inert("spray.axial_end_fraction", sp.axial_end_fraction != ds.axial_end_fraction, on);
    inert("spray.start_rotations", sp.start_rotations != ds.start_rotations, on);
    inert("spray.stop_rotations", sp.stop_rotations != ds.stop_rotations, on);
    inert("spray.droplet_volume_m3", sp.droplet_volume_m3 != ds.droplet_volume_m3, on);
  }
  const DripConfig dd{};
  if (!drip) {
    const std::string_view on = "drip.drops > 0";
    inert("drip.drop_volume_m3", dp.drop_volume_m3 != dd.drop_volume_m3, on);
    inert("drip.start_rotations", dp.start_rotations != dd.start_rotations, on);
    inert("drip.interval_rotations", dp.interval_rotations != dd.interval_rotations, on);
    inert("drip.x_over_radius", dp.x_over_radius != dd.x_over_radius, on);
    inert("drip.axial_fraction", dp.axial_fraction != dd.axial_fraction, on);
  }
  const bool population = gr.enabled && gr.mode == GranulationMode::population;
  if (population && gr.wet_fraction == 0.0 && !spray && !drip) {
    r.fail("granulation.wet_fraction",
           "granulation.wet_fraction = 0 wets no particle, and no liquid is added during the "
           "run: give a fraction in (0, 1], a spray (spray.rate_m3_s > 0) or drops (drip.drops > "
           "0)");
  }
  const auto needs_population = [&](std::string_view key, std::string_view value) {
    r.fail(key, fmt::format("{} = {} needs granulation.enabled = true and granulation.mode = "
                            "\"population\": the liquid added during the run is followed by the "
                            "granule population; set the mode or remove the key",
                            key, value));
  };
  // The start must be within the run, after the wetting that starts the population.
  const auto check_start = [&](std::string_view key, double start) {
    if (start < gr.wet_after_rotations) {
      r.fail(key, fmt::format("{} = {} is out of range: it must be >= "
                              "granulation.wet_after_rotations = {} (the liquid goes to the "
                              "population that the wetting starts)",
                              key, start, gr.wet_after_rotations));
    }
    if (start >= c.run.rotations) {
      r.fail(key, fmt::format("{} = {} is out of range: it must be below run.rotations = {}", key,
                              start, c.run.rotations));
    }
  };
  if (spray) {
    if (!population)
      needs_population("spray.rate_m3_s", fmt::format("{}", sp.rate_m3_s));
    if (std::abs(sp.x_over_radius) + 0.5 * sp.width_over_radius > 1.0) {
      r.fail("spray.width_over_radius",
             fmt::format("the spray band from x = {} R to {} R leaves the drum: "
                         "|spray.x_over_radius| + spray.width_over_radius / 2 must be <= 1",
                         sp.x_over_radius - 0.5 * sp.width_over_radius,
                         sp.x_over_radius + 0.5 * sp.width_over_radius));
    }
    if (sp.axial_end_fraction <= sp.axial_start_fraction) {
      r.fail("spray.axial_end_fraction",
             fmt::format("spray.axial_end_fraction = {} is out of range: it must be above "
                         "spray.axial_start_fraction = {}",
                         sp.axial_end_fraction, sp.axial_start_fraction));
    }
    check_start("spray.start_rotations", sp.start_rotations);
    if (sp.stop_rotations > 0.0 && sp.stop_rotations <= sp.start_rotations) {
      r.fail("spray.stop_rotations",
             fmt::format("spray.stop_rotations = {} is out of range: it must be above "
                         "spray.start_rotations = {}, or 0 (no stop)",
                         sp.stop_rotations, sp.start_rotations));
    }
  }
  if (drip) {
    if (!population)
      needs_population("drip.drops", fmt::format("{}", dp.drops));
    check_start("drip.start_rotations", dp.start_rotations);
  }
}

[[noreturn]] void throw_errors(const std::vector<std::string>& errors, std::string_view source) {
  if (errors.size() == 1) {
    throw Error(errors.front());
  }
  std::string message = fmt::format("{}: {} problems in the configuration:", source, errors.size());
  // A hostile file can hold 200000 unknown sections: the first ones tell what is wrong.
  constexpr std::size_t shown = 20;
  for (std::size_t k = 0; k < errors.size() && k < shown; ++k) {
    message += "\n  ";
    message += errors[k];
  }
  if (errors.size() > shown)
    message += fmt::format("\n  ... and {} more", errors.size() - shown);
  throw Error(message);
}

// ---------------------------------------------------------------------------------------------
// Writing TOML.

// Shortest text that reads back to the same double, always a TOML float.
std::string toml_float(double v) {
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eEn") == std::string::npos) {
    s += ".0";
  }
  return s;
}

std::string toml_string(std::string_view s) {
  std::string out = "\"";
  for (const char ch : s) {
    switch (ch) {
    case '"':
      out += "\\\"";
      break;
    case '\\':
      out += "\\\\";
      break;
    case '\n':
      out += "\\n";
      break;
    case '\t':
      out += "\\t";
      break;
    case '\r':
      out += "\\r";
      break;
    default:
      if (static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f) {
        out += fmt::format("\\u{:04x}", static_cast<unsigned>(static_cast<unsigned char>(ch)));
      } else {
        out += ch;
      }
    }
  }
  out += '"';
  return out;
}

class TomlWriter {
public:
  void section(std::string_view name) {
    if (!out_.empty()) {
      out_ += '\n';
    }
    out_ += fmt::format("[{}]\n", name);
  }
  void value(std::string_view key, double v) { line(key, toml_float(v)); }
  void value(std::string_view key, bool v) { line(key, v ? "true" : "false"); }
  template <class Int>
  requires std::is_integral_v<Int>
  void value(std::string_view key, Int v) { line(key, fmt::format("{}", v)); }
  void value(std::string_view key, std::string_view v) { line(key, toml_string(v)); }
  /// A value that follows from the others: a comment, so it is derived again when read back.
  void derived(std::string_view key, double v, std::string_view why) {
    out_ += fmt::format("# {} = {}  # {}\n", key, toml_float(v), why);
  }
  void comment(std::string_view text) { out_ += fmt::format("# {}\n", text); }
  std::string take() { return std::move(out_); }

private:
  void line(std::string_view key, std::string_view text) {
    out_ += fmt::format("{} = {}\n", key, text);
  }
  std::string out_;
};

} // namespace

// ---------------------------------------------------------------------------------------------
// Public functions.

double LiquidConfig::contact_angle_rad() const {
  return contact_angle_deg * pi / 180.0;
}

std::string_view to_string(SizeDistributionKind value) {
  return name_of(size_distribution_names, value);
}
std::string_view to_string(LiquidDistribution value) {
  return name_of(liquid_distribution_names, value);
}
std::string_view to_string(CapillaryLaw value) {
  return name_of(capillary_law_names, value);
}
std::string_view to_string(GranulationMode value) {
  return name_of(granulation_mode_names, value);
}
std::string_view to_string(VtkFormat value) {
  return name_of(vtk_format_names, value);
}

std::span<const std::string_view> config_keys() {
  return known_keys();
}

void check_toml_text(std::string_view text, std::string_view source_name) {
  // Where the scan is: outside any string (`close` empty), in a comment, or in a string that
  // ends at `close` (a quote, an apostrophe, or three of either), where a backslash escapes in
  // the quoted (basic) ones.
  bool comment = false;
  std::string_view close;
  std::size_t line = 1, line_start = 0;
  const auto at = [&](std::size_t k, std::string_view what) {
    return text.substr(k, what.size()) == what;
  };
  for (std::size_t k = 0; k < text.size(); ++k) {
    const char c = text[k];
    if (c == '\n') {
      ++line;
      line_start = k + 1;
      comment = false;
      if (close.size() == 1)
        close = {}; // a single-line string left open is toml++'s error to report
      continue;
    }
    if (static_cast<unsigned char>(c) >= 0x80 && !comment) {
      // Decode the code point for the message; a sequence that is not valid UTF-8 (a stray
      // continuation byte, a cut or overlong sequence, a Latin-1 byte) is named as bytes.
      const auto b0 = static_cast<unsigned char>(c);
      const std::size_t extra = b0 >= 0xF8   ? 9
                                : b0 >= 0xF0 ? 3
                                : b0 >= 0xE0 ? 2
                                : b0 >= 0xC2 ? 1
                                             : 9;
      bool valid = extra <= 3 && k + extra < text.size();
      std::uint32_t cp = valid ? b0 & (0x3Fu >> extra) : b0;
      for (std::size_t e = 1; valid && e <= extra; ++e) {
        const auto b = static_cast<unsigned char>(text[k + e]);
        valid = (b & 0xC0u) == 0x80u;
        cp = (cp << 6) | (b & 0x3Fu);
      }
      const std::uint32_t least[] = {0, 0x80, 0x800, 0x10000};
      valid = valid && cp >= least[extra] && cp <= 0x10FFFF && (cp < 0xD800 || cp > 0xDFFF);
      std::string what;
      if (valid) {
        what = fmt::format("non-ASCII character U+{:04X}", cp);
      } else {
        what = "bytes that are not valid UTF-8 (";
        for (std::size_t e = 0; e < 4 && k + e < text.size() &&
                                (e == 0 || static_cast<unsigned char>(text[k + e]) >= 0x80);
             ++e)
          what +=
              fmt::format("{}0x{:02X}", e == 0 ? "" : " ", static_cast<unsigned char>(text[k + e]));
        what += "; is the file in another encoding?)";
      }
      throw Error(fmt::format(
          "{}:{}:{}: {} outside a comment: keys and values of a granudrum file are ASCII "
          "(write um for a micrometre, or move the text into a # comment)",
          source_name, line, k - line_start + 1, what));
    }
    if (comment)
      continue;
    if (close.empty()) {
      if (c == '#') {
        comment = true;
      } else if (c == '"' || c == '\'') {
        const std::string_view triple = c == '"' ? "\"\"\"" : "'''";
        close = at(k, triple) ? triple : triple.substr(0, 1);
        k += close.size() - 1;
      }
    } else if (c == '\\' && close[0] == '"') {
      // Only an escaped quote or backslash could be taken for the end; anything else (a
      // non-ASCII byte among them) is scanned as usual.
      if (k + 1 < text.size() && (text[k + 1] == '"' || text[k + 1] == '\\'))
        ++k;
    } else if (at(k, close)) {
      k += close.size() - 1;
      close = {};
    }
  }
}

Config parse_config(std::string_view toml_text, std::string_view source_name,
                    std::span<const std::string> overrides) {
  check_toml_text(toml_text, source_name);
  toml::table root;
  try {
    root = toml::parse(toml_text, source_name);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}:{}:{}: TOML syntax error: {}", source_name, e.source().begin.line,
                            e.source().begin.column, e.description()));
  }
  std::vector<std::string> errors;
  OverrideOrigins origins;
  apply_overrides(root, overrides, source_name, origins, errors);
  Reader reader(root, source_name, origins, errors);
  check_structure(root, "", reader);
  Given given;
  Config config = read(reader, given);
  if (errors.empty()) {
    derive(config, given, reader);
  }
  if (errors.empty()) {
    cross_check(config, reader);
    check_liquid_addition(config, reader);
  }
  if (!errors.empty()) {
    throw_errors(errors, source_name);
  }
  return config;
}

Config load_config(const std::filesystem::path& path, std::span<const std::string> overrides) {
  require_readable_regular_file(path, "the configuration file");
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw Error(fmt::format("cannot read the configuration file '{}'", path.string()));
  }
  std::ostringstream text;
  text << in.rdbuf();
  Config config = parse_config(text.str(), path.string(), overrides);
  if (!config.drum.stl_file.empty()) {
    const std::filesystem::path stl(config.drum.stl_file);
    if (stl.is_relative()) {
      // Relative to the configuration file, so a resolved copy elsewhere still finds it.
      config.drum.stl_file =
          std::filesystem::absolute(path.parent_path() / stl).lexically_normal().string();
    }
  }
  return config;
}

Config default_config() {
  return parse_config("", "<defaults>");
}

std::string to_toml(const Config& c) {
  TomlWriter w;
  w.comment("granudrum configuration, fully resolved. Lines '# key = value  # ...' are derived");
  w.comment("from the other keys and are derived again when this file is read.");

  const auto& p = c.particles;
  w.section("particles");
  w.value("count", p.count);
  w.value("density_kg_m3", p.density_kg_m3);
  if (p.size_input == SizeInput::d_min) {
    w.value("d_min_m", p.d_min_m);
    w.derived("mean_diameter_m", p.mean_diameter_m, "number-mean <d> of the distribution");
  } else {
    w.value("mean_diameter_m", p.mean_diameter_m);
    w.derived("d_min_m", p.d_min_m, "from mean_diameter_m, alpha and the distribution");
  }
  w.value("alpha", p.alpha);
  w.derived("d_max_m", p.d_max_m, "alpha d_min");
  w.value("distribution", to_string(p.distribution));
  w.value("seed", p.seed);

  w.section("contact");
  for (const auto& lk : law_keys) {
    w.value(lk.name, c.contact.particle.*lk.field);
  }
  w.section("contact.wall");
  for (const auto& lk : law_keys) {
    const double v = c.contact.wall.*lk.field;
    if (v == c.contact.particle.*lk.field) {
      w.derived(lk.name, v, fmt::format("follows contact.{}", lk.name));
    } else {
      w.value(lk.name, v);
    }
  }

  const auto& l = c.liquid;
  w.section("liquid");
  w.value("surface_tension_N_m", l.surface_tension_N_m);
  w.value("contact_angle_deg", l.contact_angle_deg);
  w.value("viscosity_Pa_s", l.viscosity_Pa_s);
  w.value("liquid_content", l.liquid_content);
  w.value("distribution", to_string(l.distribution));
  w.value("capillary_law", to_string(l.capillary_law));
  if (l.asperity_m == 5e-4 * p.d_min_m) {
    w.derived("asperity_m", l.asperity_m, "5e-4 d_min");
  } else {
    w.value("asperity_m", l.asperity_m);
  }
  w.value("coulomb_includes_capillary", l.coulomb_includes_capillary);

  const auto& dr = c.drum;
  w.section("drum");
  if (dr.size_input == DrumSizeInput::diameter) {
    w.value("diameter_m", dr.diameter_m);
    w.derived("fill_level", dr.fill_level, "expected from fill.packing_fraction_guess");
  } else {
    w.value("fill_level", dr.fill_level);
    w.derived("diameter_m", dr.diameter_m,
              "sized from the particles, fill_level and fill.packing_fraction_guess");
  }
  if (dr.length_m == dr.diameter_m) {
    w.derived("length_m", dr.length_m, "follows diameter_m");
  } else {
    w.value("length_m", dr.length_m);
  }
  w.value("n_facets", dr.n_facets);
  if (dr.rotation_input == RotationInput::froude) {
    w.value("froude", dr.froude);
    w.derived("omega_rad_s", dr.omega_rad_s, "sqrt(2 g Fr / d_c)");
  } else {
    w.value("omega_rad_s", dr.omega_rad_s);
    w.derived("froude", dr.froude, "omega^2 d_c / (2 g)");
  }
  w.value("stl_file", dr.stl_file);
  w.value("stl_scale_to_m", dr.stl_scale_to_m);
  w.value("gravity_m_s2", dr.gravity_m_s2);

  const auto& f = c.fill;
  w.section("fill");
  w.value("ke_per_particle_J", f.ke_per_particle_J);
  w.value("max_time_s", f.max_time_s);
  w.value("insertion_height_fraction", f.insertion_height_fraction);
  w.value("packing_fraction_guess", f.packing_fraction_guess);

  const auto& g = c.granulation;
  w.section("granulation");
  w.value("enabled", g.enabled);
  w.value("n_granule", g.n_granule);
  w.value("n_wet", g.n_wet);
  w.value("disappear_threshold", g.disappear_threshold);
  w.value("wet_after_rotations", g.wet_after_rotations);
  w.value("mode", to_string(g.mode));
  w.value("wet_fraction", g.wet_fraction);
  w.value("min_granule_size", g.min_granule_size);

  const auto& sp = c.spray;
  w.section("spray");
  w.value("rate_m3_s", sp.rate_m3_s);
  w.value("x_over_radius", sp.x_over_radius);
  w.value("width_over_radius", sp.width_over_radius);
  w.value("axial_start_fraction", sp.axial_start_fraction);
  w.value("axial_end_fraction", sp.axial_end_fraction);
  w.value("start_rotations", sp.start_rotations);
  w.value("stop_rotations", sp.stop_rotations);
  w.value("droplet_volume_m3", sp.droplet_volume_m3);

  const auto& dp = c.drip;
  w.section("drip");
  w.value("drops", dp.drops);
  w.value("drop_volume_m3", dp.drop_volume_m3);
  w.value("start_rotations", dp.start_rotations);
  w.value("interval_rotations", dp.interval_rotations);
  w.value("x_over_radius", dp.x_over_radius);
  w.value("axial_fraction", dp.axial_fraction);

  const auto& r = c.run;
  w.section("run");
  w.value("rotations", r.rotations);
  if (r.dt_s) {
    w.value("dt_s", *r.dt_s);
  } else {
    w.value("dt_s", std::string_view("auto"));
  }
  w.value("dt_safety", r.dt_safety);
  w.value("sample_every_steps", r.sample_every_steps);
  w.value("snapshot_every_rotations", r.snapshot_every_rotations);
  w.value("checkpoint_every_rotations", r.checkpoint_every_rotations);
  w.value("seed", r.seed);
  w.value("threads", r.threads);
  w.value("skin_fraction", r.skin_fraction);

  w.section("output");
  w.value("vtk", c.output.vtk);
  w.value("vtk_format", to_string(c.output.vtk_format));
  w.value("picture", c.output.picture);
  return w.take();
}

nlohmann::json to_json(const Config& c) {
  nlohmann::json j;
  const auto& p = c.particles;
  j["particles"] = {
      {"count", p.count},
      {"density_kg_m3", p.density_kg_m3},
      {"size_input", p.size_input == SizeInput::d_min ? "d_min_m" : "mean_diameter_m"},
      {"d_min_m", p.d_min_m},
      {"mean_diameter_m", p.mean_diameter_m},
      {"d_max_m", p.d_max_m},
      {"alpha", p.alpha},
      {"distribution", to_string(p.distribution)},
      {"seed", p.seed},
  };
  auto law = [](const ContactLawConfig& law_config) {
    nlohmann::json out;
    for (const auto& lk : law_keys) {
      out[std::string(lk.name)] = law_config.*lk.field;
    }
    return out;
  };
  j["contact"] = law(c.contact.particle);
  j["contact"]["wall"] = law(c.contact.wall);
  const auto& l = c.liquid;
  j["liquid"] = {
      {"surface_tension_N_m", l.surface_tension_N_m},
      {"contact_angle_deg", l.contact_angle_deg},
      {"viscosity_Pa_s", l.viscosity_Pa_s},
      {"liquid_content", l.liquid_content},
      {"distribution", to_string(l.distribution)},
      {"capillary_law", to_string(l.capillary_law)},
      {"asperity_m", l.asperity_m},
      {"coulomb_includes_capillary", l.coulomb_includes_capillary},
  };
  const auto& dr = c.drum;
  j["drum"] = {
      {"size_input", dr.size_input == DrumSizeInput::diameter ? "diameter_m" : "fill_level"},
      {"diameter_m", dr.diameter_m},
      {"fill_level", dr.fill_level},
      {"length_m", dr.length_m},
      {"n_facets", dr.n_facets},
      {"rotation_input", dr.rotation_input == RotationInput::froude ? "froude" : "omega_rad_s"},
      {"froude", dr.froude},
      {"omega_rad_s", dr.omega_rad_s},
      {"stl_file", dr.stl_file},
      {"stl_scale_to_m", dr.stl_scale_to_m},
      {"gravity_m_s2", dr.gravity_m_s2},
  };
  const auto& f = c.fill;
  j["fill"] = {
      {"ke_per_particle_J", f.ke_per_particle_J},
      {"max_time_s", f.max_time_s},
      {"insertion_height_fraction", f.insertion_height_fraction},
      {"packing_fraction_guess", f.packing_fraction_guess},
  };
  const auto& g = c.granulation;
  j["granulation"] = {
      {"enabled", g.enabled},
      {"n_granule", g.n_granule},
      {"n_wet", g.n_wet},
      {"disappear_threshold", g.disappear_threshold},
      {"wet_after_rotations", g.wet_after_rotations},
      {"mode", to_string(g.mode)},
      {"wet_fraction", g.wet_fraction},
      {"min_granule_size", g.min_granule_size},
  };
  const auto& sp = c.spray;
  j["spray"] = {
      {"rate_m3_s", sp.rate_m3_s},
      {"x_over_radius", sp.x_over_radius},
      {"width_over_radius", sp.width_over_radius},
      {"axial_start_fraction", sp.axial_start_fraction},
      {"axial_end_fraction", sp.axial_end_fraction},
      {"start_rotations", sp.start_rotations},
      {"stop_rotations", sp.stop_rotations},
      {"droplet_volume_m3", sp.droplet_volume_m3},
  };
  const auto& dp = c.drip;
  j["drip"] = {
      {"drops", dp.drops},
      {"drop_volume_m3", dp.drop_volume_m3},
      {"start_rotations", dp.start_rotations},
      {"interval_rotations", dp.interval_rotations},
      {"x_over_radius", dp.x_over_radius},
      {"axial_fraction", dp.axial_fraction},
  };
  const auto& r = c.run;
  j["run"] = {
      {"rotations", r.rotations},
      {"dt_s", r.dt_s ? nlohmann::json(*r.dt_s) : nlohmann::json("auto")},
      {"dt_safety", r.dt_safety},
      {"sample_every_steps", r.sample_every_steps},
      {"snapshot_every_rotations", r.snapshot_every_rotations},
      {"checkpoint_every_rotations", r.checkpoint_every_rotations},
      {"seed", r.seed},
      {"threads", r.threads},
      {"skin_fraction", r.skin_fraction},
  };
  j["output"] = {{"vtk", c.output.vtk},
                 {"vtk_format", to_string(c.output.vtk_format)},
                 {"picture", c.output.picture}};
  return j;
}

} // namespace granudrum
