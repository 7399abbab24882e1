// Regression of granulation.mode = "population" on the cut-down quick wet drum (400 particles,
// half of them wet at random): the population files have their documented columns and agree with
// each other and with timeseries.csv (granules per sample, the number and particle balances of
// the events), summary.json and population.json hold the rates, and a run stopped and resumed
// writes the same files as one that was not.
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/drum_run.hpp"

#include "support/bed_cache.hpp"
#include "support/files.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <iostream>
#include <map>
#include <string>
#include <unistd.h>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

// examples/quick-population.toml cut down like the quick wet tests (400 particles), with half of
// them wet and granules from 3 particles, so that a short run sees events.
Config population_config(double rotations) {
  const std::vector<std::string> o = {"particles.count=400",
                                      "granulation.wet_fraction=0.5",
                                      "granulation.min_granule_size=3",
                                      fmt::format("run.rotations={}", rotations),
                                      "run.checkpoint_every_rotations=0.05",
                                      "run.snapshot_every_rotations=0",
                                      "run.sample_every_steps=100",
                                      "output.picture=false",
                                      "output.vtk=false",
                                      "run.threads=1"};
  return parse_config(
      testing::read_text(fs::path(GRANUDRUM_SOURCE_DIR) / "examples/quick-population.toml"),
      "quick-population.toml", o);
}

class PopulationDrum : public ::testing::Test {
protected:
  static fs::path scratch() {
    static const fs::path d =
        fs::temp_directory_path() / ("granudrum-population-" + std::to_string(getpid()));
    return d;
  }
  static void TearDownTestSuite() { fs::remove_all(scratch()); }
  static const Bed& bed() {
    static const Bed b = testing::cached_bed(population_config(0.08));
    return b;
  }
  static RunOptions options(const std::string& name) {
    RunOptions o;
    o.outdir = scratch() / name;
    return o;
  }
};

std::vector<std::vector<double>> read(const fs::path& file, std::vector<std::string>* header) {
  return read_csv_numeric(file, header);
}

TEST_F(PopulationDrum, FilesAgreeWithEachOtherAndTheEventsBalance) {
  const Config c = population_config(0.08);
  const RunOptions o = options("run");
  ASSERT_TRUE(run_drum(c, bed(), o).completed);

  std::vector<std::string> gh, eh, ph, th;
  const auto granules = read(o.outdir / "granules.csv", &gh);
  const auto events = read(o.outdir / "events.csv", &eh);
  const auto psd = read(o.outdir / "granule_psd.csv", &ph);
  const auto series = read(o.outdir / "timeseries.csv", &th);
  EXPECT_EQ(gh, (std::vector<std::string>{"step", "t_s", "N_r", "granule", "count", "volume_m3",
                                          "liquid_m3", "x_m", "y_m", "z_m", "rg_m", "born_s"}));
  EXPECT_EQ(eh, (std::vector<std::string>{"step", "t_s", "previous_t_s", "event", "kind", "granule",
                                          "count", "volume_m3", "particle", "part_granule",
                                          "part_count", "part_volume_m3"}));
  // Count classes [3, 6), [6, 12), ..., [192, 384), [384, inf): 8 classes (384 <= 400 particles).
  ASSERT_EQ(ph.size(), 9u + 2u * 8u);
  EXPECT_EQ(ph[9], "number_3_6");
  EXPECT_EQ(ph[16], "number_384_inf");
  EXPECT_EQ(ph[17], "volume_m3_3_6");

  // One size distribution per sample: the wet particles are there from step 0.
  ASSERT_EQ(psd.size(), series.size());
  const std::size_t wet = 200; // 0.5 of 400
  std::map<double, std::vector<std::vector<double>>> granules_at;
  for (const auto& row : granules)
    granules_at[row[0]].push_back(row);
  std::size_t previous = 0;
  std::map<int, std::size_t> kinds;
  std::size_t e = 0;
  for (std::size_t s = 0; s < psd.size(); ++s) {
    const auto& row = psd[s];
    EXPECT_EQ(row[0], series[s][0]);
    const auto& here = granules_at[row[0]];
    ASSERT_EQ(row[3], static_cast<double>(here.size())) << "step " << row[0];
    double in_granules = 0.0, largest = 0.0, per_class = 0.0;
    for (const auto& g : here) {
      in_granules += g[4];
      largest = std::max(largest, g[4]);
      EXPECT_GE(g[4], 3.0);
    }
    for (std::size_t k = 9; k < 17; ++k)
      per_class += row[k];
    EXPECT_EQ(per_class, row[3]);
    EXPECT_EQ(row[4] + in_granules, static_cast<double>(wet));
    EXPECT_EQ(row[5], largest);
    // The number balance of the events seen at this sample (docs/population.md).
    long long n = static_cast<long long>(previous);
    while (e < events.size() && events[e][0] == row[0]) {
      const double id = events[e][3];
      const int kind = static_cast<int>(events[e][4]);
      ++kinds[kind];
      long long parts = 0;
      for (; e < events.size() && events[e][0] == row[0] && events[e][3] == id; ++e)
        ++parts;
      if (kind == 0)
        ++n;
      else if (kind == 5)
        --n;
      else if (kind == 2)
        n += parts - 1;
      else if (kind == 1)
        n -= parts - 1;
    }
    if (s > 0) {
      EXPECT_EQ(n, static_cast<long long>(here.size())) << "step " << row[0];
    }
    previous = here.size();
  }
  EXPECT_EQ(e, events.size()) << "events at a step with no sample";
  std::cout << "[ population ] " << psd.size() << " samples, events by kind:";
  for (int k = 0; k < 6; ++k)
    std::cout << " " << kinds[k];
  std::cout << "; granules at the end " << psd.back()[3] << ", largest " << psd.back()[5] << "\n";
  // Half the bed wet, 0.08 rotations from rest: granules nucleate, merge and grow (measured: 1
  // nucleation, 4 coalescences, 41 accretions, no erosion or breakage yet; every kind is
  // exercised by tests/unit/test_granule_population.cpp).
  EXPECT_GT(kinds[0], 0u) << "nucleation";
  EXPECT_GT(kinds[1], 0u) << "coalescence";
  EXPECT_GT(kinds[3], 0u) << "accretion";

  const nlohmann::json summary = read_json(o.outdir / "summary.json");
  ASSERT_TRUE(summary.contains("population"));
  EXPECT_EQ(summary["population"]["samples"], psd.size());
  EXPECT_EQ(summary["population"]["events"]["accretion"], kinds[3]);
  EXPECT_EQ(summary["population"]["fits"].size(), 3u);
  // The population at the end is the last row of granule_psd.csv; the best fit is one of the
  // three (there were coalescences).
  const nlohmann::json& final_population = summary["population"]["final"];
  EXPECT_EQ(final_population["granules"].get<double>(), psd.back()[3]);
  EXPECT_EQ(final_population["largest"].get<double>(), psd.back()[5]);
  EXPECT_EQ(final_population["d50_m"].get<double>(), psd.back()[7]);
  EXPECT_EQ(final_population["N_r"].get<double>(), psd.back()[2]);
  const std::string best = summary["population"]["best_fit"].get<std::string>();
  EXPECT_TRUE(best == "constant" || best == "sum" || best == "equipartition") << best;
  EXPECT_GE(summary["population_seconds"].get<double>(), 0.0);
  EXPECT_EQ(read_json(o.outdir / "population.json"), summary["population"]);
  EXPECT_FALSE(read_json(o.outdir / "fit.json")["converged"].get<bool>());
  // granudrum fit computes the rates again from the files, to the same bits.
  const std::string population = testing::read_text(o.outdir / "population.json");
  fs::remove(o.outdir / "population.json");
  EXPECT_FALSE(fit_outdir(o.outdir).converged);
  EXPECT_EQ(testing::read_text(o.outdir / "population.json"), population);
}

