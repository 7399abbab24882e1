// fit_outdir: the kinetic fit of a run folder, from its timeseries.csv and config.toml, into
// fit.json, population.json and summary.json (granudrum fit, and the end of every run).
#include "granudrum/sim/run/fit_writer.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/run/granule_analysis.hpp"

#include <algorithm>
#include <array>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <string_view>
#include <vector>

namespace granudrum {

namespace {
// The population's fit: population.json from its files, and the seed model's message.
KineticFit fit_population_outdir(const std::filesystem::path& outdir, const Config& config,
                                 nlohmann::json& summary) {
  KineticFit fit;
  fit.message = "granulation.mode = \"population\": the kinetic model is that of the seed "
                "granule (mode \"seed\"); the population's rates are in population.json";
  const nlohmann::json population = population_estimate(
      outdir, population_classes(config.granulation.min_granule_size, config.particles.count));
  write_json_atomic(outdir / "population.json", population);
  summary["population"] = population;
  summary["fit"] = to_json(fit);
  write_json_atomic(outdir / "fit.json", to_json(fit));
  write_json_atomic(outdir / "summary.json", summary);
  return fit;
}

// The series from the wetting on, N_r counted from the wetting's sample and the counts as the
// tracker gave them: the fit starts after that sample (whose counts are the wetting's
// bookkeeping: a probe particle touching no other counts as eroded there and rejoins soon
// after) and fits only the changes of N_g+ and N_g-, so the offsets this leaves in both do not
// enter (fit_kinetic_model). The model holds while the granule exists: the series is cut where
// it disappears. Columns: N_r, N_g, N_g_plus, N_g_minus.
KineticData kinetic_data(const std::vector<std::vector<double>>& rows,
                         const std::array<std::size_t, 4>& c, const GranulationConfig& gc) {
  KineticData data;
  data.n_wet = static_cast<double>(gc.n_wet);
  const double wet_after = gc.wet_after_rotations;
  const std::vector<double>* first = nullptr;
  for (const auto& row : rows) {
    if (row[c[0]] < wet_after || (first == nullptr && row[c[1]] == 0.0 && row[c[2]] == 0.0 &&
                                  row[c[3]] == 0.0 && wet_after > 0.0)) {
      continue;
    }
    if (first == nullptr)
      first = &row;
    data.rotations.push_back(row[c[0]] - (*first)[c[0]]);
    data.granule_size.push_back(row[c[1]]);
    data.accreted.push_back(row[c[2]]);
    data.eroded.push_back(row[c[3]]);
    if (row[c[1]] <= static_cast<double>(gc.disappear_threshold))
      break;
  }
  return data;
}
} // namespace

KineticFit fit_outdir(const std::filesystem::path& outdir) {
  std::vector<std::string> header;
  const auto rows = read_csv_numeric(outdir / "timeseries.csv", &header);
  const auto column = [&](std::string_view name) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end())
      throw Error(
          fmt::format("'{}' has no column '{}'", (outdir / "timeseries.csv").string(), name));
    return static_cast<std::size_t>(it - header.begin());
  };
  const std::array<std::size_t, 4> columns = {column("N_r"), column("N_g"), column("N_g_plus"),
                                              column("N_g_minus")};
  const Config config = load_config(outdir / "config.toml", {});
  nlohmann::json summary = std::filesystem::exists(outdir / "summary.json")
                               ? read_json(outdir / "summary.json")
                               : nlohmann::json::object();
  if (config.granulation.enabled && config.granulation.mode == GranulationMode::population)
    return fit_population_outdir(outdir, config, summary);
  KineticFit fit;
  if (!config.granulation.enabled)
    fit.message = "granulation is disabled in this run: nothing to fit";
  else
    fit = fit_kinetic_model(kinetic_data(rows, columns, config.granulation));
  const double final_size = rows.empty() ? 0.0 : rows.back()[columns[1]];
  const bool survived = config.granulation.enabled &&
                        final_size > static_cast<double>(config.granulation.disappear_threshold);
  nlohmann::json j = to_json(fit);
  summary["fit"] = j;
  summary["k_plus"] = fit.k_plus;
  summary["k_minus"] = fit.k_minus;
  summary["k_plus_err"] = fit.k_plus_err;
  summary["k_minus_err"] = fit.k_minus_err;
  summary["N_g_final"] = final_size;
  summary["granule_survived"] = survived;
  j["N_g_final"] = final_size;
  j["granule_survived"] = survived;
  write_json_atomic(outdir / "fit.json", j);
  write_json_atomic(outdir / "summary.json", summary);
  return fit;
}

} // namespace granudrum
