// A tiny real sweep through the granudrum binary: 2 points x 2 beds of 300 particles for a
// quarter rotation. Resume after SIGKILL (of one run, then of the whole sweep) gives the same
// results table; --part 1/2 + --part 2/2 + --collect equals the single-machine sweep; a failed
// run is reported and the others go on; folders of other sweeps are refused (issue #6).
#include "granudrum/io/json_file.hpp"

#include "support/files.hpp"
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

const fs::path binary = fs::path(GRANUDRUM_BINARY_DIR) / "apps" / "granudrum";

fs::path work_dir() {
  static const fs::path d = [] {
    const fs::path p =
        fs::temp_directory_path() / ("granudrum-sweep-run-" + std::to_string(getpid()));
    fs::remove_all(p);
    return p;
  }();
  fs::create_directories(d);
  return d;
}

using testing::read_text;

void write_text(const fs::path& p, const std::string& s) {
  std::ofstream(p, std::ios::binary) << s;
}

// The test sweep: the quick wet drum, smaller and shorter.
fs::path sweep_file(const std::string& name, const std::string& grid, int beds, double rotations) {
  const std::string text = fmt::format(R"(
beds = {}
seed = 3
threads_per_run = 1

[base]
file = "{}/examples/quick-wet.toml"
particles.count = 300
granulation.n_granule = 30
granulation.n_wet = 80
run.rotations = {}
run.checkpoint_every_rotations = 0.02
run.snapshot_every_rotations = 0.0
output.vtk = false
output.picture = false

[grid]
{}
)",
                                       beds, GRANUDRUM_SOURCE_DIR, rotations, grid);
  const fs::path p = work_dir() / fmt::format("{}.toml", name);
  write_text(p, text);
  return p;
}

const std::string friction_grid = "\"contact.friction\" = [0.3, 0.6]";

struct Result {
  int exit_code = -1;
  std::string output;
};

// Runs the binary with the arguments; stdout and stderr go to a log that is returned.
Result granudrum(const std::vector<std::string>& args) {
  const fs::path log =
      work_dir() /
      fmt::format("cmd-{}.log", std::chrono::steady_clock::now().time_since_epoch().count());
  std::string cmd = fmt::format("'{}'", binary.string());
  for (const auto& a : args)
    cmd += fmt::format(" '{}'", a);
  cmd += fmt::format(" > '{}' 2>&1", log.string());
  const int status = std::system(cmd.c_str());
  Result r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.output = read_text(log);
  return r;
}

