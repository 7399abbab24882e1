// Output that fails during a run (issue #8, reliability): a full disk stops the run with an
// error naming the file, the cause and what to do; the last good checkpoint and every whole row
// already written are kept, and the run resumes bit-identically once space is free.
#include "granudrum/core/error.hpp"
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/drum_run.hpp"

#include "support/bed_cache.hpp"
#include "support/files.hpp"
#include <fmt/format.h>

#include <gtest/gtest.h>

#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <sched.h>
#include <sstream>
#include <string>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

using testing::read_text;

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// The quick wet example, small and short: several samples, three periodic checkpoints and two
// periodic snapshots in a few seconds of a Release build.
const std::vector<std::string> quick_overrides = {"particles.count=200",
                                                  "granulation.n_granule=20",
                                                  "granulation.n_wet=50",
                                                  "run.rotations=0.08",
                                                  "run.checkpoint_every_rotations=0.02",
                                                  "run.snapshot_every_rotations=0.03",
                                                  "output.picture=false",
                                                  "output.vtk=false",
                                                  "run.threads=1"};

Config quick_config() {
  return parse_config(read_text(fs::path(GRANUDRUM_SOURCE_DIR) / "examples/quick-wet.toml"),
                      "quick-wet.toml", quick_overrides);
}

const Bed& shared_bed() {
  static const Bed bed = testing::cached_bed(quick_config());
  return bed;
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() /
                     ("granudrum-output-failures-" + name + "-" + std::to_string(getpid()));
  fs::remove_all(d);
  return d;
}

RunOptions options_for(const fs::path& dir) {
  RunOptions o;
  o.outdir = dir;
  return o;
}

// The uninterrupted run that a stopped and resumed one must reproduce byte for byte.
fs::path reference_run() {
  const fs::path dir = fresh_dir("reference");
  const RunResult r = run_drum(quick_config(), shared_bed(), options_for(dir));
  EXPECT_TRUE(r.completed);
  return dir;
}

// Left behind by a failed atomic write, these would be ".<name>.tmp-<pid>".
std::vector<std::string> temporaries(const fs::path& dir) {
  std::vector<std::string> found;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (contains(e.path().filename().string(), ".tmp"))
      found.push_back(e.path().string());
  }
  return found;
}

// What every stopped run must have kept: a checkpoint that reads, a time series of whole rows
// that is the start of the uninterrupted one, and snapshots equal to the uninterrupted ones.
void expect_nothing_lost(const fs::path& stopped, const fs::path& reference) {
  EXPECT_NO_THROW(read_checkpoint_payload(stopped / "checkpoint.bin"));
  const std::string series = read_text(stopped / "timeseries.csv");
  const std::string full = read_text(reference / "timeseries.csv");
  ASSERT_FALSE(series.empty());
  EXPECT_EQ(series.back(), '\n') << "a torn last row";
  EXPECT_TRUE(full.starts_with(series)) << "the rows written before the failure changed";
  EXPECT_NO_THROW(read_csv_numeric(stopped / "timeseries.csv"));
  for (const auto& e : fs::directory_iterator(stopped / "snapshots")) {
    EXPECT_EQ(read_text(e.path()), read_text(reference / "snapshots" / e.path().filename()))
        << e.path();
  }
  EXPECT_EQ(temporaries(stopped), std::vector<std::string>{});
}

// Resumes the stopped run and compares every result with the uninterrupted run.
void expect_resume_reproduces(const fs::path& stopped, const fs::path& reference) {
  const RunResult r = resume_drum(options_for(stopped));
  EXPECT_TRUE(r.completed);
  for (const char* file : {"timeseries.csv", "fit.json", "velocity_profile.csv"}) {
    EXPECT_EQ(read_text(stopped / file), read_text(reference / file)) << file;
  }
  std::size_t frames = 0;
  for (const auto& e : fs::directory_iterator(reference / "snapshots")) {
    EXPECT_EQ(read_text(stopped / "snapshots" / e.path().filename()), read_text(e.path()))
        << e.path().filename();
    ++frames;
  }
  EXPECT_GE(frames, 3u);
}

