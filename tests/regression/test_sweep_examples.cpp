// The sweep examples: every file of examples/sweeps expands into valid runs, and the reduced
// phase diagram (examples/sweeps/phase-diagram-quick.toml) runs as it stands, with its tables
// and, where matplotlib is installed, its phase-diagram plot (issue #6: what CI runs).
#include "granudrum/sweep/sweep_spec.hpp"

#include "support/files.hpp"
#include <fmt/format.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>

namespace granudrum::sweep {
namespace {

namespace fs = std::filesystem;

const fs::path examples = fs::path(GRANUDRUM_SOURCE_DIR) / "examples" / "sweeps";

using testing::read_text;

TEST(SweepExamples, EveryExampleExpandsIntoValidRuns) {
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(examples)) {
    if (e.path().extension() != ".toml")
      continue;
    ++files;
    SCOPED_TRACE(e.path().string());
    const ExpandedSweep s = expand(load_sweep(e.path()));
    EXPECT_GE(s.runs.size(), 3u); // the baseline: one point on three beds
  }
  // The five studies of docs/study.md §8, the baseline on three beds, the reduced phase diagram
  // and the two time-step convergence studies (docs/models.md).
  EXPECT_EQ(files, 9u);
  const ExpandedSweep pd = expand(load_sweep(examples / "phase-diagram.toml"));
  EXPECT_EQ(pd.points.size(), 35u);
  EXPECT_EQ(pd.spec.beds, 3u);
}

TEST(SweepExamples, ReducedPhaseDiagramRunsFromItsFile) {
  const fs::path out = fs::temp_directory_path() / fmt::format("granudrum-pd-quick-{}", getpid());
  fs::remove_all(out);
  const fs::path binary = fs::path(GRANUDRUM_BINARY_DIR) / "apps" / "granudrum";
  const fs::path log = out.string() + ".log";
  const std::string cmd =
      fmt::format("'{}' sweep '{}' -o '{}' -j 2 > '{}' 2>&1", binary.string(),
                  (examples / "phase-diagram-quick.toml").string(), out.string(), log.string());
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << read_text(log);
  const std::string results = read_text(out / "results.csv");
  EXPECT_EQ(std::count(results.begin(), results.end(), '\n'), 5) << results; // header + 4 runs
  EXPECT_EQ(std::count(results.begin(), results.end(), ',') > 0, true);
  EXPECT_EQ(results.find(",failed,"), std::string::npos) << results;
  const std::string points = read_text(out / "points.csv");
  EXPECT_EQ(std::count(points.begin(), points.end(), '\n'), 5) << points;
  // The plots need Debian's python3-matplotlib; where it is installed they must be made.
  if (std::system("/usr/bin/python3 -c 'import matplotlib, numpy' > /dev/null 2>&1") == 0) {
    EXPECT_TRUE(fs::exists(out / "plots" / "phase_diagram.png"))
        << read_text(out / "plots" / "plot.log");
    EXPECT_TRUE(fs::exists(out / "plots" / "rates.png"));
    EXPECT_TRUE(fs::exists(out / "plots" / "curves.png"));
  }
  if (!::testing::Test::HasFailure()) {
    fs::remove_all(out);
    fs::remove(log);
  }
}

} // namespace
} // namespace granudrum::sweep
