// The program's support in the library (granudrum/app/): the progress display's lines and its
// 10 s spacing on a fake clock, the bed of a run (read, or filled when no --bed is given) and
// where the plotting tools are found.
#include "granudrum/app/progress_printer.hpp"
#include "granudrum/app/run_inputs.hpp"
#include "granudrum/app/tools_dir.hpp"
#include "granudrum/core/error.hpp"
#include "support/files.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;
using std::chrono::seconds;

Progress run_progress(double done, double total) {
  Progress p;
  p.stage = "run";
  p.done = done;
  p.total = total;
  p.rate_per_hour = 12.5;
  p.eta_s = 3725.0;
  return p;
}

TEST(Hms, FormatsAndRefusesNonsense) {
  EXPECT_EQ(hms(0.0), "00:00:00");
  EXPECT_EQ(hms(3725.9), "01:02:05");
  EXPECT_EQ(hms(-1.0), "--:--:--");
  EXPECT_EQ(hms(std::nan("")), "--:--:--");
  EXPECT_EQ(hms(2e8), "--:--:--");
}

TEST(ProgressText, PlainLinesAndTheBar) {
  EXPECT_EQ(progress_text(run_progress(0.5, 2.0), false),
            "run: 0.500/2 rotations (25.0%), 12.5 rotations/hour, ETA 01:02:05\n");
  EXPECT_EQ(
      progress_text(run_progress(0.5, 2.0), true),
      "\r\033[K[#######                       ]   0.50/2 rotations  12.5 rot/h  ETA 01:02:05");
  // The final bar ends its line.
  EXPECT_EQ(
      progress_text(run_progress(2.0, 2.0), true),
      "\r\033[K[##############################]   2.00/2 rotations  12.5 rot/h  ETA 01:02:05\n");
  Progress fill;
  fill.stage = "fill";
  fill.done = 0.0123456;
  fill.total = 300;
  fill.eta_s = 1.5e-9;
  EXPECT_EQ(progress_text(fill, false), "fill: t = 0.01235 s simulated, 300 particles inserted, "
                                        "kinetic energy 1.5e-09 J/particle\n");
  EXPECT_EQ(progress_text(fill, true), "\r\033[Kfill: t = 0.01235 s simulated, 300 particles "
                                       "inserted, kinetic energy 1.5e-09 J/particle");
}

// What a printer wrote into its temporary file.
std::string written(std::FILE* f) {
  std::fflush(f);
  std::rewind(f);
  std::string s;
  for (int c; (c = std::fgetc(f)) != EOF;)
    s.push_back(static_cast<char>(c));
  return s;
}

struct FakeClock {
  std::chrono::steady_clock::time_point t{seconds(1000)};
  ProgressPrinter::Clock clock() {
    return [this] { return t; };
  }
};

TEST(ProgressPrinter, PlainLinesAreTenSecondsApartButTheFinalOneAlwaysShows) {
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::tmpfile(), &std::fclose);
  ASSERT_TRUE(f);
  FakeClock fake;
  ProgressPrinter printer(false, false, f.get(), fake.clock());
  printer(run_progress(0.1, 1.0)); // the first is printed
  fake.t += seconds(9);
  printer(run_progress(0.2, 1.0)); // 9 s later: skipped
  fake.t += seconds(1);
  printer(run_progress(0.3, 1.0)); // 10 s after the first: printed
  fake.t += seconds(1);
  printer(run_progress(1.0, 1.0)); // the final one, 1 s later: printed
  printer.end_line();              // no bar to end
  EXPECT_EQ(written(f.get()),
            "run: 0.100/1 rotations (10.0%), 12.5 rotations/hour, ETA 01:02:05\n"
            "run: 0.300/1 rotations (30.0%), 12.5 rotations/hour, ETA 01:02:05\n"
            "run: 1.000/1 rotations (100.0%), 12.5 rotations/hour, ETA 01:02:05\n");
}

TEST(ProgressPrinter, TheBarIsRedrawnEveryTimeAndQuietPrintsNothing) {
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::tmpfile(), &std::fclose);
  ASSERT_TRUE(f);
  FakeClock fake;
  ProgressPrinter bar(false, true, f.get(), fake.clock());
  bar(run_progress(0.5, 2.0));
  bar(run_progress(0.5, 2.0)); // no spacing on a terminal
  bar.end_line();
  const std::string one = progress_text(run_progress(0.5, 2.0), true);
  EXPECT_EQ(written(f.get()), one + one + "\n");

  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> g(std::tmpfile(), &std::fclose);
  ASSERT_TRUE(g);
  ProgressPrinter quiet(true, true, g.get(), fake.clock());
  quiet(run_progress(2.0, 2.0));
  quiet.end_line();
  EXPECT_EQ(written(g.get()), "");
}

