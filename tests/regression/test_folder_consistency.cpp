// A run folder is one consistent unit (issue 21): --force replaces only a run folder that holds
// no input of the run, a resume refuses a folder whose bed, configuration or time series is not
// the one its checkpoint was written with (saying which file and how to recover), a second
// process in the same folder is refused, two identical runs write the same checkpoint bytes, and
// a run with --bed refuses configuration values the bed fixes. Short cut-down quick wet runs,
// each in a temporary folder of its own.
#include "granudrum/core/error.hpp"
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/io/run_folder.hpp"
#include "granudrum/sim/drum_run.hpp"

#include "support/bed_cache.hpp"
#include "support/files.hpp"
#include "support/quick_wet.hpp"
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

using testing::read_text;

Config quick(const std::vector<std::string>& extra = {}) {
  return testing::quick_wet_config({0.06, 0.02, 0.03}, extra);
}

const Bed& shared_bed() {
  static const Bed bed = testing::cached_bed(quick());
  return bed;
}

class FolderConsistency : public ::testing::Test {
protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    root_ = fs::temp_directory_path() /
            fmt::format("granudrum-folder-consistency-{}-{}", info->name(), ::getpid());
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(root_, ec);
  }
  RunOptions options(const fs::path& dir, double stop_at = 0.0) const {
    RunOptions o;
    o.outdir = dir;
    o.stop_at_rotations = stop_at;
    return o;
  }
  // A run stopped at N_r = 0.03, after the checkpoints at 0 and 0.02 and the snapshot at 0.03.
  fs::path stopped_run(const std::string& name, const Config& config) const {
    const fs::path dir = root_ / name;
    EXPECT_FALSE(run_drum(config, shared_bed(), options(dir, 0.03)).completed);
    return dir;
  }
  static void write_text(const fs::path& p, const std::string& text) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out << text;
  }
  // The message of resume_drum's Error ("" when it resumes).
  std::string resume_error(const fs::path& dir) const {
    try {
      resume_drum(options(dir));
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  }
  static bool contains(const std::string& s, const std::string& part) {
    return s.find(part) != std::string::npos;
  }

  fs::path root_;
};

TEST_F(FolderConsistency, ForceNeverDeletesTheFolderOfTheInputs) {
  // The probe of the issue: run quick.toml --bed bed.txt -o .. --force from t/in.
  const fs::path t = root_ / "t";
  fs::create_directories(t / "in");
  write_bed(t / "in" / "bed.txt", shared_bed());
  write_text(t / "in" / "quick.toml", to_toml(quick()));
  write_text(t / "keep", "p");
  RunOptions o = options(t / "in" / "..");
  o.force = true;
  o.inputs = {t / "in" / "quick.toml", t / "in" / "bed.txt"};
  EXPECT_THROW(run_drum(quick(), shared_bed(), o), Error);
  EXPECT_EQ(read_text(t / "keep"), "p");
  EXPECT_TRUE(fs::exists(t / "in" / "bed.txt"));
  // A folder of the user's own (no marker) is refused; a run folder is replaced.
  o.outdir = t;
  o.inputs = {};
  EXPECT_THROW(run_drum(quick(), shared_bed(), o), Error);
  EXPECT_EQ(read_text(t / "keep"), "p");
  o.outdir = root_ / "run";
  EXPECT_TRUE(run_drum(quick(), shared_bed(), o).completed);
  EXPECT_TRUE(fs::exists(o.outdir / run_marker_name));
  write_text(o.outdir / "stale.txt", "from before");
  EXPECT_TRUE(run_drum(quick(), shared_bed(), o).completed);
  EXPECT_FALSE(fs::exists(o.outdir / "stale.txt")); // --force did replace the run folder
}

