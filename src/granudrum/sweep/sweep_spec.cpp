// Sweep files: reading SWEEP.toml with every key checked, expanding the grid into runs with
// stable ids, the bed keys, the --part split and the manifest that a rerun is compared with.
#include "granudrum/sweep/sweep_spec.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/run_folder.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <sstream>

namespace granudrum::sweep {

namespace {

constexpr auto top_level_keys = std::to_array<std::string_view>(
    {"description", "base", "beds", "seed", "threads_per_run", "grid", "linked"});

constexpr auto range_keys =
    std::to_array<std::string_view>({"from", "to", "step", "count", "scale", "values"});

// The pairs of configuration keys of which one replaces the other (as in io/config.cpp).
constexpr std::array<std::pair<std::string_view, std::string_view>, 3> exclusive_pairs = {{
    {"particles.d_min_m", "particles.mean_diameter_m"},
    {"drum.diameter_m", "drum.fill_level"},
    {"drum.froude", "drum.omega_rad_s"},
}};

std::string join(const std::vector<std::string>& parts, std::string_view separator) {
  std::string out;
  for (std::size_t k = 0; k < parts.size(); ++k) {
    if (k > 0)
      out += separator;
    out += parts[k];
  }
  return out;
}

std::string quoted_list(std::span<const std::string_view> names) {
  std::vector<std::string> q;
  for (auto n : names)
    q.push_back(fmt::format("'{}'", n));
  return join(q, ", ");
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j)
    row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0u : 1u)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

bool is_config_key(std::string_view key) {
  const auto keys = config_keys();
  return std::find(keys.begin(), keys.end(), key) != keys.end();
}

// "unknown configuration key 'x' — did you mean 'y'? Keys of [section]: ...".
std::string unknown_config_key(std::string_view key) {
  const auto keys = config_keys();
  std::string_view best;
  std::size_t best_distance = 4;
  for (auto k : keys) {
    const std::size_t d = edit_distance(key, k);
    if (d < best_distance) {
      best_distance = d;
      best = k;
    }
  }
  std::string text = fmt::format("'{}' is not a configuration key", key);
  if (!best.empty())
    text += fmt::format("; did you mean '{}'?", best);
  const auto dot = key.rfind('.');
  const std::string_view section =
      dot == std::string_view::npos ? std::string_view{} : key.substr(0, dot);
  std::vector<std::string_view> same_section;
  for (auto k : keys) {
    if (!section.empty() && k.starts_with(section) && k.size() > section.size() &&
        k[section.size()] == '.' &&
        k.substr(section.size() + 1).find('.') == std::string_view::npos) {
      same_section.push_back(k);
    }
  }
  if (!same_section.empty()) {
    text += fmt::format(" (the keys of [{}]: {})", section, quoted_list(same_section));
  } else {
    text += " (docs/config.md lists every key)";
  }
  return text;
}

std::string where(std::string_view source, const toml::node& node) {
  const auto& s = node.source();
  if (s.begin.line == 0)
    return std::string(source);
  return fmt::format("{}:{}:{}", source, s.begin.line, s.begin.column);
}

std::string toml_string_literal(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else if (c == '\t') {
      out += "\\t";
    } else {
      out += c;
    }
  }
  return out + "\"";
}

// Rounds to 12 significant digits, so that 0.1 + 2 * 0.1 is 0.3 in folder names and values.
double tidy(double v) {
  if (!std::isfinite(v) || v == 0.0)
    return v;
  return std::stod(fmt::format("{:.12g}", v));
}

struct Value {
  std::string text;  // TOML text
  std::string label; // for folder names
};

std::optional<Value> scalar_value(const toml::node& node) {
  if (const auto* i = node.as_integer()) {
    return Value{std::to_string(i->get()), std::to_string(i->get())};
  }
  if (const auto* f = node.as_floating_point()) {
    return Value{toml_double(f->get()), fmt::format("{}", f->get())};
  }
  if (const auto* b = node.as_boolean()) {
    return Value{b->get() ? "true" : "false", b->get() ? "true" : "false"};
  }
  if (const auto* s = node.as_string()) {
    return Value{toml_string_literal(s->get()), s->get()};
  }
  return std::nullopt;
}

std::optional<double> number_of(const toml::node* node) {
  if (node == nullptr)
    return std::nullopt;
  if (const auto* i = node->as_integer())
    return static_cast<double>(i->get());
  if (const auto* f = node->as_floating_point())
    return f->get();
  return std::nullopt;
}

// Records a problem with one grid entry; returns no values, for the caller to return.
struct EntryErrors {
  const toml::node& node;
  const std::string& key;
  std::string_view source;
  std::vector<std::string>& errors;

  std::vector<Value> fail(const std::string& what) const {
    errors.push_back(fmt::format("{}: grid key '{}': {}", where(source, node), key, what));
    return {};
  }
};