// A bed of three particles in a small drum.
Bed small_bed() {
  Bed bed;
  bed.drum_diameter_m = 1e-3;
  bed.drum_length_m = 1e-3;
  bed.drum_n_facets = 24;
  bed.density_kg_m3 = 2500.0;
  for (int k = 0; k < 3; ++k)
    bed.particles.add({1e-4 * k, -3e-4, 5e-4}, 2e-5, 2500.0);
  return bed;
}

// A fill of a few particles, at rest when still far from settled (2 ms simulated at most): quick.
const std::vector<std::string> small_fill = {
    "particles.count=50",    "particles.d_min_m=40e-6",      "particles.alpha=2",
    "granulation.n_wet=10",  "granulation.n_granule=5",      "granulation.disappear_threshold=1",
    "fill.max_time_s=0.002", "fill.ke_per_particle_J=1e-11", "run.threads=1"};

TEST(RunInputs, AGivenBedIsReadAndNotFilled) {
  const fs::path dir = fs::path(::testing::TempDir()) / "app_support_bed";
  fs::create_directories(dir);
  write_bed(dir / "bed.txt", small_bed());
  std::vector<std::string> notices;
  FillHooks hooks;
  hooks.log = [&](const std::string& s) { notices.push_back(s); };
  const Bed bed = bed_or_fill(default_config(), dir / "bed.txt", 1, hooks);
  EXPECT_EQ(bed.particles.size(), 3u);
  EXPECT_TRUE(notices.empty()); // no fill, nothing said
  EXPECT_THROW((void)bed_or_fill(default_config(), dir / "missing.txt", 1, hooks), Error);
  fs::remove_all(dir);
}

TEST(RunInputs, NoBedFillsTheDrumAndSaysSo) {
  const Config config = parse_config("", "test", small_fill);
  std::vector<std::string> notices;
  int ended = 0;
  FillHooks hooks;
  hooks.log = [&](const std::string& s) { notices.push_back(s); };
  hooks.end_line = [&] { ++ended; };
  const Bed bed = bed_or_fill(config, {}, 1, hooks);
  EXPECT_EQ(bed.particles.size(), 50u);
  ASSERT_EQ(notices.size(), 2u);
  EXPECT_EQ(notices[0], "no --bed given: filling the drum first");
  EXPECT_EQ(notices[1].rfind("bed: fill level s_f = ", 0), 0u) << notices[1];
  EXPECT_EQ(ended, 1); // the progress line is ended before the bed's line
}

TEST(RunInputs, OnSeveralRanksTheFillSaysWhereAndAStopRequestStopsIt) {
  const Config config = parse_config("", "test", small_fill);
  std::vector<std::string> notices;
  const std::atomic<bool> stop{true};
  FillHooks hooks;
  hooks.log = [&](const std::string& s) { notices.push_back(s); };
  hooks.stop_requested = &stop;
  EXPECT_THROW((void)bed_or_fill(config, {}, 2, hooks), FillStopped);
  EXPECT_EQ(notices,
            std::vector<std::string>{"no --bed given: filling the drum first (on rank 0)"});
}

TEST(RunInputs, TheConfigurationOfOneProcessIsLoadedWithItsOverrides) {
  const fs::path dir = fs::path(::testing::TempDir()) / "app_support_config";
  fs::create_directories(dir);
  std::ofstream(dir / "c.toml") << "[particles]\ncount = 400\n";
  RunComm one;
  const Config c = load_config_everywhere(one, dir / "c.toml", {"particles.count=500"});
  EXPECT_EQ(c.particles.count, 500u);
  fs::remove_all(dir);
}

TEST(ToolsDir, TheEnvironmentFirstThenBesideTheExecutableThenTheSources) {
  const fs::path root = fs::path(::testing::TempDir()) / "app_support_tools";
  fs::remove_all(root);
  fs::create_directories(root / "bin");
  fs::create_directories(root / "src" / "tools");
  std::ofstream(root / "src" / "tools" / "plot_drum.py") << "";
  ::unsetenv("GRANUDRUM_TOOLS");
  EXPECT_EQ(find_tools_dir(root / "bin" / "granudrum", root / "src"), root / "src" / "tools");
  EXPECT_EQ(find_tools_dir(root / "bin" / "granudrum", root / "nothing"), fs::path());
  fs::create_directories(root / "share" / "granudrum" / "tools");
  std::ofstream(root / "share" / "granudrum" / "tools" / "plot_drum.py") << "";
  EXPECT_EQ(find_tools_dir(root / "bin" / "granudrum", root / "src"),
            root / "bin" / "../share/granudrum/tools");
  ::setenv("GRANUDRUM_TOOLS", "/elsewhere", 1);
  EXPECT_EQ(find_tools_dir(root / "bin" / "granudrum", root / "src"), fs::path("/elsewhere"));
  ::unsetenv("GRANUDRUM_TOOLS");
  fs::remove_all(root);
}

} // namespace
} // namespace granudrum
