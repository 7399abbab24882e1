// The hostile-input tier (label hostile): the probes of issue 21 replayed against the granudrum
// program as a hostile user ran them — --force aimed at the folder of the inputs, a FIFO as the
// bed, signals during a fill and a run, resource limits, a folder that does not belong together,
// bad command lines — each checking the exit status, the message and that nothing of the user's
// was lost. Everything happens in a temporary folder of the test's own, with a 200-particle drum.
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/sim/drum_run.hpp"

#include "support/bed_cache.hpp"
#include "support/files.hpp"
#include <fmt/format.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <sys/stat.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

using testing::read_text;

const fs::path program = fs::path(GRANUDRUM_BINARY_DIR) / "apps" / "granudrum";

Config tiny(const std::vector<std::string>& extra = {}) {
  std::vector<std::string> o = {"particles.count=200", "run.rotations=0.05",
                                "run.threads=1",       "output.picture=false",
                                "output.vtk=false",    "run.snapshot_every_rotations=0.05"};
  o.insert(o.end(), extra.begin(), extra.end());
  const fs::path example = fs::path(GRANUDRUM_SOURCE_DIR) / "examples" / "quick-drum.toml";
  return parse_config(read_text(example), example.string(), o);
}

struct Outcome {
  int status = -1;    ///< exit status (-1: killed by a signal)
  std::string err;    ///< what it printed on stderr
  std::string out;    ///< what it printed on stdout
  double seconds = 0; ///< from the signal (or the start) to the end
};

class CliProbes : public ::testing::Test {
protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    root_ = fs::temp_directory_path() /
            fmt::format("granudrum-hostile-{}-{}", info->name(), ::getpid());
    fs::remove_all(root_);
    fs::create_directories(root_ / "logs");
    fs::create_directories(root_ / "work");
    write_text(root_ / "work" / "tiny.toml", to_toml(tiny()));
    write_bed(root_ / "work" / "bed.txt", testing::cached_bed(tiny()));
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(root_, ec);
  }
  static void write_text(const fs::path& p, const std::string& text) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out << text;
  }
  static bool contains(const std::string& s, const std::string& part) {
    return s.find(part) != std::string::npos;
  }

  struct Started {
    pid_t pid = -1;
    fs::path err, out;
    std::chrono::steady_clock::time_point at;
  };
  // Starts granudrum ARGS in `cwd` (default: work/), its stderr into a file of logs/.
  Started start(const std::vector<std::string>& args, std::optional<fs::path> cwd = {}) {
    Started s;
    s.err = root_ / "logs" / fmt::format("{}.err", ++calls_);
    s.out = root_ / "logs" / fmt::format("{}.out", calls_);
    const fs::path dir = cwd ? *cwd : root_ / "work";
    s.at = std::chrono::steady_clock::now();
    s.pid = ::fork();
    if (s.pid == 0) {
      if (::chdir(dir.c_str()) != 0)
        ::_exit(120);
      const int fd = ::open(s.err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int out = ::open(s.out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, STDERR_FILENO);
      ::dup2(out, STDOUT_FILENO);
      std::vector<char*> argv;
      std::string exe = program.string();
      argv.push_back(exe.data());
      std::vector<std::string> copy = args;
      for (auto& a : copy)
        argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(exe.c_str(), argv.data());
      ::_exit(121);
    }
    return s;
  }
  // Waits for it; with `signal`, sends it after `delay_s` first (seconds then count from it).
  static Outcome finish(Started s, int signal = 0, double delay_s = 0.0) {
    if (signal != 0) {
      std::this_thread::sleep_for(std::chrono::duration<double>(delay_s));
      s.at = std::chrono::steady_clock::now();
      ::kill(s.pid, signal);
    }
    int status = 0;
    ::waitpid(s.pid, &status, 0);
    Outcome o;
    o.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    o.err = read_text(s.err);
    o.out = read_text(s.out);
    o.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - s.at).count();
    return o;
  }
  Outcome granudrum(const std::vector<std::string>& args, std::optional<fs::path> cwd = {},
                    int signal = 0, double delay_s = 0.0) {
    return finish(start(args, cwd), signal, delay_s);
  }

  fs::path work() const { return root_ / "work"; }

  fs::path root_;
  int calls_ = 0;
};