// A range {from, to, step}: integers if all three are.
std::vector<Value> step_range(const toml::table& table, double from, double to, double step,
                              const EntryErrors& err) {
  if (!(step > 0.0))
    return err.fail(fmt::format("'step' = {} must be > 0", step));
  if (to < from)
    return err.fail(fmt::format("'to' = {} is below 'from' = {}", to, from));
  const bool integral = table.get("from")->is_integer() && table.get("to")->is_integer() &&
                        table.get("step")->is_integer();
  const double n_steps = std::floor((to - from) / step * (1.0 + 1e-9) + 1e-9);
  if (n_steps > 100000)
    return err.fail("the range has more than 100000 values");
  std::vector<Value> out;
  for (double i = 0; i <= n_steps; i += 1.0) {
    const double v = tidy(from + i * step);
    if (integral) {
      const auto n = static_cast<long long>(std::llround(v));
      out.push_back({std::to_string(n), std::to_string(n)});
    } else {
      out.push_back({toml_double(v), fmt::format("{}", v)});
    }
  }
  return out;
}

// A range {from, to, count, scale}: count values, evenly spaced or (log) in geometric steps.
std::vector<Value> count_range(const toml::node& count_node, double from, double to, bool log,
                               const EntryErrors& err) {
  const auto* count_int = count_node.as_integer();
  if (count_int == nullptr || count_int->get() < 1 || count_int->get() > 100000) {
    return err.fail("'count' must be an integer in [1, 100000]");
  }
  const auto count = count_int->get();
  if (log && !(from > 0.0 && to > 0.0))
    return err.fail("a \"log\" range needs 'from' and 'to' > 0");
  std::vector<Value> out;
  for (long long i = 0; i < count; ++i) {
    const double t = count == 1 ? 0.0 : static_cast<double>(i) / static_cast<double>(count - 1);
    const double v = tidy(log ? from * std::pow(to / from, t) : from + t * (to - from));
    out.push_back({toml_double(v), fmt::format("{}", v)});
  }
  return out;
}

std::vector<Value> read_values(const toml::node& node, const std::string& key,
                               std::string_view source, std::vector<std::string>& errors);

// A range table: {values = [...]}, {from, to, step} or {from, to, count[, scale]}.
std::vector<Value> read_range(const toml::table& table, const EntryErrors& err) {
  for (const auto& [k, sub] : table) {
    if (std::find(range_keys.begin(), range_keys.end(), k.str()) == range_keys.end()) {
      return err.fail(
          fmt::format("unknown range key '{}'; a range has {}", k.str(), quoted_list(range_keys)));
    }
    (void)sub;
  }
  if (const auto* values = table.get("values")) {
    if (table.size() != 1)
      return err.fail("'values' cannot be combined with from/to/step/count/scale");
    if (values->as_array() == nullptr)
      return err.fail("'values' must be a list");
    return read_values(*values, err.key, err.source, err.errors);
  }
  const auto from = number_of(table.get("from"));
  const auto to = number_of(table.get("to"));
  const auto step = number_of(table.get("step"));
  const auto* count_node = table.get("count");
  const auto* scale_node = table.get("scale");
  if (!from || !to)
    return err.fail("a range needs numbers 'from' and 'to'");
  if (step.has_value() == (count_node != nullptr))
    return err.fail("a range needs exactly one of 'step' and 'count'");
  std::string scale = "linear";
  if (scale_node != nullptr) {
    if (scale_node->as_string() == nullptr ||
        (scale_node->as_string()->get() != "linear" && scale_node->as_string()->get() != "log")) {
      return err.fail("'scale' must be \"linear\" or \"log\"");
    }
    scale = scale_node->as_string()->get();
  }
  if (step) {
    if (scale != "linear")
      return err.fail("a \"log\" range is given with 'count', not 'step'");
    return step_range(table, *from, *to, *step, err);
  }
  return count_range(*count_node, *from, *to, scale == "log", err);
}

// The values of one grid entry: a list, a single value, or a range table.
std::vector<Value> read_values(const toml::node& node, const std::string& key,
                               std::string_view source, std::vector<std::string>& errors) {
  const EntryErrors err{node, key, source, errors};
  if (const auto* array = node.as_array()) {
    if (array->empty())
      return err.fail("the list of values is empty");
    std::vector<Value> out;
    for (const auto& element : *array) {
      const auto v = scalar_value(element);
      if (!v)
        return err.fail("a value is not a number, string or boolean");
      out.push_back(*v);
    }
    return out;
  }
  if (const auto v = scalar_value(node))
    return {*v};
  const auto* table = node.as_table();
  if (table == nullptr)
    return err.fail("give a list of values, a value, or a range {from, to, step}");
  return read_range(*table, err);
}

bool is_range_table(const toml::table& t) {
  return t.contains("from") || t.contains("values");
}

struct Entry {
  std::string key;
  const toml::node* node;
};

// Flattens a table of configuration keys into dotted keys: sub-tables are sections, except
// range tables ({from, ...} or {values = ...}) which are values.
void flatten(const toml::table& table, const std::string& prefix, std::vector<Entry>& out,
             bool ranges) {
  for (const auto& [k, node] : table) {
    const std::string key =
        prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    const auto* sub = node.as_table();
    if (sub != nullptr && !(ranges && is_range_table(*sub)) && !is_config_key(key)) {
      flatten(*sub, key, out, ranges);
    } else {
      out.push_back({key, &node});
    }
  }
}

