// Config parsing: the checked reader driven by the schema (config_schema.hpp), the overrides,
// the derived values and the cross-checks. Every problem of a document is collected and reported
// at once, each message naming the key by its full dotted path, the value and what is allowed.
#include "granudrum/io/config.hpp"
#include "granudrum/io/config_schema.hpp"
#include "granudrum/io/run_folder.hpp"

#include "granudrum/core/circular_segment.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"

#include <fmt/format.h>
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

using schema::Range;

bool is_section(std::string_view path) {
  const auto names = schema::section_names();
  return std::find(names.begin(), names.end(), path) != names.end();
}

bool is_key(std::string_view path) {
  const auto keys = schema::key_names();
  return std::find(keys.begin(), keys.end(), path) != keys.end();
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
  E choice(std::string_view key, E fallback, schema::Choices<E> choices) {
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

  /// run.dt_s: a number of seconds in `range`, or "auto" (nullopt).
  std::optional<double> time_step(std::string_view key, std::optional<double> fallback, Range range,
                                  std::string_view unit) {
    const auto* node = find(key);
    if (node == nullptr) {
      return fallback;
    }
    if (const auto* s = node->as_string()) {
      if (s->get() == "auto") {
        return std::nullopt;
      }
      fail(key, fmt::format("{} = \"{}\" is not valid: it must be a number {}{} or \"auto\"", key,
                            s->get(), range.describe(), with_unit(unit)));
      return fallback;
    }
    if (!node->is_number()) {
      wrong_type(key, *node, fmt::format("a number ({}) or the string \"auto\"", unit));
      return fallback;
    }
    return number(key, fallback.value_or(1e-7), range, unit);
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
      reader.fail(path, fmt::format("unknown section '{}'{}", path,
                                    suggestion(path, schema::section_names())));
    } else {
      reader.fail(path,
                  fmt::format("unknown key '{}'{}", path, suggestion(path, schema::key_names())));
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
                                     suggestion(key, schema::key_names())));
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
    for (const auto& [a, b] : schema::exclusive_pairs()) {
      const std::string_view other = key == a   ? std::string_view(b)
                                     : key == b ? std::string_view(a)
                                                : std::string_view{};
      if (!other.empty() && !origins.contains(other)) {
        table->erase(leaf_of(other));
      }
    }
    origins.insert_or_assign(key, text);
  }
}

// ---------------------------------------------------------------------------------------------
// Reading the sections, key by key from the schema. A key whose default follows other keys
// (particles.mean_diameter_m, drum.length_m, a [contact.wall] key...) is read like the others;
// derive() asks the reader whether it was given.

void check_exclusive(Reader& r, std::string_view a, std::string_view b, std::string_view hint) {
  if (r.has(a) && r.has(b)) {
    r.fail(b, fmt::format("both {} and {} are given; give only one of them ({})", a, b, hint));
  }
}

// The value of one key by its member's type, `fallback` when it is absent or wrong.
template <class S, class T>
T read_value(Reader& r, const std::string& key, const schema::Field<S, T>& f, const T& fallback) {
  if constexpr (std::is_same_v<T, double>) {
    return r.number(key, fallback, f.range, f.unit);
  } else if constexpr (std::is_same_v<T, std::optional<double>>) {
    return r.time_step(key, fallback, f.range, f.unit);
  } else if constexpr (std::is_same_v<T, bool>) {
    return r.boolean(key, fallback);
  } else if constexpr (std::is_integral_v<T>) {
    return static_cast<T>(r.integer(key, static_cast<std::int64_t>(fallback), f.lo, f.hi));
  } else if constexpr (std::is_same_v<T, std::string>) {
    return r.string(key, fallback);
  } else {
    return r.choice<T>(key, fallback, schema::choices_of<T>());
  }
}

template <class S, class T>
void read_field(Reader& r, std::string_view section, const schema::Field<S, T>& f, S& into) {
  const std::string key = fmt::format("{}.{}", section, f.key);
  if (!f.excludes.empty()) {
    check_exclusive(r, key, fmt::format("{}.{}", section, f.excludes), f.exclusive_hint);
  }
  into.*f.member = read_value(r, key, f, S{}.*f.member);
}