pid_t start_granudrum(const std::vector<std::string>& args, const fs::path& log) {
  std::vector<std::string> words = {binary.string()};
  words.insert(words.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& w : words)
    argv.push_back(w.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

// The table without its wall-clock column(s): what must be identical between two sweeps.
std::string without_wall_time(const std::string& csv) {
  std::istringstream in(csv);
  std::string line, out;
  std::vector<bool> keep;
  bool header = true;
  while (std::getline(in, line)) {
    std::vector<std::string> fields;
    std::string field;
    std::istringstream ls(line);
    while (std::getline(ls, field, ','))
      fields.push_back(field);
    if (line.ends_with(","))
      fields.emplace_back();
    if (header) {
      for (const auto& f : fields)
        keep.push_back(!f.starts_with("wall_time_s"));
      header = false;
    }
    for (std::size_t k = 0; k < fields.size(); ++k) {
      if (k < keep.size() && keep[k])
        out += fields[k] + ",";
    }
    out += "\n";
  }
  return out;
}

std::string status_field(const fs::path& dir, const std::string& id, const char* key) {
  const fs::path p = dir / "status" / (id + ".json");
  if (!fs::exists(p))
    return "";
  try {
    const auto j = read_json(p);
    return j.contains(key) ? (j[key].is_string() ? j[key].get<std::string>() : j[key].dump()) : "";
  } catch (...) {
    return "";
  }
}

// Waits until run `id` is running and has written a checkpoint; returns its pid (0 on time-out).
pid_t wait_for_midway(const fs::path& dir, const std::string& id) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (std::chrono::steady_clock::now() < deadline) {
    if (status_field(dir, id, "status") == "running" &&
        fs::exists(dir / "runs" / id / "checkpoint.bin")) {
      return static_cast<pid_t>(std::stol(status_field(dir, id, "pid")));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return 0;
}

// The uninterrupted single-machine sweep, made once.
const fs::path& reference() {
  static const fs::path dir = [] {
    const fs::path d = work_dir() / "reference";
    const Result r = granudrum({"sweep", sweep_file("sweep", friction_grid, 2, 0.25).string(), "-o",
                                d.string(), "-j", "2", "--no-plots"});
    EXPECT_EQ(r.exit_code, 0) << r.output;
    return d;
  }();
  return dir;
}

// A new sweep folder that starts with the reference's manifest and beds (a rerun of the same
// sweep whose beds are already filled), so that the tests do not fill them again.
fs::path copy_of_reference_beds(const std::string& name) {
  const fs::path d = work_dir() / name;
  fs::remove_all(d);
  fs::create_directories(d);
  fs::copy(reference() / "beds", d / "beds", fs::copy_options::recursive);
  return d;
}

std::vector<std::string> run_ids(const fs::path& dir) {
  std::vector<std::string> ids;
  const nlohmann::json manifest = read_json(dir / "sweep.json");
  for (const auto& r : manifest.at("runs"))
    ids.push_back(r.at("id").get<std::string>());
  return ids;
}

void check_reference() {
  const fs::path& d = reference();
  const std::string results = read_text(d / "results.csv");
  ASSERT_FALSE(results.empty());
  EXPECT_EQ(std::count(results.begin(), results.end(), '\n'), 5); // header + 4 runs
  EXPECT_EQ(results.find("not_started"), std::string::npos);
  EXPECT_EQ(results.find("failed"), std::string::npos);
  const std::string points = read_text(d / "points.csv");
  EXPECT_EQ(std::count(points.begin(), points.end(), '\n'), 3);
  // Two beds (one per seed), shared by both frictions.
  std::size_t beds = 0;
  for (const auto& e : fs::directory_iterator(d / "beds"))
    beds += e.path().extension() == ".txt" ? 1 : 0;
  EXPECT_EQ(beds, 2u);
  // A rerun does nothing and keeps the table.
  const Result again =
      granudrum({"sweep", (work_dir() / "sweep.toml").string(), "-o", d.string(), "--no-plots"});
  EXPECT_EQ(again.exit_code, 0) << again.output;
  EXPECT_NE(again.output.find("4 to do here") == std::string::npos
                ? again.output.find("0 to do here")
                : std::string::npos,
            std::string::npos)
      << again.output;
  EXPECT_EQ(without_wall_time(read_text(d / "results.csv")), without_wall_time(results));
}

void check_resume_after_sigkill() {
  const fs::path ref = reference();
  const fs::path d = copy_of_reference_beds("killed");
  const fs::path file = work_dir() / "sweep.toml";
  const std::vector<std::string> args = {"sweep", file.string(), "-o",        d.string(),
                                         "-j",    "1",           "--no-plots"};
  const pid_t sweep = start_granudrum(args, work_dir() / "killed-1.log");
  // The folder's manifest appears at the start; the run ids come from it.
  for (int i = 0; i < 2000 && !fs::exists(d / "sweep.json"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const auto ids = run_ids(d);
  ASSERT_EQ(ids.size(), 4u);
  // Kill the first run midway: the sweep reports it and goes on with the others.
  const pid_t first = wait_for_midway(d, ids[0]);
  ASSERT_GT(first, 0);
  ASSERT_EQ(::kill(first, SIGKILL), 0);
  // Kill the whole sweep while the second run is midway: its run dies with it.
  const pid_t second = wait_for_midway(d, ids[1]);
  ASSERT_GT(second, 0);
  ASSERT_EQ(::kill(sweep, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(sweep, &status, 0), sweep);
  EXPECT_TRUE(WIFSIGNALED(status));
  for (int i = 0; i < 200 && ::kill(second, 0) == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_NE(::kill(second, 0), 0) << "the run outlived its sweep";
  EXPECT_NE(status_field(d, ids[0], "message").find("signal 9"), std::string::npos);
  EXPECT_FALSE(fs::exists(d / "runs" / ids[0] / "fit.json"));
  EXPECT_FALSE(fs::exists(d / "runs" / ids[1] / "fit.json"));
  // The rerun resumes both from their checkpoints and runs the rest.
  const Result r = granudrum(args);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find(fmt::format("resume {}", ids[0])), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(fmt::format("resume {}", ids[1])), std::string::npos) << r.output;
  EXPECT_EQ(without_wall_time(read_text(d / "results.csv")),
            without_wall_time(read_text(ref / "results.csv")));
  EXPECT_EQ(without_wall_time(read_text(d / "points.csv")),
            without_wall_time(read_text(ref / "points.csv")));
}

void check_parts_and_collect() {
  const fs::path ref = reference();
  const fs::path d = copy_of_reference_beds("parts");
  const fs::path file = work_dir() / "sweep.toml";
  const Result p1 = granudrum(
      {"sweep", file.string(), "-o", d.string(), "--part", "1/2", "-j", "2", "--no-plots"});
  ASSERT_EQ(p1.exit_code, 0) << p1.output;
  EXPECT_FALSE(fs::exists(d / "results.csv")); // a part leaves the tables to --collect
  const auto ids = run_ids(d);
  EXPECT_TRUE(fs::exists(d / "runs" / ids[0] / "summary.json"));
  EXPECT_FALSE(fs::exists(d / "runs" / ids[1]));
  EXPECT_TRUE(fs::exists(d / "runs" / ids[2] / "summary.json"));
  EXPECT_FALSE(fs::exists(d / "runs" / ids[3]));
  const Result early = granudrum({"sweep", "--collect", d.string(), "--no-plots"});
  EXPECT_EQ(early.exit_code, 1) << early.output; // half of the runs are missing
  EXPECT_NE(early.output.find("2 not started"), std::string::npos) << early.output;
  const Result p2 = granudrum(
      {"sweep", file.string(), "-o", d.string(), "--part", "2/2", "-j", "2", "--no-plots"});
  ASSERT_EQ(p2.exit_code, 0) << p2.output;
  const Result c = granudrum({"sweep", "--collect", d.string(), "--no-plots"});
  ASSERT_EQ(c.exit_code, 0) << c.output;
  EXPECT_EQ(without_wall_time(read_text(d / "results.csv")),
            without_wall_time(read_text(ref / "results.csv")));
  EXPECT_EQ(without_wall_time(read_text(d / "points.csv")),
            without_wall_time(read_text(ref / "points.csv")));
}

// One test, so that the reference sweep is made once (ctest runs each test in its own process).
TEST(SweepRun, ResumeAfterSigkillAndPartsWithCollectGiveTheSingleMachineTable) {
  check_reference();
  if (::testing::Test::HasFatalFailure())
    return;
  check_resume_after_sigkill();
  check_parts_and_collect();
  if (!::testing::Test::HasFailure())
    fs::remove_all(work_dir());
}

TEST(SweepRun, AFailedRunIsReportedAndTheOthersGoOn) {
  const fs::path d = work_dir() / "failing";
  // dt = 5e-5 s is far beyond the Verlet limit: that run refuses to start; the other runs.
  const fs::path file = sweep_file("failing", "\"run.dt_s\" = [4e-7, 5e-5]", 1, 0.05);
  const Result r = granudrum({"sweep", file.string(), "-o", d.string(), "-j", "2", "--no-plots"});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("FAILED"), std::string::npos) << r.output;
  const std::string results = read_text(d / "results.csv");
  EXPECT_NE(results.find(",done,"), std::string::npos) << results;
  EXPECT_NE(results.find(",failed,"), std::string::npos) << results;
  EXPECT_NE(results.find("Verlet"), std::string::npos) << results; // the run's own message
  // A rerun skips the failed run and says so; --retry-failed runs it again.
  const Result again = granudrum({"sweep", file.string(), "-o", d.string(), "--no-plots"});
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_NE(again.output.find("--retry-failed"), std::string::npos) << again.output;
  EXPECT_NE(again.output.find("0 to do here"), std::string::npos) << again.output;
  const Result retry =
      granudrum({"sweep", file.string(), "-o", d.string(), "--retry-failed", "--no-plots"});
  EXPECT_EQ(retry.exit_code, 1);
  EXPECT_NE(retry.output.find("1 to do here"), std::string::npos) << retry.output;
}

TEST(SweepRun, FoldersOfOtherSweepsAndOtherFilesAreRefused) {
  // A sweep folder made in a moment: the fill fails at once (the bed cannot settle in 1 ms).
  const fs::path first = sweep_file(
      "first", "\"contact.friction\" = [0.3, 0.6]\n\"fill.max_time_s\" = [0.001]", 1, 0.1);
  const fs::path d = work_dir() / "first";
  const Result made = granudrum({"sweep", first.string(), "-o", d.string(), "--no-plots"});
  EXPECT_EQ(made.exit_code, 1) << made.output;
  EXPECT_NE(made.output.find("did not settle"), std::string::npos) << made.output;
  const fs::path other = sweep_file(
      "other", "\"contact.friction\" = [0.3, 0.7]\n\"fill.max_time_s\" = [0.001]", 1, 0.1);
  const Result r = granudrum({"sweep", other.string(), "-o", d.string(), "--no-plots"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("holds another sweep"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("'contact.friction' has values"), std::string::npos) << r.output;
  const fs::path foreign = work_dir() / "foreign";
  fs::create_directories(foreign);
  write_text(foreign / "notes.txt", "mine");
  const Result f = granudrum({"sweep", other.string(), "-o", foreign.string(), "--no-plots"});
  EXPECT_EQ(f.exit_code, 1);
  EXPECT_NE(f.output.find("is not a sweep folder"), std::string::npos) << f.output;
  const Result bad = granudrum({"sweep", other.string(), "-o", foreign.string(), "--part", "3/2"});
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.output.find("1 <= K <= N"), std::string::npos) << bad.output;
}

} // namespace
} // namespace granudrum