bool before(const toml::node& a, const toml::node& b) {
  const auto& sa = a.source().begin;
  const auto& sb = b.source().begin;
  return sa.line != sb.line ? sa.line < sb.line : sa.column < sb.column;
}

std::string leaf_of(std::string_view key) {
  const auto dot = key.rfind('.');
  return std::string(dot == std::string_view::npos ? key : key.substr(dot + 1));
}

std::string sanitize(std::string_view s) {
  std::string out;
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '+' || c == '-' || c == '_';
    out += ok ? c : '_';
  }
  return out;
}

// Inserts a value at a dotted key of a document, replacing the other key of an exclusive pair.
void set_in_document(toml::table& root, std::string_view key, const toml::node& value) {
  toml::table* table = &root;
  std::string_view rest = key;
  for (auto dot = rest.find('.'); dot != std::string_view::npos; dot = rest.find('.')) {
    const auto part = rest.substr(0, dot);
    if (!table->contains(part) || !table->get(part)->is_table())
      table->insert_or_assign(part, toml::table{});
    table = table->get(part)->as_table();
    rest = rest.substr(dot + 1);
  }
  table->insert_or_assign(rest, value);
  for (const auto& [a, b] : exclusive_pairs) {
    const std::string_view other = key == a ? b : key == b ? a : std::string_view{};
    if (!other.empty())
      table->erase(leaf_of(other));
  }
}

toml::table parse_value_text(std::string_view text) {
  try {
    check_toml_text(text, "--set value");
    auto parsed = toml::parse(fmt::format("v = {}", text));
    if (parsed.size() == 1 && parsed.contains("v"))
      return parsed;
  } catch (const toml::parse_error&) {
    // a bare word: a string
  }
  toml::table t;
  t.insert_or_assign("v", std::string(text));
  return t;
}

std::string read_text_file(const std::filesystem::path& path, std::string_view what) {
  require_readable_regular_file(path, what);
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw Error(fmt::format("cannot read {} '{}'", what, path.string()));
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string hex64(std::uint64_t v) {
  return fmt::format("{:016x}", v);
}

void flatten_json(const nlohmann::json& j, const std::string& prefix,
                  std::map<std::string, std::string>& out) {
  if (j.is_object()) {
    for (const auto& [k, v] : j.items())
      flatten_json(v, prefix.empty() ? k : prefix + "." + k, out);
  } else {
    out[prefix] = j.dump();
  }
}

// The name's hash of a bed: its fill configuration's keys that differ from their defaults, one
// "key=value" line each in key order. A key added in a later version, at its default, leaves
// every bed's name as it was, so a folder's finished runs and their beds stay its own.
std::string bed_hash(const Config& bed) {
  std::map<std::string, std::string> values, defaults;
  flatten_json(to_json(bed), "", values);
  flatten_json(to_json(parse_config("", "the defaults")), "", defaults);
  std::string text;
  for (const auto& [k, v] : values) {
    const auto d = defaults.find(k);
    if (d == defaults.end() || d->second != v)
      text += fmt::format("{}={}\n", k, v);
  }
  return hex64(fnv1a64(text)).substr(0, 12);
}

} // namespace

std::span<const std::string_view> sweep_keys() {
  return top_level_keys;
}

std::string toml_double(double value) {
  std::string s = fmt::format("{}", value);
  if (s.find_first_of(".eEni") == std::string::npos)
    s += ".0";
  return s;
}

bool is_bed_key(std::string_view key) {
  if (key.starts_with("particles.") || key.starts_with("fill."))
    return true;
  // The stiffness sets the settled bed's overlaps: a bed settled at another k would start the
  // run pressed or loose (the mean-size study scales k with the size). Friction and damping
  // shape the bed too, but the studies vary them on the same bed, as the study does.
  if (key == "contact.k_n_N_m" || key == "contact.k_t_N_m")
    return true;
  if (key.starts_with("drum."))
    return key != "drum.froude" && key != "drum.omega_rad_s";
  return false;
}

namespace {

toml::table parse_sweep_text(std::string_view toml_text, std::string_view source) {
  try {
    check_toml_text(toml_text, source);
    return toml::parse(toml_text, source);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}:{}:{}: TOML syntax error: {}", source, e.source().begin.line,
                            e.source().begin.column, e.description()));
  }
}

// Reads a sweep file's table into a SweepSpec, section by section in the order below; every
// problem found is kept in errors_ (so that one message lists them all) and read() throws them.
class SweepParser {
public:
  SweepParser(const toml::table& root, std::string_view source, const std::filesystem::path& dir,
              std::span<const std::string> base_overrides)
      : root_(root), source_(source), dir_(dir), base_overrides_(base_overrides) {
    spec_.source = std::string(source);
  }

