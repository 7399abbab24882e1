// Sweep results: run states from the run folders and status files, and the results/points
// tables aggregated over the beds of each point (the same code for a sweep and --collect).
#include "granudrum/sweep/sweep_results.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <cstdlib>
#include <map>
#include <optional>

namespace granudrum::sweep {

namespace {

// A CSV field: quoted when it holds a comma, a quote or a line break.
std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos)
    return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"')
      out += '"';
    out += c == '\n' || c == '\r' ? ' ' : c;
  }
  return out + "\"";
}

std::string csv_line(const std::vector<std::string>& fields) {
  std::string line;
  for (std::size_t k = 0; k < fields.size(); ++k) {
    if (k > 0)
      line += ',';
    line += csv_field(fields[k]);
  }
  return line + "\n";
}

std::string number(double v) {
  return fmt::format("{}", v);
}

// The TOML text of a swept value as a table field: strings lose their quotes.
std::string plain_value(const std::string& toml_text) {
  if (toml_text.size() >= 2 && toml_text.front() == '"' && toml_text.back() == '"') {
    return toml_text.substr(1, toml_text.size() - 2);
  }
  return toml_text;
}

std::optional<nlohmann::json> try_read_json(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    return std::nullopt;
  try {
    return read_json(path);
  } catch (const Error&) {
    return std::nullopt;
  }
}

double get_number(const nlohmann::json& j, std::initializer_list<const char*> path,
                  double fallback = 0.0) {
  const nlohmann::json* node = &j;
  for (const char* key : path) {
    if (!node->is_object() || !node->contains(key))
      return fallback;
    node = &(*node)[key];
  }
  return node->is_number() ? node->get<double>() : fallback;
}

bool get_bool(const nlohmann::json& j, std::initializer_list<const char*> path) {
  const nlohmann::json* node = &j;
  for (const char* key : path) {
    if (!node->is_object() || !node->contains(key))
      return false;
    node = &(*node)[key];
  }
  return node->is_boolean() && node->get<bool>();
}

// The population's columns of results.csv (granulation.mode = "population", docs/sweeps.md),
// from summary.json -> population (docs/outputs.md, population.json): the population at the end,
// the events, the three kernel fits and the breakage rate over all classes. Empty for a run of
// mode "seed" (which has no "population").
struct PopulationColumn {
  const char* name;
  std::vector<std::string> path; ///< under summary.json -> population
};
const std::vector<PopulationColumn>& population_columns() {
  static const std::vector<PopulationColumn> columns = {
      {"granules_final", {"final", "granules"}},
      {"largest_final", {"final", "largest"}},
      {"d50_final_m", {"final", "d50_m"}},
      {"coalescences", {"events", "coalescence"}},
      {"breakages", {"events", "breakage"}},
      {"beta0_constant", {"fits", "constant", "beta0"}},
      {"beta0_constant_err", {"fits", "constant", "beta0_err"}},
      {"deviance_constant", {"fits", "constant", "deviance"}},
      {"beta0_sum", {"fits", "sum", "beta0"}},
      {"beta0_sum_err", {"fits", "sum", "beta0_err"}},
      {"deviance_sum", {"fits", "sum", "deviance"}},
      {"beta0_equipartition", {"fits", "equipartition", "beta0"}},
      {"beta0_equipartition_err", {"fits", "equipartition", "beta0_err"}},
      {"deviance_equipartition", {"fits", "equipartition", "deviance"}},
      {"kernel_dof", {"fits", "constant", "dof"}},
      {"breakage_rate_per_s", {"selection_rate_all_per_s"}},
      {"breakage_rate_err_per_s", {"selection_rate_all_err_per_s"}},
  };
  return columns;
}
// The columns of points.csv with a mean and spread over the beds.
constexpr std::array<const char*, 6> population_point_columns = {
    "granules_final", "d50_final_m",         "beta0_constant",
    "beta0_sum",      "beta0_equipartition", "breakage_rate_per_s"};

// The number at `path` under `node`, if there is one.
std::optional<double> find_number(const nlohmann::json& node,
                                  const std::vector<std::string>& path) {
  const nlohmann::json* at = &node;
  for (const std::string& key : path) {
    if (!at->is_object() || !at->contains(key))
      return std::nullopt;
    at = &(*at)[key];
  }
  return at->is_number() ? std::optional<double>(at->get<double>()) : std::nullopt;
}