TEST_F(FolderConsistency, ResumeRefusesTheCheckpointOfAnotherRun) {
  // A checkpoint of a longer run put into a shorter run's folder: without the check it "completes"
  // 0.12 rotations while its series stops at 0.03.
  const fs::path dir = stopped_run("short", quick());
  const fs::path other = stopped_run("long", quick({"run.rotations=0.12"}));
  fs::copy_file(other / "checkpoint.bin", dir / "checkpoint.bin",
                fs::copy_options::overwrite_existing);
  const std::string what = resume_error(dir);
  EXPECT_TRUE(contains(what, "config.toml") && contains(what, "run.rotations")) << what;
  EXPECT_TRUE(contains(what, "-o NEW")) << what; // how to recover
}

TEST_F(FolderConsistency, ResumeRefusesAnEditedConfiguration) {
  const fs::path dir = stopped_run("edited", quick());
  const std::string original = read_text(dir / "config.toml");
  std::string edited = original;
  const std::size_t at = edited.find("[granulation]\nenabled = true");
  ASSERT_NE(at, std::string::npos) << edited;
  edited.replace(at, 28, "[granulation]\nenabled = false");
  write_text(dir / "config.toml", edited);
  const std::string what = resume_error(dir);
  EXPECT_TRUE(contains(what, "granulation.enabled = false in config.toml")) << what;
  // Put back, the folder resumes; run.threads may change between segments.
  write_text(dir / "config.toml", original);
  std::string threads = original;
  const std::size_t t = threads.find("threads = 1");
  ASSERT_NE(t, std::string::npos);
  threads.replace(t, 11, "threads = 2");
  write_text(dir / "config.toml", threads);
  EXPECT_EQ(resume_error(dir), "");
}

TEST_F(FolderConsistency, ResumeRefusesAnotherBed) {
  const fs::path dir = stopped_run("bed", quick());
  Bed moved = shared_bed();
  moved.particles.velocity()[0].x += 1e-6;
  write_bed(dir / "bed.txt", moved);
  const std::string what = resume_error(dir);
  EXPECT_TRUE(contains(what, "bed.txt is not the bed")) << what;
}

TEST_F(FolderConsistency, ResumeRefusesATrimmedOrMissingSeries) {
  const fs::path dir = stopped_run("series", quick());
  const std::string series = read_text(dir / "timeseries.csv");
  // The stop wrote a checkpoint after the last row: cut the last three rows.
  std::string trimmed = series.substr(0, series.rfind('\n', series.size() - 2) + 1);
  trimmed = trimmed.substr(0, trimmed.rfind('\n', trimmed.size() - 2) + 1);
  trimmed = trimmed.substr(0, trimmed.rfind('\n', trimmed.size() - 2) + 1);
  write_text(dir / "timeseries.csv", trimmed);
  const std::string what = resume_error(dir);
  EXPECT_TRUE(contains(what, "timeseries.csv holds") && contains(what, "trimmed")) << what;
  fs::remove(dir / "timeseries.csv");
  EXPECT_TRUE(contains(resume_error(dir), "timeseries.csv is missing"));
  write_text(dir / "timeseries.csv", series);
  EXPECT_EQ(resume_error(dir), "");
}

TEST_F(FolderConsistency, ACheckpointTooShortForItsIdentityIsRefused) {
  const fs::path dir = stopped_run("forged", quick());
  for (const std::string& payload :
       std::vector<std::string>{"abc", std::string(20, '\xff'), std::string(10, '\0')}) {
    // Valid framing (magic, version 2, size, checksum) around a payload of a few bytes.
    std::string file = "GRANUDRUM-CHECKPOINT\n";
    const std::uint32_t version = 2;
    const std::uint64_t size = payload.size(), sum = fnv1a64(payload);
    file.append(reinterpret_cast<const char*>(&version), 4);
    file.append(reinterpret_cast<const char*>(&size), 8);
    file.append(reinterpret_cast<const char*>(&sum), 8);
    write_text(dir / "checkpoint.bin", file + payload);
    const std::string what = resume_error(dir);
    EXPECT_TRUE(contains(what, "checkpoint")) << what;
  }
}