  SweepSpec read() {
    check_top_level_keys();
    read_settings();
    read_base();
    read_grid();
    read_linked();
    check_axes_and_overrides();
    if (!errors_.empty()) {
      std::string text = errors_.size() == 1 ? errors_[0]
                                             : fmt::format("{} problems in the sweep:\n  {}",
                                                           errors_.size(), join(errors_, "\n  "));
      throw Error(text);
    }
    return std::move(spec_);
  }

private:
  void check_top_level_keys();
  std::optional<long long> read_integer(std::string_view key, long long min, long long max);
  void read_settings();
  void read_base();
  void load_base_file(const std::string& base_file, toml::table& document);
  void set_base_keys(const toml::table& base_table, toml::table& document);
  void set_overrides(toml::table& document);
  void read_grid();
  void read_linked();
  void find_linked_groups(const toml::table& t, const std::string& prefix,
                          std::vector<std::pair<std::string, const toml::table*>>& groups);
  void read_linked_group(const std::string& axis_key, const toml::table& table,
                         std::set<std::string>& used);
  void check_axes_and_overrides();

  const toml::table& root_;
  const std::string_view source_;
  const std::filesystem::path& dir_;
  const std::span<const std::string> base_overrides_;
  std::vector<std::string> errors_;
  SweepSpec spec_;
};

void SweepParser::check_top_level_keys() {
  for (const auto& [k, node] : root_) {
    if (std::find(top_level_keys.begin(), top_level_keys.end(), k.str()) == top_level_keys.end()) {
      std::string text = fmt::format("{}: unknown sweep key '{}'; a sweep file has {}",
                                     where(source_, node), k.str(), quoted_list(top_level_keys));
      if (is_config_key(k.str()) || k.str() == "particles" || k.str() == "contact" ||
          k.str() == "liquid" || k.str() == "drum" || k.str() == "run" || k.str() == "fill" ||
          k.str() == "granulation" || k.str() == "output") {
        text += " (configuration keys go under [base] or [grid])";
      }
      errors_.push_back(text);
    }
  }
}

std::optional<long long> SweepParser::read_integer(std::string_view key, long long min,
                                                   long long max) {
  const auto* node = root_.get(key);
  if (node == nullptr)
    return std::nullopt;
  const auto* i = node->as_integer();
  if (i == nullptr || i->get() < min || i->get() > max) {
    errors_.push_back(fmt::format("{}: '{}' must be an integer in [{}, {}]", where(source_, *node),
                                  key, min, max));
    return std::nullopt;
  }
  return i->get();
}

void SweepParser::read_settings() {
  if (const auto b = read_integer("beds", 1, 100000))
    spec_.beds = static_cast<std::size_t>(*b);
  if (const auto s = read_integer("seed", 0, std::numeric_limits<long long>::max() / 2)) {
    spec_.seed = static_cast<std::uint64_t>(*s);
  }
  if (const auto t = read_integer("threads_per_run", 0, 65536))
    spec_.threads_per_run = static_cast<int>(*t);
  if (const auto* d = root_.get("description"); d != nullptr && !d->is_string()) {
    errors_.push_back(fmt::format("{}: 'description' must be a string", where(source_, *d)));
  }
}

// The base configuration: a file (base = "x.toml" or [base] file = "x.toml") merged with the
// configuration keys of [base] and the command's --set.
void SweepParser::read_base() {
  toml::table document;
  const toml::table* base_table = nullptr;
  std::optional<std::string> base_file;
  if (const auto* base = root_.get("base")) {
    if (const auto* s = base->as_string()) {
      base_file = s->get();
    } else if (const auto* t = base->as_table()) {
      base_table = t;
      if (const auto* f = t->get("file")) {
        if (f->as_string() == nullptr) {
          errors_.push_back(
              fmt::format("{}: base.file must be a string (a path)", where(source_, *f)));
        } else {
          base_file = f->as_string()->get();
        }
      }
    } else {
      errors_.push_back(
          fmt::format("{}: 'base' must be a file name or a table of configuration keys",
                      where(source_, *base)));
    }
  }
  if (base_file)
    load_base_file(*base_file, document);
  if (base_table != nullptr)
    set_base_keys(*base_table, document);
  set_overrides(document);
  {
    std::ostringstream ss;
    ss << toml::toml_formatter(document);
    spec_.base_toml = ss.str();
  }
  if (errors_.empty()) {
    try {
      (void)parse_config(spec_.base_toml, fmt::format("{} (base configuration)", source_));
    } catch (const Error& e) {
      errors_.push_back(e.what());
    }
  }
}

void SweepParser::load_base_file(const std::string& base_file, toml::table& document) {
  const std::filesystem::path path = std::filesystem::path(base_file).is_relative()
                                         ? dir_ / base_file
                                         : std::filesystem::path(base_file);
  try {
    (void)load_config(path, {}); // the file's own messages, with its own lines
    const std::string text = read_text_file(path, "the base configuration");
    document = toml::parse(text, path.string()); // load_config has checked the text

    if (auto* drum = document.get_as<toml::table>("drum")) {
      if (const auto* stl = drum->get_as<std::string>("stl_file");
          stl != nullptr && !stl->get().empty()) {
        const std::filesystem::path p(stl->get());
        if (p.is_relative()) {
          drum->insert_or_assign(
              "stl_file",
              std::filesystem::absolute(path.parent_path() / p).lexically_normal().string());
        }
      }
    }
  } catch (const Error& e) {
    errors_.push_back(fmt::format("{}: base configuration: {}", source_, e.what()));
  } catch (const toml::parse_error& e) {
    errors_.push_back(fmt::format("{}: base configuration: {}", path.string(), e.description()));
  }
}