struct Stats {
  std::vector<double> values;
  void add(double v) { values.push_back(v); }
  double mean() const {
    double s = 0.0;
    for (double v : values)
      s += v;
    return values.empty() ? 0.0 : s / static_cast<double>(values.size());
  }
  // Sample standard deviation across beds; "" with fewer than two beds.
  std::string spread() const {
    if (values.size() < 2)
      return "";
    const double m = mean();
    double s = 0.0;
    for (double v : values)
      s += (v - m) * (v - m);
    return number(std::sqrt(s / static_cast<double>(values.size() - 1)));
  }
  std::string mean_text() const { return values.empty() ? "" : number(mean()); }
};

// The values over the beds of one point, for points.csv.
struct PointAccumulator {
  std::size_t beds = 0, done = 0, failed = 0;
  Stats k_plus, k_minus, k_plus_err, k_minus_err, n_g_final, survived, grows, drum, wall;
  std::array<Stats, population_point_columns.size()> population;
  std::string d_min, mean_d, alpha;
};

// The header of results.csv, and how many of its columns a done run fills (all after the seed
// and the status but the message).
std::pair<std::vector<std::string>, std::size_t>
results_header(const std::vector<std::string>& swept) {
  std::vector<std::string> header = {"run", "point"};
  header.insert(header.end(), swept.begin(), swept.end());
  for (const char* c :
       {"seed",        "status",        "k_plus",          "k_plus_err", "k_minus",
        "k_minus_err", "fit_converged", "asymptote",       "N_g_final",  "survived",
        "grows",       "steps",         "rotations",       "dt_s",       "drum_diameter_m",
        "fill_level",  "d_min_m",       "mean_diameter_m", "alpha",      "wall_time_s"}) {
    header.emplace_back(c);
  }
  // Columns a done run fills (above, but message); a run not done leaves them empty.
  const std::size_t run_columns = header.size() - 2 - swept.size() - 2;
  for (const PopulationColumn& c : population_columns())
    header.emplace_back(c.name);
  header.emplace_back("best_kernel");
  header.emplace_back("message");
  return {header, run_columns};
}

// The swept values of a point of the manifest, in the order of `swept`.
void append_swept_values(const nlohmann::json& point, const std::vector<std::string>& swept,
                         std::vector<std::string>& row) {
  std::map<std::string, std::string> values;
  for (const auto& kv : point.at("values"))
    values[kv[0].get<std::string>()] = plain_value(kv[1].get<std::string>());
  for (const auto& k : swept)
    row.push_back(values[k]);
}

