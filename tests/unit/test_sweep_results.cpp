// Sweep tables: run states and the results/points aggregation, on a sweep folder made of
// synthetic summary.json files (no simulation).
#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sweep/sweep_results.hpp"
#include "granudrum/sweep/sweep_spec.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>
#include <unistd.h>

namespace granudrum::sweep {
namespace {

namespace fs = std::filesystem;

std::vector<std::vector<std::string>> parse_csv(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> fields;
    std::string field;
    bool quoted = false;
    for (char c : line) {
      if (c == '"') {
        quoted = !quoted;
      } else if (c == ',' && !quoted) {
        fields.push_back(field);
        field.clear();
      } else {
        field += c;
      }
    }
    fields.push_back(field);
    rows.push_back(fields);
  }
  return rows;
}

// Rows as column-name -> value maps.
std::vector<std::map<std::string, std::string>> table(const std::string& text) {
  const auto rows = parse_csv(text);
  std::vector<std::map<std::string, std::string>> out;
  for (std::size_t r = 1; r < rows.size(); ++r) {
    EXPECT_EQ(rows[r].size(), rows[0].size()) << "row " << r;
    std::map<std::string, std::string> m;
    for (std::size_t c = 0; c < rows[0].size() && c < rows[r].size(); ++c)
      m[rows[0][c]] = rows[r][c];
    out.push_back(m);
  }
  return out;
}

class SweepTablesTest : public ::testing::Test {
protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("granudrum-sweep-tables-" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "runs");
    fs::create_directories(dir_ / "status");
    sweep_ = expand(parse_sweep(R"(
beds = 3
[grid]
"particles.alpha" = [2, 4]
"liquid.capillary_law" = ["richefeu"]
)",
                                "t.toml", "."));
    write_json_atomic(dir_ / "sweep.json", manifest(sweep_));
  }
  void TearDown() override { fs::remove_all(dir_); }

  void summary(std::size_t run, double k_plus, double k_minus, double n_g_final, bool survived,
               bool converged = true, bool completed = true) {
    const fs::path d = dir_ / "runs" / sweep_.runs[run].id;
    fs::create_directories(d);
    nlohmann::json s;
    s["completed"] = completed;
    s["steps"] = 1000;
    s["rotations"] = 0.5;
    s["dt_s"] = 1e-7;
    s["wall_time_s"] = 3.0;
    s["drum"] = {{"diameter_m", 1e-3}};
    s["bed"] = {{"fill_level", 0.55}};
    s["config"] = {{"particles", {{"d_min_m", 1e-5}, {"mean_diameter_m", 1.5e-5}, {"alpha", 2.0}}}};
    s["k_plus"] = k_plus;
    s["k_minus"] = k_minus;
    s["k_plus_err"] = 1.0;
    s["k_minus_err"] = 0.5;
    s["N_g_final"] = n_g_final;
    s["granule_survived"] = survived;
    s["fit"] = {{"converged", converged},
                {"granule_survives", k_plus > k_minus},
                {"asymptote", 1.0},
                {"message", converged ? "converged" : "too few points"}};
    write_json_atomic(d / "summary.json", s);
  }

  fs::path dir_;
  ExpandedSweep sweep_;
};

TEST_F(SweepTablesTest, RunStatesFromTheFiles) {
  const SweepLayout layout{dir_};
  summary(0, 10, 2, 120, true);
  summary(1, 10, 2, 120, true, true, false); // not completed
  fs::create_directories(layout.run_dir(sweep_.runs[2].id));
  write_json_atomic(layout.run_status(sweep_.runs[3].id),
                    {{"status", "failed"}, {"message", "unstable"}});
  EXPECT_EQ(run_status(layout, sweep_.runs[0].id).state, RunState::done);
  EXPECT_EQ(run_status(layout, sweep_.runs[1].id).state, RunState::unfinished);
  EXPECT_EQ(run_status(layout, sweep_.runs[2].id).state, RunState::unfinished);
  const RunStatus failed = run_status(layout, sweep_.runs[3].id);
  EXPECT_EQ(failed.state, RunState::failed);
  EXPECT_EQ(failed.message, "unstable");
  EXPECT_EQ(run_status(layout, sweep_.runs[4].id).state, RunState::not_started);
}