void SweepParser::set_base_keys(const toml::table& base_table, toml::table& document) {
  std::vector<Entry> entries;
  flatten(base_table, "", entries, false);
  for (const auto& e : entries) {
    if (e.key == "file")
      continue;
    if (!is_config_key(e.key)) {
      errors_.push_back(
          fmt::format("{}: [base]: {}", where(source_, *e.node), unknown_config_key(e.key)));
      continue;
    }
    // No configuration key takes a list or a table (and toml++'s formatter has undefined
    // behaviour on some float lists: fuzz/crashers/sweep/ubsan-toml-formatter-float-list.toml).
    if (e.node->is_array() || e.node->is_table()) {
      errors_.push_back(fmt::format("{}: [base]: '{}' takes one value, not a {} (the values of a "
                                    "study go under [grid])",
                                    where(source_, *e.node), e.key,
                                    e.node->is_array() ? "list" : "table"));
      continue;
    }
    set_in_document(document, e.key, *e.node);
  }
}

void SweepParser::set_overrides(toml::table& document) {
  for (const auto& text : base_overrides_) {
    const auto eq = text.find('=');
    const std::string key = eq == std::string::npos ? text : text.substr(0, eq);
    if (eq == std::string::npos || !is_config_key(key)) {
      errors_.push_back(fmt::format("--set '{}': {}", text,
                                    eq == std::string::npos ? "not of the form section.key=value"
                                                            : unknown_config_key(key)));
      continue;
    }
    const auto parsed = parse_value_text(std::string_view(text).substr(eq + 1));
    if (parsed.get("v")->is_array() || parsed.get("v")->is_table()) {
      errors_.push_back(
          fmt::format("--set '{}': '{}' takes one value, not a list or a table", text, key));
      continue;
    }
    set_in_document(document, key, *parsed.get("v"));
  }
}

// The grid: one axis per key, in the file's order.
void SweepParser::read_grid() {
  const auto* grid = root_.get("grid");
  if (grid == nullptr || grid->as_table() == nullptr) {
    if (grid != nullptr)
      errors_.push_back(fmt::format("{}: 'grid' must be a table", where(source_, *grid)));
    return;
  }
  std::vector<Entry> entries;
  flatten(*grid->as_table(), "", entries, true);
  std::sort(entries.begin(), entries.end(),
            [](const Entry& a, const Entry& b) { return before(*a.node, *b.node); });
  for (const auto& e : entries) {
    if (!is_config_key(e.key)) {
      errors_.push_back(
          fmt::format("{}: [grid]: {}", where(source_, *e.node), unknown_config_key(e.key)));
      continue;
    }
    if (e.key == "particles.seed" || e.key == "run.seed") {
      errors_.push_back(fmt::format(
          "{}: [grid]: '{}' is set per bed from 'seed' and 'beds' (bed b uses seed + b); "
          "give more beds instead",
          where(source_, *e.node), e.key));
      continue;
    }
    GridAxis axis;
    axis.keys.push_back(e.key);
    for (const auto& v : read_values(*e.node, e.key, source_, errors_)) {
      axis.values.push_back({v.text});
      axis.labels.push_back(v.label);
    }
    spec_.axes.push_back(std::move(axis));
  }
}

// Linked keys: [linked."axis.key"] follower = [values], one per value of the axis.
void SweepParser::read_linked() {
  const auto* linked = root_.get("linked");
  if (linked == nullptr)
    return;
  std::set<std::string> used;
  for (const auto& a : spec_.axes)
    used.insert(a.keys[0]);
  std::vector<std::pair<std::string, const toml::table*>> groups;
  if (linked->as_table() == nullptr) {
    errors_.push_back(fmt::format("{}: 'linked' must be a table", where(source_, *linked)));
  } else {
    find_linked_groups(*linked->as_table(), "", groups);
  }
  for (const auto& [axis_key, table] : groups)
    read_linked_group(axis_key, *table, used);
}

void SweepParser::find_linked_groups(
    const toml::table& t, const std::string& prefix,
    std::vector<std::pair<std::string, const toml::table*>>& groups) {
  for (const auto& [k, node] : t) {
    const std::string key =
        prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    const auto* sub = node.as_table();
    const bool is_axis = std::any_of(spec_.axes.begin(), spec_.axes.end(),
                                     [&](const GridAxis& a) { return a.keys[0] == key; });
    if (sub != nullptr && is_axis) {
      groups.emplace_back(key, sub);
    } else if (sub != nullptr && !is_config_key(key)) {
      find_linked_groups(*sub, key, groups);
    } else {
      errors_.push_back(
          fmt::format("{}: [linked]: '{}' is not a key of [grid]; write [linked.\"grid.key\"] with "
                      "the keys that follow it",
                      where(source_, node), key));
    }
  }
}