// The columns of a done run from its summary.json, and its values into its point's accumulator.
void append_done_run(const nlohmann::json& s, std::vector<std::string>& row, PointAccumulator& a) {
  const bool converged = get_bool(s, {"fit", "converged"});
  const bool survived = get_bool(s, {"granule_survived"});
  // The granule grows where the fit says k+ > k-; where the fit did not converge, where it
  // survived the run.
  const bool grows = converged ? get_bool(s, {"fit", "granule_survives"}) : survived;
  const double k_plus = get_number(s, {"k_plus"}), k_minus = get_number(s, {"k_minus"});
  const double k_plus_err = get_number(s, {"k_plus_err"}),
               k_minus_err = get_number(s, {"k_minus_err"});
  const double n_g_final = get_number(s, {"N_g_final"});
  const double drum = get_number(s, {"drum", "diameter_m"});
  const double wall = get_number(s, {"wall_time_s"});
  const std::string d_min = number(get_number(s, {"config", "particles", "d_min_m"}));
  const std::string mean_d = number(get_number(s, {"config", "particles", "mean_diameter_m"}));
  const std::string alpha = number(get_number(s, {"config", "particles", "alpha"}));
  for (const std::string& v :
       {number(k_plus), number(k_plus_err), number(k_minus), number(k_minus_err),
        std::string(converged ? "1" : "0"), number(get_number(s, {"fit", "asymptote"})),
        number(n_g_final), std::string(survived ? "1" : "0"), std::string(grows ? "1" : "0"),
        number(get_number(s, {"steps"})), number(get_number(s, {"rotations"})),
        number(get_number(s, {"dt_s"})), number(drum), number(get_number(s, {"bed", "fill_level"})),
        d_min, mean_d, alpha, number(wall)}) {
    row.push_back(v);
  }
  // Mode "population": the kernel fits and the rest; empty fields for a run without it.
  const nlohmann::json population = s.contains("population") ? s["population"] : nlohmann::json();
  for (const PopulationColumn& c : population_columns()) {
    const std::optional<double> v = find_number(population, c.path);
    row.push_back(v ? number(*v) : std::string());
  }
  row.push_back(population.is_object() && population.contains("best_fit") &&
                        population["best_fit"].is_string()
                    ? population["best_fit"].get<std::string>()
                    : std::string());
  row.emplace_back(converged ? "" : s.value("fit", nlohmann::json::object()).value("message", ""));
  ++a.done;
  a.k_plus.add(k_plus);
  a.k_minus.add(k_minus);
  a.k_plus_err.add(k_plus_err);
  a.k_minus_err.add(k_minus_err);
  a.n_g_final.add(n_g_final);
  a.survived.add(survived ? 1.0 : 0.0);
  a.grows.add(grows ? 1.0 : 0.0);
  a.drum.add(drum);
  a.wall.add(wall);
  a.d_min = d_min;
  a.mean_d = mean_d;
  a.alpha = alpha;
  for (std::size_t k = 0; k < population_point_columns.size(); ++k) {
    for (const PopulationColumn& c : population_columns()) {
      if (std::string_view(c.name) != population_point_columns[k])
        continue;
      if (const std::optional<double> v = find_number(population, c.path))
        a.population[k].add(*v);
    }
  }
}

std::vector<std::string> points_header(const std::vector<std::string>& swept) {
  std::vector<std::string> point_header = {"point"};
  point_header.insert(point_header.end(), swept.begin(), swept.end());
  for (const char* c :
       {"beds", "beds_done", "beds_failed", "k_plus_mean", "k_plus_std", "k_plus_err_mean",
        "k_minus_mean", "k_minus_std", "k_minus_err_mean", "N_g_final_mean", "N_g_final_std",
        "survived_fraction", "grows_fraction", "grows", "d_min_m", "mean_diameter_m", "alpha",
        "drum_diameter_m_mean", "wall_time_s_total"}) {
    point_header.emplace_back(c);
  }
  for (const char* c : population_point_columns) {
    point_header.push_back(std::string(c) + "_mean");
    point_header.push_back(std::string(c) + "_std");
  }
  return point_header;
}

std::vector<std::string> point_row(const nlohmann::json& point,
                                   const std::vector<std::string>& swept,
                                   const PointAccumulator& a) {
  std::vector<std::string> row = {point.at("name").get<std::string>()};
  append_swept_values(point, swept, row);
  row.push_back(std::to_string(a.beds));
  row.push_back(std::to_string(a.done));
  row.push_back(std::to_string(a.failed));
  const double wall_total = a.wall.mean() * static_cast<double>(a.wall.values.size());
  for (const std::string& v :
       {a.k_plus.mean_text(), a.k_plus.spread(), a.k_plus_err.mean_text(), a.k_minus.mean_text(),
        a.k_minus.spread(), a.k_minus_err.mean_text(), a.n_g_final.mean_text(),
        a.n_g_final.spread(), a.survived.mean_text(), a.grows.mean_text(),
        a.done == 0 ? std::string() : std::string(a.grows.mean() > 0.5 ? "1" : "0"), a.d_min,
        a.mean_d, a.alpha, a.drum.mean_text(), a.done == 0 ? std::string() : number(wall_total)}) {
    row.push_back(v);
  }
  for (const Stats& st : a.population) {
    row.push_back(st.mean_text());
    row.push_back(st.spread());
  }
  return row;
}

} // namespace

std::string_view to_string(RunState state) {
  switch (state) {
  case RunState::done:
    return "done";
  case RunState::failed:
    return "failed";
  case RunState::unfinished:
    return "unfinished";
  case RunState::not_started:
    return "not_started";
  }
  return "unknown";
}

