// What the schema makes besides the reader: the key lists, the TOML and JSON writers, the
// keywords of the choices and the rows docs/config.md must show (config_schema.hpp).
#include "granudrum/io/config_schema.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <type_traits>

namespace granudrum::schema {
namespace {

template <class E>
std::string_view name_of(E value) {
  for (const auto& [name, e] : choices_of<E>()) {
    if (e == value) {
      return name;
    }
  }
  return "?";
}

// "−1" rather than "-1": docs/config.md writes a minus sign.
std::string doc_number(double v) {
  const std::string s = fmt::format("{}", v);
  return s.starts_with('-') ? "−" + s.substr(1) : s;
}

} // namespace

std::string Range::describe() const {
  if (lo != -inf && hi != inf) {
    return fmt::format("in {}{}, {}{}", lo_inclusive ? '[' : '(', lo, hi, hi_inclusive ? ']' : ')');
  }
  if (lo != -inf) {
    return fmt::format("{} {}", lo_inclusive ? ">=" : ">", lo);
  }
  if (hi != inf) {
    return fmt::format("{} {}", hi_inclusive ? "<=" : "<", hi);
  }
  return "finite";
}

std::string Range::describe_for_docs() const {
  if (lo != -inf && hi != inf) {
    return fmt::format("{}{}, {}{}", lo_inclusive ? "[" : "(", doc_number(lo), doc_number(hi),
                       hi_inclusive ? "]" : ")");
  }
  if (lo != -inf) {
    return fmt::format("{} {}", lo_inclusive ? "≥" : ">", doc_number(lo));
  }
  if (hi != inf) {
    return fmt::format("{} {}", hi_inclusive ? "≤" : "<", doc_number(hi));
  }
  return "finite";
}

// ---------------------------------------------------------------------------------------------
// The key lists.

namespace {

struct KeyLists {
  std::vector<std::string> sections;
  std::vector<std::string> keys;
  std::vector<std::pair<std::string, std::string>> exclusive;
};

KeyLists make_key_lists() {
  KeyLists out;
  const Config config;
  for_each_section(
      config, [&](std::string_view name, const auto&, const auto& fields, const auto wall) {
        out.sections.emplace_back(name);
        for_each_field(fields, [&](const auto& f) {
          out.keys.push_back(fmt::format("{}.{}", name, f.key));
          if (!f.excludes.empty()) {
            out.exclusive.emplace_back(out.keys.back(), fmt::format("{}.{}", name, f.excludes));
          }
        });
        if constexpr (has_wall<decltype(wall)>) {
          out.sections.push_back(fmt::format("{}.wall", name));
          for_each_field(fields, [&](const auto& f) {
            out.keys.push_back(fmt::format("{}.wall.{}", name, f.key));
          });
        }
      });
  return out;
}

const KeyLists& key_lists() {
  static const KeyLists lists = make_key_lists();
  return lists;
}

std::vector<std::string_view> views_of(const std::vector<std::string>& names) {
  return {names.begin(), names.end()};
}

} // namespace

std::span<const std::string_view> section_names() {
  static const std::vector<std::string_view> names = views_of(key_lists().sections);
  return names;
}

std::span<const std::string_view> key_names() {
  static const std::vector<std::string_view> names = views_of(key_lists().keys);
  return names;
}

std::span<const std::pair<std::string, std::string>> exclusive_pairs() {
  return key_lists().exclusive;
}

// ---------------------------------------------------------------------------------------------
// Writing TOML.

namespace {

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

// A value as TOML text, by the member's type.
template <class T>
std::string toml_value(const T& v) {
  if constexpr (std::is_same_v<T, double>) {
    return toml_float(v);
  } else if constexpr (std::is_same_v<T, bool>) {
    return v ? "true" : "false";
  } else if constexpr (std::is_integral_v<T>) {
    return fmt::format("{}", v);
  } else if constexpr (std::is_same_v<T, std::string>) {
    return toml_string(v);
  } else if constexpr (std::is_enum_v<T>) {
    return toml_string(name_of(v));
  } else {
    static_assert(std::is_same_v<T, std::optional<double>>);
    return v ? toml_float(*v) : toml_string("auto");
  }
}

} // namespace

class TomlWriter {
public:
  void section(std::string_view name) {
    if (!out_.empty()) {
      out_ += '\n';
    }
    out_ += fmt::format("[{}]\n", name);
  }
  void line(std::string_view key, std::string_view text) {
    out_ += fmt::format("{} = {}\n", key, text);
  }
  void value(std::string_view key, double v) { line(key, toml_float(v)); }
  /// A value that follows from the others: a comment, so it is derived again when read back.
  void derived(std::string_view key, double v, std::string_view why) {
    out_ += fmt::format("# {} = {}  # {}\n", key, toml_float(v), why);
  }
  void comment(std::string_view text) { out_ += fmt::format("# {}\n", text); }
  std::string take() { return std::move(out_); }

private:
  std::string out_;
};

namespace {

// One key of an alternative pair as given, the other as a derived comment (read back, it is
// derived again): `a` when `a_given`, else `b`.
struct PairKey {
  std::string_view key;
  double value;
  std::string_view why; ///< how it follows from the other when derived
};
void write_pair(TomlWriter& w, bool a_given, const PairKey& a, const PairKey& b) {
  const PairKey& given = a_given ? a : b;
  const PairKey& derived = a_given ? b : a;
  w.value(given.key, given.value);
  w.derived(derived.key, derived.value, derived.why);
}

} // namespace

void write_particle_size(TomlWriter& w, const Config& c) {
  const auto& p = c.particles;
  write_pair(w, p.size_input == SizeInput::d_min,
             {"d_min_m", p.d_min_m, "from mean_diameter_m, alpha and the distribution"},
             {"mean_diameter_m", p.mean_diameter_m, "number-mean <d> of the distribution"});
}

void write_alpha(TomlWriter& w, const Config& c) {
  w.value("alpha", c.particles.alpha);
  w.derived("d_max_m", c.particles.d_max_m, "alpha d_min");
}

void write_asperity(TomlWriter& w, const Config& c) {
  const double asperity = c.liquid.asperity_m;
  if (asperity == 5e-4 * c.particles.d_min_m) {
    w.derived("asperity_m", asperity, "5e-4 d_min");
  } else {
    w.value("asperity_m", asperity);
  }
}

void write_drum_size(TomlWriter& w, const Config& c) {
  const auto& dr = c.drum;
  write_pair(w, dr.size_input == DrumSizeInput::diameter,
             {"diameter_m", dr.diameter_m,
              "sized from the particles, fill_level and fill.packing_fraction_guess"},
             {"fill_level", dr.fill_level, "expected from fill.packing_fraction_guess"});
}

void write_drum_length(TomlWriter& w, const Config& c) {
  if (c.drum.length_m == c.drum.diameter_m) {
    w.derived("length_m", c.drum.length_m, "follows diameter_m");
  } else {
    w.value("length_m", c.drum.length_m);
  }
}

void write_rotation(TomlWriter& w, const Config& c) {
  const auto& dr = c.drum;
  write_pair(w, dr.rotation_input == RotationInput::froude,
             {"froude", dr.froude, "omega^2 d_c / (2 g)"},
             {"omega_rad_s", dr.omega_rad_s, "sqrt(2 g Fr / d_c)"});
}

namespace {

// [contact.wall]: a value equal to the particle one is written as following it.
template <class Fields, class Law>
void write_wall(TomlWriter& w, std::string_view name, const Fields& fields, const Law& particle,
                const Law& wall) {
  w.section(fmt::format("{}.wall", name));
  for_each_field(fields, [&](const auto& f) {
    const auto v = wall.*f.member;
    if (v == particle.*f.member) {
      w.derived(f.key, v, fmt::format("follows {}.{}", name, f.key));
    } else {
      w.line(f.key, toml_value(v));
    }
  });
}

std::string write_toml(const Config& c) {
  TomlWriter w;
  w.comment("granudrum configuration, fully resolved. Lines '# key = value  # ...' are derived");
  w.comment("from the other keys and are derived again when this file is read.");
  for_each_section(
      c, [&](std::string_view name, const auto& section, const auto& fields, const auto wall) {
        w.section(name);
        for_each_field(fields, [&](const auto& f) {
          if (f.toml != nullptr) {
            f.toml(w, c);
          } else {
            w.line(f.key, toml_value(section.*f.member));
          }
        });
        if constexpr (has_wall<decltype(wall)>) {
          write_wall(w, name, fields, section, *wall);
        }
      });
  return w.take();
}

// ---------------------------------------------------------------------------------------------
// Writing JSON.

template <class T>
nlohmann::json json_value(const T& v) {
  if constexpr (std::is_enum_v<T>) {
    return name_of(v);
  } else if constexpr (std::is_same_v<T, std::optional<double>>) {
    return v ? nlohmann::json(*v) : nlohmann::json("auto");
  } else {
    return v;
  }
}

template <class Fields, class S>
nlohmann::json json_section(const Fields& fields, const S& section) {
  nlohmann::json out = nlohmann::json::object();
  for_each_field(fields,
                 [&](const auto& f) { out[std::string(f.key)] = json_value(section.*f.member); });
  return out;
}

// The values that are no key: which key of each pair was given, and d_max.
void add_derived_json(nlohmann::json& j, const Config& c) {
  const auto& p = c.particles;
  j["particles"]["size_input"] = p.size_input == SizeInput::d_min ? "d_min_m" : "mean_diameter_m";
  j["particles"]["d_max_m"] = p.d_max_m;
  const auto& dr = c.drum;
  j["drum"]["size_input"] = dr.size_input == DrumSizeInput::diameter ? "diameter_m" : "fill_level";
  j["drum"]["rotation_input"] =
      dr.rotation_input == RotationInput::froude ? "froude" : "omega_rad_s";
}

nlohmann::json write_json(const Config& c) {
  nlohmann::json j;
  for_each_section(
      c, [&](std::string_view name, const auto& section, const auto& fields, const auto wall) {
        auto& out = j[std::string(name)];
        out = json_section(fields, section);
        if constexpr (has_wall<decltype(wall)>) {
          out["wall"] = json_section(fields, *wall);
        }
      });
  add_derived_json(j, c);
  return j;
}

// ---------------------------------------------------------------------------------------------
// The rows of docs/config.md.

// "kg/m^3" -> "kg/m³", "N s/m" -> "N·s/m", "deg" -> "°", "" -> "–".
std::string doc_unit(std::string_view unit) {
  if (unit.empty()) {
    return "–";
  }
  std::string out;
  for (std::size_t k = 0; k < unit.size(); ++k) {
    const auto rest = unit.substr(k);
    if (rest.starts_with("^3") || rest.starts_with("^2")) {
      out += rest[1] == '3' ? "³" : "²";
      ++k;
    } else if (rest.starts_with("deg")) {
      out += "°";
      k += 2;
    } else {
      out += unit[k] == ' ' ? std::string("·") : std::string(1, unit[k]);
    }
  }
  return out;
}

template <class E>
std::string doc_keywords() {
  std::string out;
  for (const auto& [name, e] : choices_of<E>()) {
    out += fmt::format("{}`\"{}\"`", out.empty() ? "" : ", ", name);
  }
  return out;
}

// The allowed values and the default of a field, by its member's type.
template <class S, class T>
void describe_value(const Field<S, T>& f, const T& fallback, DocRow& row) {
  if constexpr (std::is_same_v<T, double>) {
    row.allowed = f.range.describe_for_docs();
    row.default_number = fallback;
  } else if constexpr (std::is_same_v<T, std::optional<double>>) {
    row.allowed = fmt::format("{} or `\"auto\"`", f.range.describe_for_docs());
    row.default_number = fallback;
  } else if constexpr (std::is_same_v<T, bool>) {
    row.allowed = "boolean";
    row.default_text = fallback ? "true" : "false";
  } else if constexpr (std::is_integral_v<T>) {
    row.allowed = f.hi == max_count ? fmt::format("integer ≥ {}", f.lo)
                                    : fmt::format("integer {} … {}", f.lo, f.hi);
    row.default_number = static_cast<double>(fallback);
  } else if constexpr (std::is_same_v<T, std::string>) {
    row.allowed = "string";
    row.default_text = fmt::format("`\"{}\"`", fallback);
  } else {
    row.allowed = doc_keywords<T>();
    row.default_text = fmt::format("`\"{}\"`", name_of(fallback));
  }
}

} // namespace

std::vector<DocRow> doc_rows() {
  std::vector<DocRow> rows;
  const Config config;
  // [contact.wall] has no table of its own: docs/config.md says it has [contact]'s keys.
  for_each_section(config,
                   [&](std::string_view name, const auto& section, const auto& fields, const auto) {
                     for_each_field(fields, [&](const auto& f) {
                       DocRow row;
                       row.section = name;
                       row.key = f.key;
                       row.meaning = f.doc.meaning;
                       row.unit = f.doc.unit.empty() ? doc_unit(f.unit) : std::string(f.doc.unit);
                       row.symbol = f.doc.symbol;
                       describe_value(f, section.*f.member, row);
                       if (!f.doc.default_text.empty()) {
                         row.default_number.reset();
                         row.default_text = f.doc.default_text;
                       }
                       rows.push_back(std::move(row));
                     });
                   });
  return rows;
}

} // namespace granudrum::schema

namespace granudrum {

std::string to_toml(const Config& config) {
  return schema::write_toml(config);
}

nlohmann::json to_json(const Config& config) {
  return schema::write_json(config);
}

std::span<const std::string_view> config_keys() {
  return schema::key_names();
}

std::string_view to_string(SizeDistributionKind value) {
  return schema::name_of(value);
}
std::string_view to_string(LiquidDistribution value) {
  return schema::name_of(value);
}
std::string_view to_string(CapillaryLaw value) {
  return schema::name_of(value);
}
std::string_view to_string(GranulationMode value) {
  return schema::name_of(value);
}
std::string_view to_string(VtkFormat value) {
  return schema::name_of(value);
}

} // namespace granudrum