TEST_F(SweepTablesTest, ResultsHaveOneRowPerRunAndPointsAggregateTheBeds) {
  summary(0, 10, 2, 120, true);
  summary(1, 14, 4, 140, true);
  summary(2, 12, 6, 100, true, false); // fit not converged: grows falls back to survived
  summary(3, 3, 5, 5, false);
  write_json_atomic(
      dir_ / "status" / (sweep_.runs[4].id + ".json"),
      {{"status", "failed"}, {"message", "exit status 1: particle 3 left the drum, reduce dt"}});
  // run 5 not started
  const SweepTables t = build_tables(dir_);
  EXPECT_EQ(t.runs, 6u);
  EXPECT_EQ(t.done, 4u);
  EXPECT_EQ(t.failed, 1u);
  EXPECT_EQ(t.not_started, 1u);
  const auto results = table(t.results_csv);
  ASSERT_EQ(results.size(), 6u);
  EXPECT_EQ(results[0].at("run"), sweep_.runs[0].id);
  EXPECT_EQ(results[0].at("particles.alpha"), "2");
  EXPECT_EQ(results[0].at("liquid.capillary_law"), "richefeu"); // strings without quotes
  EXPECT_EQ(results[0].at("seed"), "1");
  EXPECT_EQ(results[0].at("status"), "done");
  EXPECT_EQ(results[0].at("k_plus"), "10");
  EXPECT_EQ(results[0].at("k_minus_err"), "0.5");
  EXPECT_EQ(results[0].at("survived"), "1");
  EXPECT_EQ(results[0].at("grows"), "1");
  EXPECT_EQ(results[2].at("fit_converged"), "0");
  EXPECT_EQ(results[2].at("message"), "too few points");
  EXPECT_EQ(results[3].at("grows"), "0");
  EXPECT_EQ(results[3].at("particles.alpha"), "4");
  EXPECT_EQ(results[4].at("status"), "failed");
  EXPECT_EQ(results[4].at("k_plus"), "");
  EXPECT_NE(results[4].at("message").find("left the drum"), std::string::npos);
  EXPECT_EQ(results[5].at("status"), "not_started");

  const auto points = table(t.points_csv);
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points[0].at("particles.alpha"), "2");
  EXPECT_EQ(points[0].at("beds"), "3");
  EXPECT_EQ(points[0].at("beds_done"), "3");
  EXPECT_DOUBLE_EQ(std::stod(points[0].at("k_plus_mean")), 12.0);
  EXPECT_DOUBLE_EQ(std::stod(points[0].at("k_plus_std")), 2.0); // sample std of 10, 14, 12
  EXPECT_DOUBLE_EQ(std::stod(points[0].at("k_minus_mean")), 4.0);
  EXPECT_DOUBLE_EQ(std::stod(points[0].at("k_minus_std")), 2.0);
  EXPECT_DOUBLE_EQ(std::stod(points[0].at("N_g_final_mean")), 120.0);
  EXPECT_DOUBLE_EQ(std::stod(points[0].at("N_g_final_std")), 20.0);
  EXPECT_EQ(points[0].at("grows"), "1");
  EXPECT_DOUBLE_EQ(std::stod(points[0].at("wall_time_s_total")), 9.0);
  EXPECT_EQ(points[1].at("beds_done"), "1");
  EXPECT_EQ(points[1].at("beds_failed"), "1");
  EXPECT_EQ(points[1].at("k_plus_std"), ""); // one bed: no spread
  EXPECT_EQ(points[1].at("grows"), "0");
}