void SweepParser::read_linked_group(const std::string& axis_key, const toml::table& table,
                                    std::set<std::string>& used) {
  auto axis = std::find_if(spec_.axes.begin(), spec_.axes.end(),
                           [&](const GridAxis& a) { return a.keys[0] == axis_key; });
  std::vector<Entry> entries;
  flatten(table, "", entries, true);
  std::sort(entries.begin(), entries.end(),
            [](const Entry& a, const Entry& b) { return before(*a.node, *b.node); });
  for (const auto& e : entries) {
    if (!is_config_key(e.key)) {
      errors_.push_back(fmt::format("{}: [linked.\"{}\"]: {}", where(source_, *e.node), axis_key,
                                    unknown_config_key(e.key)));
      continue;
    }
    if (!used.insert(e.key).second || e.key == "particles.seed" || e.key == "run.seed") {
      errors_.push_back(
          fmt::format("{}: [linked.\"{}\"]: '{}' is already swept (or is a seed); each key may "
                      "vary once",
                      where(source_, *e.node), axis_key, e.key));
      continue;
    }
    const auto values = read_values(*e.node, e.key, source_, errors_);
    if (values.empty())
      continue;
    if (values.size() != axis->values.size()) {
      errors_.push_back(fmt::format(
          "{}: [linked.\"{}\"]: '{}' has {} values, the grid key has {}; give one per value",
          where(source_, *e.node), axis_key, e.key, values.size(), axis->values.size()));
      continue;
    }
    axis->keys.push_back(e.key);
    for (std::size_t i = 0; i < values.size(); ++i)
      axis->values[i].push_back(values[i].text);
  }
}

void SweepParser::check_axes_and_overrides() {
  if (errors_.empty()) {
    std::set<std::string> seen;
    for (const auto& a : spec_.axes) {
      if (!seen.insert(a.keys[0]).second)
        errors_.push_back(fmt::format("{}: grid key '{}' is given twice", source_, a.keys[0]));
    }
  }
  // A --set of a swept key or a seed would be overridden by every run: refuse it.
  for (const auto& text : base_overrides_) {
    const std::string key = text.substr(0, text.find('='));
    if (key == "particles.seed" || key == "run.seed") {
      errors_.push_back(fmt::format("--set '{}': the seeds are set per bed from the sweep file's "
                                    "'seed' (bed b uses seed + b); change 'seed' there",
                                    text));
      continue;
    }
    for (const auto& a : spec_.axes) {
      if (std::find(a.keys.begin(), a.keys.end(), key) != a.keys.end()) {
        errors_.push_back(fmt::format("--set '{}': '{}' is swept by the sweep file ([grid] or "
                                      "[linked]), so every run would override it; change its "
                                      "values there",
                                      text, key));
        break;
      }
    }
  }
}

} // namespace

SweepSpec parse_sweep(std::string_view toml_text, std::string_view source,
                      const std::filesystem::path& dir,
                      std::span<const std::string> base_overrides) {
  const toml::table root = parse_sweep_text(toml_text, source);
  return SweepParser(root, source, dir, base_overrides).read();
}

SweepSpec load_sweep(const std::filesystem::path& path,
                     std::span<const std::string> base_overrides) {
  const std::string text = read_text_file(path, "the sweep file");
  return parse_sweep(text, path.string(), path.parent_path(), base_overrides);
}