TEST_F(PopulationDrum, StoppedAndResumedRunWritesTheSameFiles) {
  const Config c = population_config(0.08);
  const RunOptions whole = options("whole");
  ASSERT_TRUE(run_drum(c, bed(), whole).completed);
  RunOptions parts = options("parts");
  parts.stop_at_rotations = 0.04;
  ASSERT_FALSE(run_drum(c, bed(), parts).completed);
  RunOptions resume = options("parts");
  ASSERT_TRUE(resume_drum(resume).completed);
  for (const char* name :
       {"granules.csv", "events.csv", "granule_psd.csv", "timeseries.csv", "population.json"}) {
    EXPECT_EQ(testing::read_text(resume.outdir / name), testing::read_text(whole.outdir / name))
        << name;
  }
}

// RunOptions::follow_population = false (what bench/bench_population.cpp compares with) runs
// the same physics without the analysis: the same time series, bit for bit, and none of the
// population's files.
TEST_F(PopulationDrum, WithoutThePopulationTheRunIsTheSame) {
  const Config c = population_config(0.02);
  const RunOptions with = options("with");
  ASSERT_TRUE(run_drum(c, bed(), with).completed);
  RunOptions without = options("without");
  without.follow_population = false;
  ASSERT_TRUE(run_drum(c, bed(), without).completed);
  EXPECT_EQ(testing::read_text(without.outdir / "timeseries.csv"),
            testing::read_text(with.outdir / "timeseries.csv"));
  for (const char* name : {"granules.csv", "events.csv", "granule_psd.csv", "population.json"}) {
    EXPECT_TRUE(fs::exists(with.outdir / name)) << name;
    EXPECT_FALSE(fs::exists(without.outdir / name)) << name;
  }
  EXPECT_GT(read_json(with.outdir / "summary.json")["population_seconds"].get<double>(), 0.0);
}

TEST(PopulationConfig, KeysOfTheOtherModeAreRefused) {
  const auto refused = [](const std::vector<std::string>& o, const std::string& key) {
    try {
      parse_config("", "t.toml", o);
      return std::string("accepted");
    } catch (const Error& e) {
      return std::string(e.what()).find(key) != std::string::npos ? std::string("named")
                                                                  : std::string(e.what());
    }
  };
  EXPECT_EQ(refused({"granulation.mode=population", "granulation.n_wet=50"}, "granulation.n_wet"),
            "named");
  EXPECT_EQ(refused({"granulation.wet_fraction=0.2"}, "granulation.wet_fraction"), "named");
  EXPECT_EQ(refused({"granulation.mode=population", "granulation.min_granule_size=1"},
                    "granulation.min_granule_size"),
            "named");
  EXPECT_EQ(refused({"granulation.mode=population", "granulation.wet_fraction=0"},
                    "granulation.wet_fraction"),
            "named");
  EXPECT_EQ(refused({"granulation.mode=sideways"}, "granulation.mode"), "named");
  // The resolved configuration of a population run reads back (it lists the seed keys at their
  // defaults).
  const Config c =
      parse_config("", "t.toml", std::vector<std::string>{"granulation.mode=population"});
  EXPECT_EQ(parse_config(to_toml(c), "resolved.toml"), c);
}

} // namespace
} // namespace granudrum