// Mode "population": the kernel fits, the breakage rate and the population at the end are
// columns of results.csv (from summary.json -> population), their means over the beds columns
// of points.csv; a run of mode "seed" leaves them empty.
TEST_F(SweepTablesTest, PopulationRunsTableTheirKernelFits) {
  const auto population_summary = [&](std::size_t run, double beta0_constant, double d50) {
    summary(run, 0, 0, 0, false, false);
    const fs::path file = dir_ / "runs" / sweep_.runs[run].id / "summary.json";
    nlohmann::json s = read_json(file);
    nlohmann::json fits;
    fits["constant"] = {
        {"beta0", beta0_constant}, {"beta0_err", 0.1}, {"deviance", 9.5}, {"dof", 5}};
    fits["sum"] = {{"beta0", 0.01}, {"beta0_err", 0.001}, {"deviance", 40.0}, {"dof", 5}};
    fits["equipartition"] = {{"beta0", 0.2}, {"beta0_err", 0.02}, {"deviance", 12.0}, {"dof", 5}};
    s["population"] = {{"fits", fits},
                       {"best_fit", "constant"},
                       {"selection_rate_all_per_s", 3.5},
                       {"selection_rate_all_err_per_s", 0.5},
                       {"events", {{"coalescence", 42}, {"breakage", 7}}},
                       {"final", {{"granules", 30}, {"largest", 80}, {"d50_m", d50}}}};
    write_json_atomic(file, s);
  };
  population_summary(0, 1.0, 2e-4);
  population_summary(1, 3.0, 4e-4);
  summary(2, 12, 6, 100, true); // mode "seed"
  const SweepTables t = build_tables(dir_);
  const auto results = table(t.results_csv);
  ASSERT_EQ(results.size(), 6u);
  EXPECT_EQ(results[0].at("beta0_constant"), "1");
  EXPECT_EQ(results[0].at("beta0_constant_err"), "0.1");
  EXPECT_EQ(results[0].at("deviance_constant"), "9.5");
  EXPECT_EQ(results[0].at("beta0_sum"), "0.01");
  EXPECT_EQ(results[0].at("deviance_equipartition"), "12");
  EXPECT_EQ(results[0].at("kernel_dof"), "5");
  EXPECT_EQ(results[0].at("best_kernel"), "constant");
  EXPECT_EQ(results[0].at("breakage_rate_per_s"), "3.5");
  EXPECT_EQ(results[0].at("breakage_rate_err_per_s"), "0.5");
  EXPECT_EQ(results[0].at("coalescences"), "42");
  EXPECT_EQ(results[0].at("breakages"), "7");
  EXPECT_EQ(results[0].at("granules_final"), "30");
  EXPECT_EQ(results[0].at("largest_final"), "80");
  EXPECT_EQ(results[0].at("d50_final_m"), "0.0002");
  EXPECT_EQ(results[0].at("message"), "too few points"); // still the last column
  EXPECT_EQ(results[2].at("beta0_constant"), "");        // mode "seed"
  EXPECT_EQ(results[2].at("best_kernel"), "");
  EXPECT_EQ(results[2].at("k_plus"), "12");
  EXPECT_EQ(results[4].at("beta0_constant"), ""); // not started
  const auto points = table(t.points_csv);
  ASSERT_EQ(points.size(), 2u);
  EXPECT_DOUBLE_EQ(std::stod(points[0].at("beta0_constant_mean")), 2.0); // of 1 and 3
  EXPECT_DOUBLE_EQ(std::stod(points[0].at("beta0_constant_std")), std::sqrt(2.0));
  EXPECT_DOUBLE_EQ(std::stod(points[0].at("d50_final_m_mean")), 3e-4);
  EXPECT_DOUBLE_EQ(std::stod(points[0].at("breakage_rate_per_s_mean")), 3.5);
  EXPECT_EQ(points[1].at("beta0_constant_mean"), ""); // no population run at that point
}

TEST_F(SweepTablesTest, CollectWritesTheTablesAtomically) {
  summary(0, 10, 2, 120, true);
  CollectOptions o;
  o.dir = dir_;
  o.plots = false;
  const SweepTables t = collect(o);
  EXPECT_EQ(t.done, 1u);
  EXPECT_TRUE(fs::exists(dir_ / "results.csv"));
  EXPECT_TRUE(fs::exists(dir_ / "points.csv"));
  for (const auto& e : fs::directory_iterator(dir_)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  }
}

TEST(SweepTables, AFolderWithoutManifestIsRefused) {
  EXPECT_THROW((void)build_tables(fs::temp_directory_path()), Error);
}

} // namespace
} // namespace granudrum::sweep