namespace {

// The grid's points (the Cartesian product of the axes, the last axis fastest) with their names.
std::vector<PointSpec> expand_points(const SweepSpec& spec) {
  std::size_t n_points = 1;
  for (const auto& a : spec.axes) {
    n_points *= a.values.size();
    if (n_points > 1000000)
      throw Error(fmt::format("{}: the grid has more than a million points", spec.source));
  }
  // Each run is a folder and a process: a million is beyond any study, and the expansion itself
  // would take minutes and gigabytes.
  if (static_cast<double>(n_points) * static_cast<double>(spec.beds) > 1e6) {
    throw Error(fmt::format("{}: {} points x {} beds is more than a million runs; give fewer "
                            "values or beds",
                            spec.source, n_points, spec.beds));
  }
  const std::size_t width =
      std::max<std::size_t>(2, std::to_string(n_points > 0 ? n_points - 1 : 0).size());
  std::vector<PointSpec> points;
  std::vector<std::size_t> digit(spec.axes.size(), 0);
  for (std::size_t p = 0; p < n_points; ++p) {
    // Mixed-radix digits, the last axis fastest.
    std::size_t rest = p;
    for (std::size_t a = spec.axes.size(); a-- > 0;) {
      digit[a] = rest % spec.axes[a].values.size();
      rest /= spec.axes[a].values.size();
    }
    PointSpec point;
    point.index = p;
    std::string name = fmt::format("p{:0{}d}", p, width);
    std::string long_name = name;
    for (std::size_t a = 0; a < spec.axes.size(); ++a) {
      const GridAxis& axis = spec.axes[a];
      for (std::size_t k = 0; k < axis.keys.size(); ++k)
        point.values.emplace_back(axis.keys[k], axis.values[digit[a]][k]);
      long_name += '-';
      long_name += sanitize(leaf_of(axis.keys[0]).append(axis.labels[digit[a]]));
    }
    point.name = long_name.size() <= 100 ? long_name : name;
    points.push_back(std::move(point));
  }
  return points;
}

// Run b of a point: its overrides, and its bed's, checked against the base configuration (a
// problem goes to errors).
RunSpec make_run(const SweepSpec& spec, const PointSpec& point, std::size_t b, std::size_t index,
                 std::vector<std::string>& errors) {
  RunSpec run;
  run.index = index;
  run.point = point.index;
  run.bed = b;
  run.seed = spec.seed + b;
  run.id = fmt::format("{}-s{}", point.name, run.seed);
  for (const auto& [k, v] : point.values) {
    run.overrides.push_back(fmt::format("{}={}", k, v));
    if (is_bed_key(k))
      run.bed_overrides.push_back(fmt::format("{}={}", k, v));
  }
  run.overrides.push_back(fmt::format("particles.seed={}", run.seed));
  run.overrides.push_back(fmt::format("run.seed={}", run.seed));
  run.bed_overrides.push_back(fmt::format("particles.seed={}", run.seed));
  try {
    (void)parse_config(spec.base_toml, fmt::format("run {}", run.id), run.overrides);
    const Config bed =
        parse_config(spec.base_toml, fmt::format("bed of run {}", run.id), run.bed_overrides);
    run.bed_id = fmt::format("bed-s{}-{}", run.seed, bed_hash(bed));
  } catch (const Error& e) {
    errors.push_back(e.what());
  }
  return run;
}

} // namespace

ExpandedSweep expand(const SweepSpec& spec) {
  ExpandedSweep sweep;
  sweep.spec = spec;
  for (const auto& a : spec.axes) {
    for (const auto& k : a.keys)
      sweep.swept_keys.push_back(k);
  }
  sweep.points = expand_points(spec);
  std::vector<std::string> errors;
  for (const PointSpec& point : sweep.points) {
    for (std::size_t b = 0; b < spec.beds; ++b)
      sweep.runs.push_back(make_run(spec, point, b, sweep.runs.size(), errors));
  }
  if (!errors.empty()) {
    const std::size_t shown = std::min<std::size_t>(errors.size(), 5);
    std::vector<std::string> first(errors.begin(),
                                   errors.begin() + static_cast<std::ptrdiff_t>(shown));
    throw Error(fmt::format(
        "{}: {} of {} runs have an invalid configuration:\n  {}{}", spec.source, errors.size(),
        sweep.runs.size(), join(first, "\n  "),
        errors.size() > shown ? fmt::format("\n  ... and {} more", errors.size() - shown) : ""));
  }
  return sweep;
}

Config run_config(const ExpandedSweep& sweep, const RunSpec& run) {
  return parse_config(sweep.spec.base_toml, fmt::format("run {}", run.id), run.overrides);
}

Config bed_config(const ExpandedSweep& sweep, const RunSpec& run) {
  return parse_config(sweep.spec.base_toml, fmt::format("bed {}", run.bed_id), run.bed_overrides);
}

std::vector<std::size_t> part_runs(const ExpandedSweep& sweep, std::size_t k, std::size_t n) {
  if (n == 0 || k == 0 || k > n)
    throw Error(fmt::format("part {}/{} does not exist: give K/N with 1 <= K <= N", k, n));
  std::vector<std::size_t> out;
  for (const RunSpec& r : sweep.runs) {
    if (r.index % n == k - 1)
      out.push_back(r.index);
  }
  return out;
}

std::pair<std::size_t, std::size_t> parse_part(std::string_view text) {
  const auto slash = text.find('/');
  std::size_t k = 0, n = 0;
  bool ok = slash != std::string_view::npos;
  if (ok) {
    const auto a = text.substr(0, slash), b = text.substr(slash + 1);
    ok = std::from_chars(a.data(), a.data() + a.size(), k).ec == std::errc{} &&
         std::from_chars(b.data(), b.data() + b.size(), n).ec == std::errc{} &&
         std::to_string(k) == a && std::to_string(n) == b && k >= 1 && k <= n;
  }
  if (!ok)
    throw Error(fmt::format("--part '{}': give K/N with 1 <= K <= N, e.g. --part 3/8", text));
  return {k, n};
}