// The message of a run stopped by a full disk: the file, the system's reason, the checkpoint
// kept and the command that continues.
void expect_full_disk_message(const std::string& what, const fs::path& dir) {
  EXPECT_TRUE(contains(what, "cannot write '" + dir.string())) << what;
  EXPECT_TRUE(contains(what, std::strerror(ENOSPC))) << what; // "No space left on device"
  EXPECT_TRUE(contains(what, (dir / "checkpoint.bin").string())) << what;
  EXPECT_TRUE(contains(what, "free space")) << what;
  EXPECT_TRUE(contains(what, "granudrum run --resume " + dir.string())) << what;
}

// Needs no privilege: /dev/full answers every write with ENOSPC. The atomic writer writes
// snapshots/frame_000001.csv through the temporary name ".frame_000001.csv.tmp-<pid>" (its
// documented naming); a link of that name to /dev/full makes exactly that write meet a full disk,
// after the periodic checkpoint at N_r = 0.02 and before the one at 0.04.
TEST(OutputFailure, SnapshotOnAFullDeviceStopsTheRunAndItResumes) {
  if (!fs::exists("/dev/full"))
    GTEST_SKIP() << "no /dev/full on this system";
  const fs::path reference = reference_run();
  const fs::path dir = fresh_dir("devfull");
  const fs::path trap = dir / "snapshots" / fmt::format(".frame_000001.csv.tmp-{}", getpid());
  RunOptions o = options_for(dir);
  bool planted = false;
  o.log = [&](const std::string&) { // the first line comes once OUTDIR exists
    if (!planted)
      fs::create_symlink("/dev/full", trap);
    planted = true;
  };
  try {
    run_drum(quick_config(), shared_bed(), o);
    FAIL() << "the run went on past a snapshot it could not write";
  } catch (const OutputError& e) {
    const std::string what = e.what();
    expect_full_disk_message(what, dir);
    EXPECT_TRUE(contains(what, (dir / "snapshots" / "frame_000001.csv").string())) << what;
    EXPECT_EQ(e.error_code(), ENOSPC);
  }
  EXPECT_FALSE(fs::is_symlink(trap)) << "the failed write leaves its temporary name behind";
  EXPECT_TRUE(fs::exists("/dev/full")); // the link was removed, never its target
  expect_nothing_lost(dir, reference);
  EXPECT_FALSE(fs::exists(dir / "snapshots" / "frame_000001.csv"));
  expect_resume_reproduces(dir, reference);
  fs::remove_all(dir);
  fs::remove_all(reference);
}

// A real full disk: a small tmpfs, mounted in a private mount namespace of this test process so
// that it is invisible to the rest of the machine and vanishes with the process. That takes root
// (as in CI) or an unprivileged user namespace; elsewhere the tests that need it skip, saying so.
std::string enter_private_mount_namespace() {
  static const std::string why_not = [] {
    if (unshare(CLONE_NEWNS) != 0) {
      const int first = errno;
      // Without root: a user namespace of our own grants the mount, if the kernel allows it
      // (the process must still be single-threaded here).
      const uid_t uid = getuid();
      const gid_t gid = getgid();
      if (unshare(CLONE_NEWUSER | CLONE_NEWNS) != 0) {
        return fmt::format("cannot enter a private mount namespace ({}; as a user: {})",
                           std::strerror(first), std::strerror(errno));
      }
      std::ofstream("/proc/self/setgroups") << "deny";
      std::ofstream("/proc/self/uid_map") << fmt::format("0 {} 1", uid);
      std::ofstream("/proc/self/gid_map") << fmt::format("0 {} 1", gid);
    }
    // Private propagation: the mounts below never reach the machine's own mount table.
    if (mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0) {
      return fmt::format("cannot make the mount namespace private ({})", std::strerror(errno));
    }
    return std::string();
  }();
  return why_not;
}

class SmallDisk {
public:
  explicit SmallDisk(fs::path dir) : dir_(std::move(dir)) {
    why_not_ = enter_private_mount_namespace();
    if (!why_not_.empty())
      return;
    fs::create_directories(dir_);
    if (mount("tmpfs", dir_.c_str(), "tmpfs", 0, "size=16m,mode=0755") != 0) {
      why_not_ =
          fmt::format("cannot mount a tmpfs on '{}' ({})", dir_.string(), std::strerror(errno));
      return;
    }
    mounted_ = true;
  }
  ~SmallDisk() {
    if (mounted_)
      umount2(dir_.c_str(), MNT_DETACH);
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }
  SmallDisk(const SmallDisk&) = delete;
  SmallDisk& operator=(const SmallDisk&) = delete;