// Every key in the schema's order; a [contact.wall] key right after its [contact] twin.
Config read(Reader& r) {
  Config c;
  schema::for_each_section(
      c, [&](std::string_view name, auto& section, const auto& fields, auto wall) {
        const std::string wall_name = fmt::format("{}.wall", name);
        schema::for_each_field(fields, [&](const auto& f) {
          read_field(r, name, f, section);
          if constexpr (schema::has_wall<decltype(wall)>) {
            read_field(r, wall_name, f, *wall);
          }
        });
      });
  return c;
}

// ---------------------------------------------------------------------------------------------
// Derived values: the one place where a value follows from others.

// The bed's cross-section over R^2 at fill level s = 2h/d_c = h/R: a circular segment.
double segment_area_ratio(double s) {
  if (s < thin_segment_limit)
    return thin_segment_area_ratio(s);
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

// The drum's diameter, length and fill level: one of diameter_m / fill_level sizes it.
void derive_drum_size(Config& c, Reader& r) {
  const auto& p = c.particles;
  auto& dr = c.drum;
  const double bed_volume = static_cast<double>(p.count) *
                            mean_volume_ratio(p.alpha, p.distribution) * p.d_min_m * p.d_min_m *
                            p.d_min_m / c.fill.packing_fraction_guess;
  const bool length_given = r.has("drum.length_m");
  if (r.has("drum.diameter_m")) {
    dr.size_input = DrumSizeInput::diameter;
    if (!length_given) {
      dr.length_m = dr.diameter_m;
    }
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
    return;
  }
  dr.size_input = DrumSizeInput::fill_level; // fill_level is given or its default
  if (!dr.stl_file.empty()) {
    r.fail("drum.stl_file",
           "drum.stl_file is given but drum.diameter_m is not: give drum.diameter_m (the d_c "
           "of the Froude number); drum.fill_level sizes the built-in cylinder only");
  }
  const auto diameter_for = [&](double fill_level) {
    const double area_ratio = segment_area_ratio(fill_level);
    if (length_given)
      return 2.0 * std::sqrt(bed_volume / (area_ratio * dr.length_m)); // V_bed = R^2 A(s_f) L
    return 2.0 * std::cbrt(bed_volume / (2.0 * area_ratio)); // V_bed = R^2 A(s_f) 2R, L = d_c
  };
  dr.diameter_m = diameter_for(dr.fill_level);
  if (!length_given)
    dr.length_m = dr.diameter_m;
  // The bed's depth h = s_f d_c / 2 grows with s_f (as sqrt(s_f) for a thin bed). One thinner
  // than its largest particle cannot be poured: a fill level of 1e-9 asks for a drum of metres
  // whose fill never ends.
  const double d_max = p.alpha * p.d_min_m;
  const auto depth_for = [&](double fill_level) {
    return 0.5 * fill_level * diameter_for(fill_level);
  };
  if (depth_for(dr.fill_level) < d_max) {
    double lo = dr.fill_level, hi = 2.0;
    for (int k = 0; k < 100; ++k)
      (depth_for(0.5 * (lo + hi)) < d_max ? lo : hi) = 0.5 * (lo + hi);
    const double unit = std::pow(10.0, std::floor(std::log10(hi)) - 2.0); // three digits, up
    hi = std::ceil(hi / unit) * unit;
    r.fail("drum.fill_level",
           fmt::format("drum.fill_level = {} makes a bed {:.3g} m deep in a drum of {:.3g} m, "
                       "thinner than its largest particle ({:.3g} m): give drum.fill_level >= "
                       "{:.3g} (or drum.diameter_m)",
                       dr.fill_level, depth_for(dr.fill_level), dr.diameter_m, d_max, hi));
  }
}

// The keys whose values follow others when they are not given; each read value is in its member
// already (config_schema.hpp), so only the absent ones are computed here.
void derive(Config& c, Reader& r) {
  auto& p = c.particles;
  const double ratio = mean_diameter_ratio(p.alpha, p.distribution);
  if (r.has("particles.mean_diameter_m")) {
    p.size_input = SizeInput::mean_diameter;
    p.d_min_m = p.mean_diameter_m / ratio;
  } else {
    p.size_input = SizeInput::d_min;
    p.mean_diameter_m = p.d_min_m * ratio;
  }
  p.d_max_m = p.alpha * p.d_min_m;

  schema::for_each_field(schema::contact_fields, [&](const auto& f) {
    if (!r.has(fmt::format("contact.wall.{}", f.key))) {
      c.contact.wall.*f.member = c.contact.particle.*f.member;
    }
  });

  // docs/study.md §3: delta_n0 = 5e-4 d_min.
  if (!r.has("liquid.asperity_m")) {
    c.liquid.asperity_m = 5e-4 * p.d_min_m;
  } else if (c.liquid.asperity_m >= p.d_min_m) {
    r.fail("liquid.asperity_m",
           fmt::format("liquid.asperity_m = {} is out of range: it must be below "
                       "particles.d_min_m = {} m (the default is 5e-4 d_min)",
                       c.liquid.asperity_m, p.d_min_m));
  }

  derive_drum_size(c, r);

  // docs/study.md §5: Fr = omega^2 d_c/(2g); froude is given or its default.
  auto& dr = c.drum;
  if (r.has("drum.omega_rad_s")) {
    dr.rotation_input = RotationInput::omega;
    dr.froude = dr.omega_rad_s * dr.omega_rad_s * dr.diameter_m / (2.0 * dr.gravity_m_s2);
  } else {
    dr.rotation_input = RotationInput::froude;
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
  if (c.run.sweep_substeps % 2 == 0) {
    r.fail("run.sweep_substeps",
           fmt::format("run.sweep_substeps = {} is out of range: it must be odd (1, 3, 5, ...), "
                       "since the exact pair step of isolated contacts takes the middle substep",
                       c.run.sweep_substeps));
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

// The keys of a spray without a rate or of a dripping without drops act not: at a value other
// than their default they would be silently ignored.
void check_inert_keys(const Config& c, Reader& r) {
  const SprayConfig& sp = c.spray;
  const DripConfig& dp = c.drip;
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
}

// [spray] and [drip]: the liquid added during a run goes to the granule population, so both
// need mode "population"; their keys act only when the spray or the dripping is on.
void check_liquid_addition(const Config& c, Reader& r) {
  check_inert_keys(c, r);
  const SprayConfig& sp = c.spray;
  const DripConfig& dp = c.drip;
  const GranulationConfig& gr = c.granulation;
  const bool spray = sp.rate_m3_s > 0.0, drip = dp.drops > 0;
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

// The non-ASCII byte at text[k] for a message: its code point, or the bytes where they are not
// valid UTF-8.
std::string describe_non_ascii(std::string_view text, std::size_t k) {
  // Decode the code point for the message; a sequence that is not valid UTF-8 (a stray
  // continuation byte, a cut or overlong sequence, a Latin-1 byte) is named as bytes.
  const auto b0 = static_cast<unsigned char>(text[k]);
  const std::size_t extra = b0 >= 0xF8 ? 9 : b0 >= 0xF0 ? 3 : b0 >= 0xE0 ? 2 : b0 >= 0xC2 ? 1 : 9;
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
      what += fmt::format("{}0x{:02X}", e == 0 ? "" : " ", static_cast<unsigned char>(text[k + e]));
    what += "; is the file in another encoding?)";
  }
  return what;
}

} // namespace

// ---------------------------------------------------------------------------------------------
// Public functions.

double LiquidConfig::contact_angle_rad() const {
  return contact_angle_deg * pi / 180.0;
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
      const std::string what = describe_non_ascii(text, k);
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
  Config config = read(reader);
  if (errors.empty()) {
    derive(config, reader);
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

} // namespace granudrum