nlohmann::json manifest(const ExpandedSweep& sweep) {
  nlohmann::json j;
  j["format"] = "granudrum-sweep 1";
  j["version"] = GRANUDRUM_VERSION;
  j["source"] = sweep.spec.source;
  j["base_config"] = to_json(parse_config(sweep.spec.base_toml, "base"));
  j["beds"] = sweep.spec.beds;
  j["seed"] = sweep.spec.seed;
  j["swept_keys"] = sweep.swept_keys;
  nlohmann::json axes = nlohmann::json::array();
  for (const auto& a : sweep.spec.axes)
    axes.push_back({{"keys", a.keys}, {"values", a.values}, {"labels", a.labels}});
  j["axes"] = axes;
  nlohmann::json points = nlohmann::json::array();
  for (const auto& p : sweep.points) {
    nlohmann::json values = nlohmann::json::array();
    for (const auto& [k, v] : p.values)
      values.push_back({k, v});
    points.push_back({{"index", p.index}, {"name", p.name}, {"values", values}});
  }
  j["points"] = points;
  nlohmann::json runs = nlohmann::json::array();
  for (const auto& r : sweep.runs) {
    runs.push_back({{"index", r.index},
                    {"id", r.id},
                    {"point", r.point},
                    {"bed", r.bed},
                    {"seed", r.seed},
                    {"overrides", r.overrides},
                    {"bed_id", r.bed_id},
                    {"bed_overrides", r.bed_overrides}});
  }
  j["runs"] = runs;
  return j;
}

namespace {

nlohmann::json value_of(const nlohmann::json& j, const char* key) {
  return j.contains(key) ? j[key] : nlohmann::json();
}

// Each swept key of a manifest with its values (linked keys too).
std::map<std::string, nlohmann::json> axes_of(const nlohmann::json& j) {
  std::map<std::string, nlohmann::json> out;
  for (const auto& a : value_of(j, "axes")) {
    for (std::size_t k = 0; k < a["keys"].size(); ++k) {
      nlohmann::json values = nlohmann::json::array();
      for (const auto& v : a["values"])
        values.push_back(v[k]);
      out[a["keys"][k].get<std::string>()] = values;
    }
  }
  return out;
}

void axes_difference(const nlohmann::json& stored, const nlohmann::json& current,
                     std::vector<std::string>& diffs) {
  const auto old_axes = axes_of(stored), new_axes = axes_of(current);
  for (const auto& [k, v] : old_axes) {
    const auto it = new_axes.find(k);
    if (it == new_axes.end()) {
      diffs.push_back(fmt::format("grid key '{}' is no longer swept", k));
    } else if (it->second != v) {
      diffs.push_back(fmt::format("grid key '{}' has values {} in the folder, {} now", k, v.dump(),
                                  it->second.dump()));
    }
  }
  for (const auto& [k, v] : new_axes) {
    if (!old_axes.contains(k))
      diffs.push_back(fmt::format("grid key '{}' is new ({})", k, v.dump()));
  }
  if (diffs.empty() && value_of(stored, "swept_keys") != value_of(current, "swept_keys")) {
    diffs.push_back(fmt::format("the grid's axes are in another order ({} in the folder, {} now)",
                                value_of(stored, "swept_keys").dump(),
                                value_of(current, "swept_keys").dump()));
  }
}

void base_difference(const nlohmann::json& stored, const nlohmann::json& current,
                     std::vector<std::string>& diffs) {
  std::map<std::string, std::string> old_base, new_base, defaults;
  flatten_json(value_of(stored, "base_config"), "", old_base);
  flatten_json(value_of(current, "base_config"), "", new_base);
  flatten_json(to_json(parse_config("", "the defaults")), "", defaults);
  std::size_t base_diffs = 0;
  for (const auto& [k, v] : new_base) {
    const auto it = old_base.find(k);
    // A key the folder's granudrum did not have yet, at its default now, is what that version
    // ran with: the same rule as a run's own config.toml, read with today's defaults for the
    // keys it lacks (a finished run is never redone for a key added since).
    const auto d = defaults.find(k);
    if (it == old_base.end() && d != defaults.end() && d->second == v)
      continue;
    const std::string before_text = it == old_base.end() ? "absent" : it->second;
    if (before_text != v && ++base_diffs <= 4) {
      diffs.push_back(
          fmt::format("base configuration '{}' = {} in the folder, {} now", k, before_text, v));
    }
  }
  if (base_diffs > 4)
    diffs.push_back(fmt::format("and {} more base configuration keys", base_diffs - 4));
}

} // namespace

std::string manifest_difference(const nlohmann::json& stored, const nlohmann::json& current) {
  if (value_of(stored, "format") != value_of(current, "format")) {
    return fmt::format("the folder's manifest has format {}, this granudrum writes {}",
                       value_of(stored, "format").dump(), value_of(current, "format").dump());
  }
  std::vector<std::string> diffs;
  for (const char* key : {"beds", "seed"}) {
    if (value_of(stored, key) != value_of(current, key)) {
      diffs.push_back(fmt::format("{} = {} in the folder, {} now", key,
                                  value_of(stored, key).dump(), value_of(current, key).dump()));
    }
  }
  axes_difference(stored, current, diffs);
  base_difference(stored, current, diffs);
  if (diffs.empty() && value_of(stored, "runs") != value_of(current, "runs"))
    diffs.push_back("the list of runs differs");
  return join(diffs, "; ");
}

} // namespace granudrum::sweep