  const std::string& why_not() const { return why_not_; }
  const fs::path& dir() const { return dir_; }

  // Writes a filler file until the disk refuses (ENOSPC): no page is left for any file.
  void fill() {
    const fs::path filler = dir_ / "filler";
    const int fd = ::open(filler.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    ASSERT_GE(fd, 0) << std::strerror(errno);
    const std::string block(64 * 1024, 'x');
    int err = 0;
    while (err == 0) {
      const ssize_t n = ::write(fd, block.data(), block.size());
      if (n < 0)
        err = errno;
    }
    ::close(fd);
    ASSERT_EQ(err, ENOSPC) << std::strerror(err);
  }
  void free_space() { fs::remove(dir_ / "filler"); }

private:
  fs::path dir_;
  std::string why_not_;
  bool mounted_ = false;
};

// The disk fills at a moment set by the wall clock (the first progress report after the first
// periodic checkpoint); wherever the run then is, its next write that needs space fails, at the
// latest the last snapshot or velocity_profile.csv, and the assertions hold for any such point.
TEST(OutputFailure, FullDiskStopsTheRunKeepsItsDataAndItResumes) {
  SmallDisk disk(fresh_dir("disk"));
  if (!disk.why_not().empty())
    GTEST_SKIP() << disk.why_not() << "; needs root";
  const fs::path reference = reference_run();
  const fs::path dir = disk.dir() / "out";
  bool filled = false;
  RunOptions o = options_for(dir);
  o.progress = [&](const Progress& p) {
    if (p.stage == "run" && p.done >= 0.03 && !filled) {
      disk.fill();
      filled = true;
    }
  };
  try {
    run_drum(quick_config(), shared_bed(), o);
    FAIL() << "the run finished on a full disk";
  } catch (const OutputError& e) {
    expect_full_disk_message(e.what(), dir);
    EXPECT_EQ(e.error_code(), ENOSPC);
  }
  ASSERT_TRUE(filled);
  expect_nothing_lost(dir, reference);
  disk.free_space();
  expect_resume_reproduces(dir, reference);
  fs::remove_all(reference);
}

// The program itself on a disk that is full before it starts: exit status 1 and a message that
// names the file and the reason and, with no checkpoint yet, says to start again.
TEST(OutputFailure, ProgramOnAFullDiskExitsWithAClearMessage) {
  SmallDisk disk(fresh_dir("start"));
  if (!disk.why_not().empty())
    GTEST_SKIP() << disk.why_not() << "; needs root";
  const fs::path bed = fresh_dir("start-bed");
  write_bed(bed, shared_bed());
  disk.fill();
  const fs::path dir = disk.dir() / "out";
  const fs::path err_file = fresh_dir("start-stderr");
  const std::string exe = std::string(GRANUDRUM_BINARY_DIR) + "/apps/granudrum";
  const std::string config = std::string(GRANUDRUM_SOURCE_DIR) + "/examples/quick-wet.toml";
  std::vector<std::string> args = {exe,     "-q",         "run", config,
                                   "--bed", bed.string(), "-o",  dir.string()};
  for (const std::string& s : quick_overrides) {
    args.push_back("--set");
    args.push_back(s);
  }
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int fd = ::open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd < 0 || dup2(fd, 2) < 0)
      _exit(126);
    std::vector<char*> argv;
    for (std::string& a : args)
      argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(exe.c_str(), argv.data());
    _exit(127);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1); // a user-side error, not a crash (2) or a stop (3)
  const std::string what = read_text(err_file);
  EXPECT_TRUE(contains(what, std::strerror(ENOSPC))) << what;
  EXPECT_TRUE(contains(what, dir.string())) << what;
  EXPECT_TRUE(contains(what, "nothing to resume")) << what;
  EXPECT_TRUE(contains(what, "start the run again")) << what;
  fs::remove(bed);
  fs::remove(err_file);
}

} // namespace
} // namespace granudrum