RunStatus run_status(const SweepLayout& layout, const std::string& id) {
  const auto summary = try_read_json(layout.run_dir(id) / "summary.json");
  if (summary && get_bool(*summary, {"completed"}) && summary->contains("fit"))
    return {RunState::done, ""};
  const auto status = try_read_json(layout.run_status(id));
  const std::string message =
      status && status->contains("message") && (*status)["message"].is_string()
          ? (*status)["message"].get<std::string>()
          : "";
  if (status && status->value("status", "") == "failed")
    return {RunState::failed, message};
  std::error_code ec;
  if (std::filesystem::exists(layout.run_dir(id), ec) || status)
    return {RunState::unfinished, message};
  return {RunState::not_started, ""};
}

SweepTables build_tables(const std::filesystem::path& dir) {
  const SweepLayout layout{dir};
  if (!std::filesystem::exists(layout.manifest())) {
    throw Error(fmt::format("'{}' is not a sweep folder: it has no sweep.json", dir.string()));
  }
  const nlohmann::json m = read_json(layout.manifest());
  std::vector<std::string> swept;
  for (const auto& k : m.at("swept_keys"))
    swept.push_back(k.get<std::string>());
  const auto& points = m.at("points");

  const auto [header, run_columns] = results_header(swept);
  SweepTables tables;
  tables.results_csv = csv_line(header);
  std::vector<PointAccumulator> acc(points.size());
  for (const auto& r : m.at("runs")) {
    const std::string id = r.at("id").get<std::string>();
    const auto p = r.at("point").get<std::size_t>();
    const RunStatus status = run_status(layout, id);
    ++tables.runs;
    ++acc.at(p).beds;
    std::vector<std::string> row = {id, points.at(p).at("name").get<std::string>()};
    append_swept_values(points.at(p), swept, row);
    row.push_back(std::to_string(r.at("seed").get<std::uint64_t>()));
    row.emplace_back(to_string(status.state));
    if (status.state == RunState::done) {
      ++tables.done;
      append_done_run(read_json(layout.run_dir(id) / "summary.json"), row, acc[p]);
    } else {
      if (status.state == RunState::failed) {
        ++tables.failed;
        ++acc[p].failed;
      } else if (status.state == RunState::unfinished) {
        ++tables.unfinished;
      } else {
        ++tables.not_started;
      }
      for (std::size_t k = 0; k < run_columns + population_columns().size() + 1; ++k)
        row.emplace_back();
      row.push_back(status.message);
    }
    tables.results_csv += csv_line(row);
  }

  tables.points_csv = csv_line(points_header(swept));
  for (std::size_t p = 0; p < points.size(); ++p)
    tables.points_csv += csv_line(point_row(points[p], swept, acc[p]));
  return tables;
}

SweepTables collect(const CollectOptions& options) {
  const SweepLayout layout{options.dir};
  SweepTables tables = build_tables(options.dir);
  write_file_atomic(layout.results(), tables.results_csv);
  write_file_atomic(layout.points(), tables.points_csv);
  const auto log = [&](const std::string& s) {
    if (options.log)
      options.log(s);
  };
  log(fmt::format("{} runs: {} done, {} failed, {} unfinished, {} not started; tables {} and {}",
                  tables.runs, tables.done, tables.failed, tables.unfinished, tables.not_started,
                  layout.results().string(), layout.points().string()));
  if (options.plots && !options.tools_dir.empty() && tables.done > 0) {
    const std::filesystem::path script = options.tools_dir / "plot_sweep.py";
    if (std::filesystem::exists(script)) {
      std::error_code ec;
      std::filesystem::create_directories(options.dir / "plots", ec);
      const std::string cmd =
          fmt::format("python3 '{}' '{}' > '{}' 2>&1", script.string(), options.dir.string(),
                      (options.dir / "plots" / "plot.log").string());
      if (std::system(cmd.c_str()) == 0) {
        log(fmt::format("plots in {}", (options.dir / "plots").string()));
      } else {
        log(fmt::format("note: the plots were not made; see {}",
                        (options.dir / "plots" / "plot.log").string()));
      }
    }
  }
  return tables;
}

} // namespace granudrum::sweep