TEST_F(CliProbes, ForceNeverDeletesTheFoldersOfTheInputsOrOfTheUser) {
  const fs::path t = root_ / "t";
  fs::create_directories(t / "in");
  fs::copy_file(work() / "tiny.toml", t / "in" / "tiny.toml");
  fs::copy_file(work() / "bed.txt", t / "in" / "bed.txt");
  write_text(t / "keep", "p");
  for (const std::string& o : std::vector<std::string>{"..", ".", (t / "in").string()}) {
    const Outcome r =
        granudrum({"run", "tiny.toml", "--bed", "bed.txt", "-o", o, "--force", "-q"}, t / "in");
    EXPECT_EQ(r.status, 1) << o << ": " << r.err;
    EXPECT_TRUE(contains(r.err, "will not delete")) << r.err;
  }
  EXPECT_EQ(read_text(t / "keep"), "p");
  EXPECT_TRUE(fs::exists(t / "in" / "bed.txt") && fs::exists(t / "in" / "tiny.toml"));
  // A folder of the user's own, and a plain file, are not run folders.
  fs::create_directories(work() / "mine");
  write_text(work() / "mine" / "notes", "n");
  write_text(work() / "plain", "f");
  for (const std::string o : {"mine", "plain"}) {
    const Outcome r = granudrum({"run", "tiny.toml", "--bed", "bed.txt", "-o", o, "--force", "-q"});
    EXPECT_EQ(r.status, 1) << r.err;
  }
  EXPECT_EQ(read_text(work() / "mine" / "notes"), "n");
  EXPECT_EQ(read_text(work() / "plain"), "f");
  // A run folder is replaced.
  EXPECT_EQ(granudrum({"run", "tiny.toml", "--bed", "bed.txt", "-o", "out", "-q"}).status, 0);
  EXPECT_EQ(granudrum({"run", "tiny.toml", "--bed", "bed.txt", "-o", "out", "--force"}).status, 0);
}