TEST_F(FolderConsistency, OneProcessPerFolder) {
  const fs::path dir = stopped_run("locked", quick());
  {
    const RunFolderLock other(dir); // as another process would hold it
    EXPECT_TRUE(contains(resume_error(dir), "another granudrum process"));
    RunOptions o = options(dir);
    o.force = true;
    EXPECT_THROW(run_drum(quick(), shared_bed(), o), Error);
    EXPECT_TRUE(fs::exists(dir / "checkpoint.bin"));
  }
  EXPECT_EQ(resume_error(dir), "");
}

TEST_F(FolderConsistency, IdenticalRunsWriteIdenticalCheckpointsAndWallTimeAddsUp) {
  const fs::path a = root_ / "a";
  ASSERT_TRUE(run_drum(quick(), shared_bed(), options(a)).completed);
  const fs::path b = stopped_run("b", quick());
  const double first = read_json(b / "summary.json")["wall_time_s"].get<double>();
  ASSERT_EQ(resume_error(b), "");
  EXPECT_TRUE(read_text(a / "checkpoint.bin") == read_text(b / "checkpoint.bin"))
      << "the checkpoint bytes depend on more than the state";
  EXPECT_EQ(read_text(a / "timeseries.csv"), read_text(b / "timeseries.csv"));
  // The resumed run's wall time holds the first segment's (up to its last checkpoint) too.
  EXPECT_GE(read_json(b / "summary.json")["wall_time_s"].get<double>(), 0.5 * first);
}

TEST_F(FolderConsistency, AStopRequestWithinAChunkStopsThereAndResumesBitIdentically) {
  // Chunks of 6000 steps (a sample each, about a second here): the stop comes within the second
  // chunk, set by another thread as a signal handler would, not at a chunk's end.
  const Config config = quick({"run.sample_every_steps=6000", "run.rotations=0.12"});
  const fs::path a = root_ / "whole";
  ASSERT_TRUE(run_drum(config, shared_bed(), options(a)).completed);
  const fs::path b = root_ / "stopped";
  std::atomic<bool> stop{false}, stepping{false};
  RunOptions o = options(b);
  o.stop_requested = &stop;
  o.progress = [&](const Progress&) { stepping = true; }; // at the end of a chunk
  std::thread signaller([&] {
    while (!stepping)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    stop = true;
  });
  const RunResult first = run_drum(config, shared_bed(), o);
  stepping = true;
  signaller.join();
  ASSERT_FALSE(first.completed);
  EXPECT_NE(first.steps % 6000, 0u) << "the stop waited for the end of the chunk";
  ASSERT_EQ(resume_error(b), "");
  EXPECT_EQ(read_text(a / "timeseries.csv"), read_text(b / "timeseries.csv"));
  EXPECT_TRUE(read_text(a / "checkpoint.bin") == read_text(b / "checkpoint.bin"));
}

TEST_F(FolderConsistency, TheBedsValuesAreNotOverriddenInSilence) {
  RunOptions o = options(root_ / "count");
  o.bed_name = "quick-bed.txt";
  try {
    run_drum(quick({"particles.count=500", "particles.density_kg_m3=2500"}), shared_bed(), o);
    FAIL() << "a configuration that the bed contradicts was run";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_TRUE(contains(what, "quick-bed.txt")) << what;
    EXPECT_TRUE(contains(what, "particles.count = 500 (the bed has 400)")) << what;
    EXPECT_TRUE(contains(what, "particles.density_kg_m3")) << what;
  }
  EXPECT_FALSE(fs::exists(root_ / "count")) << "refused after writing the folder";
}

TEST_F(FolderConsistency, AnImpossibleStepCountIsRefused) {
  try {
    run_drum(quick({"run.rotations=1e14"}), shared_bed(), options(root_ / "long"));
    FAIL() << "1e14 rotations were accepted";
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), "run.rotations = 100000000000000")) << e.what();
  }
}

} // namespace
} // namespace granudrum