TEST_F(CliProbes, AFillNeverReplacesAFifoAndChecksItsFolderFirst) {
  const fs::path fifo = work() / "pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  Outcome r = granudrum({"fill", "tiny.toml", "-o", "pipe", "--force"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "FIFO")) << r.err;
  EXPECT_TRUE(fs::is_fifo(fifo));
  r = granudrum({"fill", "tiny.toml", "-o", "missing/bed.txt"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "does not exist")) << r.err;
  EXPECT_LT(r.seconds, 1.0) << "the folder was checked after the fill";
  write_text(work() / "notes.txt", "mine");
  r = granudrum({"fill", "tiny.toml", "-o", "notes.txt", "--force"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_EQ(read_text(work() / "notes.txt"), "mine");
}

TEST_F(CliProbes, EveryStopRequestEndsAFillWithinASecond) {
  write_text(work() / "big.toml", to_toml(tiny({"particles.count=3000"})));
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
    const Outcome r = granudrum({"fill", "big.toml", "-o", "big-bed.txt"}, {}, sig, 0.7);
    EXPECT_EQ(r.status, 3) << "signal " << sig << ": " << r.err;
    EXPECT_TRUE(contains(r.err, "stopped on request")) << r.err;
    EXPECT_LT(r.seconds, 1.0) << "signal " << sig;
    EXPECT_FALSE(fs::exists(work() / "big-bed.txt"));
  }
}

TEST_F(CliProbes, SighupStopsARunWithACheckpointThatResumes) {
  write_text(work() / "long.toml", to_toml(tiny({"run.rotations=2"})));
  const Outcome r =
      granudrum({"run", "long.toml", "--bed", "bed.txt", "-o", "hup", "-q"}, {}, SIGHUP, 1.0);
  EXPECT_EQ(r.status, 3) << r.err;
  EXPECT_LT(r.seconds, 1.0);
  EXPECT_TRUE(fs::exists(work() / "hup" / "checkpoint.bin"));
  // A resume with -o or --force is refused rather than half obeyed.
  EXPECT_EQ(granudrum({"run", "--resume", "hup", "-o", "elsewhere"}).status, 1);
  EXPECT_EQ(granudrum({"run", "--resume", "hup", "--force"}).status, 1);
  EXPECT_FALSE(fs::exists(work() / "elsewhere"));
  // Two resumes of the same folder at once: the second is refused, the first goes on.
  const Started first = start({"run", "--resume", "hup", "-q"});
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const Outcome second = granudrum({"run", "--resume", "hup", "-q"});
  EXPECT_EQ(second.status, 1) << second.err;
  EXPECT_TRUE(contains(second.err, "another granudrum process")) << second.err;
  const Outcome one = finish(first, SIGTERM, 0.0);
  EXPECT_EQ(one.status, 3) << one.err;
}

TEST_F(CliProbes, ResourceLimitsAreToldBeforeTheyBite) {
  Outcome r =
      granudrum({"fill", "tiny.toml", "-o", "huge.txt", "--set", "particles.count=1000000000"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "GiB")) << r.err;
  EXPECT_LT(r.seconds, 5.0);
  r = granudrum(
      {"run", "tiny.toml", "--bed", "bed.txt", "-o", "forever", "--set", "run.rotations=1e14"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "run.rotations")) << r.err;
}

TEST_F(CliProbes, AFolderThatDoesNotBelongTogetherIsRefused) {
  ASSERT_EQ(granudrum({"run", "tiny.toml", "--bed", "bed.txt", "-o", "a", "-q",
                       "--stop-at-rotations", "0.02"})
                .status,
            3);
  write_text(work() / "longer.toml", to_toml(tiny({"run.rotations=0.1"})));
  ASSERT_EQ(granudrum({"run", "longer.toml", "--bed", "bed.txt", "-o", "b", "-q"}).status, 0);
  fs::copy_file(work() / "b" / "checkpoint.bin", work() / "a" / "checkpoint.bin",
                fs::copy_options::overwrite_existing);
  const Outcome r = granudrum({"run", "--resume", "a"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "run.rotations")) << r.err;
}

TEST_F(CliProbes, AnImpossibleBedIsRefusedByName) {
  Bed bed = testing::cached_bed(tiny());
  bed.particles.position()[3] = {1.0, 0.0, 0.0}; // a metre from the axis
  write_bed(work() / "outside.txt", bed);
  const Outcome r = granudrum({"run", "tiny.toml", "--bed", "outside.txt", "-o", "o"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "outside.txt") && contains(r.err, "outside the drum")) << r.err;
  EXPECT_FALSE(contains(r.err, "dt")) << r.err;
}

TEST_F(CliProbes, CommandLineErrorsExitWithStatusOne) {
  Outcome r = granudrum({"frobnicate"});
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(contains(r.err, "'frobnicate' is not a command")) << r.err;
  EXPECT_EQ(granudrum({"run", "--bogus"}).status, 1);
  EXPECT_EQ(granudrum({"fill"}).status, 1);
  r = granudrum({"sweep", "tiny.toml", "-j", "0"});
  EXPECT_EQ(r.status, 1);
  EXPECT_LT(r.err.size(), 300u) << r.err;
  EXPECT_EQ(granudrum({"--version"}).status, 0);
  // -q after the command.
  r = granudrum({"fill", "tiny.toml", "-o", "q.txt", "-q"});
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
}

TEST_F(CliProbes, SweepFoldersAndOverridesThatCannotWorkAreRefused) {
  const std::string sweep =
      (fs::path(GRANUDRUM_SOURCE_DIR) / "examples/sweeps/friction.toml").string();
  write_text(work() / "plain", "f");
  Outcome r = granudrum({"sweep", sweep, "-o", "plain"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "is a file")) << r.err;
  EXPECT_EQ(read_text(work() / "plain"), "f");
  for (const std::string set : {"contact.friction=0.3", "run.seed=5"}) {
    r = granudrum({"sweep", sweep, "--list", "--set", set});
    EXPECT_EQ(r.status, 1) << set << ": " << r.err;
    EXPECT_TRUE(contains(r.err, "--set '" + set + "'")) << r.err;
  }
  EXPECT_EQ(granudrum({"sweep", sweep, "--list", "--set", "run.rotations=2"}).status, 0);
}

TEST_F(CliProbes, ReaderMessagesNameTheRealProblem) {
  // A CRLF bed.
  std::string bed = read_text(work() / "bed.txt");
  std::string crlf;
  for (char c : bed)
    crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  write_text(work() / "crlf.txt", crlf);
  Outcome r = granudrum({"run", "tiny.toml", "--bed", "crlf.txt", "-o", "o"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "Windows line ends")) << r.err;
  // inf is not "> 0".
  r = granudrum({"fill", "tiny.toml", "-o", "b.txt", "--set", "contact.k_n_N_m=inf"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "finite")) << r.err;
  // Invalid UTF-8 is named as bytes, not as a code point.
  write_text(work() / "latin1.toml",
             read_text(work() / "tiny.toml") + "# \n[drum]\nx = \"\xb5m\"\n");
  r = granudrum({"fill", "latin1.toml", "-o", "b.txt"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "not valid UTF-8") && contains(r.err, "0xB5")) << r.err;
  // 200000 unknown sections: a bounded message.
  std::string many = read_text(work() / "tiny.toml");
  for (int k = 0; k < 200000; ++k)
    many += fmt::format("[junk{}]\n", k);
  write_text(work() / "many.toml", many);
  r = granudrum({"fill", "many.toml", "-o", "b.txt"});
  EXPECT_EQ(r.status, 1);
  EXPECT_LT(std::count(r.err.begin(), r.err.end(), '\n'), 30) << r.err.substr(0, 2000);
  EXPECT_TRUE(contains(r.err, "more")) << r.err.substr(0, 2000);
}

TEST_F(CliProbes, FitOfADryRunSaysOnlyThatThereIsNothingToFit) {
  ASSERT_EQ(granudrum({"run", "tiny.toml", "--bed", "bed.txt", "-o", "dry", "-q"}).status, 0);
  const Outcome r = granudrum({"fit", "dry"});
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "nothing to fit")) << r.out;
  EXPECT_FALSE(contains(r.out, "disappears")) << r.out;
}

} // namespace
} // namespace granudrum
