// Unit tests of the checks that keep a user's files and runs safe (docs/outputs.md, "Safety"):
// the --force guard of run folders (marker, current folder, inputs, plain files), the
// regular-file rule of every writer (a FIFO stays a FIFO), the checks of a fill's bed path, the
// folder lock, inputs read only from regular files, the run count of a sweep, the bed geometry
// that can be simulated, the memory estimate and the fill's stop.
// Every file and FIFO is made in a temporary folder of the test's own.
#include "granudrum/core/error.hpp"
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/io/run_folder.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sim/drum_setup.hpp"
#include "granudrum/sweep/sweep_spec.hpp"

#include "support/files.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <string>
#include <sys/stat.h>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

class InputChecks : public ::testing::Test {
protected:
  void SetUp() override {
    dir_ = testing::own_test_folder("granudrum-input-checks");
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    cwd_ = fs::current_path();
  }
  void TearDown() override {
    fs::current_path(cwd_);
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  static void write_text(const fs::path& p, const std::string& text) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out << text;
  }
  // The message of the Error that f throws ("" when it throws none).
  template <class F>
  static std::string error_of(F&& f) {
    try {
      f();
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  }
  static bool contains(const std::string& s, const std::string& part) {
    return s.find(part) != std::string::npos;
  }

  fs::path dir_, cwd_;
};

TEST_F(InputChecks, ForceRefusesAFolderThatHoldsAnInputOfTheRun) {
  const fs::path t = dir_ / "t";
  fs::create_directories(t / "in");
  write_text(t / "in" / "bed.txt", "bed");
  write_text(t / "keep", "p");
  const std::vector<fs::path> inputs = {t / "in" / "quick.toml", t / "in" / "bed.txt"};
  const std::string what = error_of([&] { check_output_folder(t, true, inputs); });
  EXPECT_TRUE(contains(what, "an input of this run")) << what;
  // Also through "..": the lexical path is not what counts.
  const std::string up = error_of([&] { check_output_folder(t / "in" / "..", true, inputs); });
  EXPECT_TRUE(contains(up, "an input of this run")) << up;
  EXPECT_TRUE(fs::exists(t / "keep"));
}

TEST_F(InputChecks, ForceRefusesTheCurrentFolderAndTheFoldersAboveIt) {
  const fs::path t = dir_ / "t";
  fs::create_directories(t / "in");
  write_run_marker(t); // even a run folder
  write_run_marker(t / "in");
  fs::current_path(t / "in");
  for (const fs::path& o : {fs::path("."), fs::path(".."), fs::current_path()}) {
    const std::string what = error_of([&] { check_output_folder(o, true, {}); });
    EXPECT_TRUE(contains(what, "the current folder")) << o << ": " << what;
  }
}

TEST_F(InputChecks, ForceRefusesAFolderWithoutTheMarkerAndAFile) {
  fs::create_directories(dir_ / "other");
  write_text(dir_ / "other" / "notes.txt", "mine");
  const std::string what = error_of([&] { check_output_folder(dir_ / "other", true, {}); });
  EXPECT_TRUE(contains(what, std::string(run_marker_name))) << what;
  EXPECT_TRUE(contains(what, "delete")) << what; // says how to proceed
  write_text(dir_ / "plain", "a file");
  const std::string file = error_of([&] { check_output_folder(dir_ / "plain", true, {}); });
  EXPECT_TRUE(contains(file, "is not a folder")) << file;
  // Without --force any existing path is refused; a marked folder or an empty one is accepted.
  EXPECT_TRUE(contains(error_of([&] { check_output_folder(dir_ / "other", false, {}); }),
                       "already exists"));
  fs::create_directories(dir_ / "empty");
  EXPECT_EQ(error_of([&] { check_output_folder(dir_ / "empty", true, {}); }), "");
  write_run_marker(dir_ / "other");
  EXPECT_EQ(error_of([&] { check_output_folder(dir_ / "other", true, {}); }), "");
  EXPECT_TRUE(fs::exists(dir_ / "other" / "notes.txt")); // a check deletes nothing
}

TEST_F(InputChecks, AFolderLockIsExclusiveAndForceRefusesALockedFolder) {
  fs::create_directories(dir_ / "run");
  std::optional<RunFolderLock> first(std::in_place, dir_ / "run");
  EXPECT_TRUE(fs::exists(dir_ / "run" / run_marker_name));
  const std::string what = error_of([&] { RunFolderLock second(dir_ / "run"); });
  EXPECT_TRUE(contains(what, "another granudrum process")) << what;
  EXPECT_TRUE(contains(error_of([&] { check_output_folder(dir_ / "run", true, {}); }),
                       "another granudrum process"));
  first.reset();
  EXPECT_EQ(error_of([&] { RunFolderLock again(dir_ / "run"); }), "");
}

TEST_F(InputChecks, WritersNeverReplaceAFifoOrAFolder) {
  const fs::path fifo = dir_ / "pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::string what = error_of([&] { write_file_atomic(fifo, "data"); });
  EXPECT_TRUE(contains(what, "FIFO")) << what;
  EXPECT_TRUE(fs::is_fifo(fifo)) << "the FIFO was replaced by a file";
  Bed bed;
  EXPECT_NE(error_of([&] { write_bed(fifo, bed); }), "");
  EXPECT_TRUE(fs::is_fifo(fifo));
  fs::create_directories(dir_ / "folder");
  EXPECT_TRUE(contains(error_of([&] { write_file_atomic(dir_ / "folder", "x"); }), "a folder"));
  EXPECT_TRUE(fs::is_directory(dir_ / "folder"));
  // A link to a FIFO is refused as the FIFO itself.
  fs::create_symlink(fifo, dir_ / "link");
  EXPECT_NE(error_of([&] { write_file_atomic(dir_ / "link", "x"); }), "");
  EXPECT_TRUE(fs::is_symlink(dir_ / "link"));
}

TEST_F(InputChecks, AFillChecksItsBedPathBeforeItStarts) {
  const fs::path fifo = dir_ / "pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_TRUE(contains(error_of([&] { check_bed_output(fifo, true); }), "FIFO"));
  EXPECT_TRUE(fs::is_fifo(fifo));
  EXPECT_TRUE(contains(error_of([&] { check_bed_output(dir_ / "missing" / "bed.txt", false); }),
                       "does not exist"));
  write_text(dir_ / "notes.txt", "my notes");
  EXPECT_TRUE(
      contains(error_of([&] { check_bed_output(dir_ / "notes.txt", false); }), "already exists"));
  EXPECT_TRUE(contains(error_of([&] { check_bed_output(dir_ / "notes.txt", true); }), "not one"));
  write_text(dir_ / "old.txt", "granudrum-bed 1\n...");
  EXPECT_EQ(error_of([&] { check_bed_output(dir_ / "old.txt", true); }), "");
  EXPECT_EQ(error_of([&] { check_bed_output(dir_ / "new.txt", false); }), "");
}

TEST_F(InputChecks, InputsAreReadOnlyFromRegularFiles) {
  // A FIFO as the configuration, bed or checkpoint would block the open (or /dev/zero never end).
  const fs::path fifo = dir_ / "pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_TRUE(contains(error_of([&] { load_config(fifo, {}); }), "FIFO"));
  EXPECT_TRUE(contains(error_of([&] { read_bed(fifo); }), "FIFO"));
  EXPECT_TRUE(contains(error_of([&] { read_checkpoint_payload(fifo); }), "FIFO"));
  EXPECT_TRUE(contains(error_of([&] { sweep::load_sweep(fifo, {}); }), "FIFO"));
  EXPECT_TRUE(contains(error_of([&] { load_config(dir_, {}); }), "a folder"));
}

TEST_F(InputChecks, ASweepOfMoreThanAMillionRunsIsRefused) {
  const std::string text = "beds = 100000\n[grid]\n\"contact.friction\" = {from = 0.1, to = "
                           "0.5, count = 20}\n";
  const sweep::SweepSpec spec = sweep::parse_sweep(text, "big.toml", dir_, {});
  EXPECT_TRUE(contains(error_of([&] { sweep::expand(spec); }), "more than a million runs"));
  // A list where a configuration key takes one value: refused before toml++ formats it.
  const std::string list = "[base]\nrun.rotations = [20e-6, 40e-6]\n[grid]\n\"contact."
                           "friction\" = [0.1]\n";
  EXPECT_TRUE(contains(error_of([&] { sweep::parse_sweep(list, "list.toml", dir_, {}); }),
                       "takes one value"));
}

Bed two_particle_bed() {
  Bed bed;
  bed.drum_diameter_m = 1e-3;
  bed.drum_length_m = 1e-3;
  bed.drum_n_facets = 24;
  bed.density_kg_m3 = 3500.0;
  bed.particles.add({0.0, -0.3e-3, 0.5e-3}, 50e-6, 3500.0);
  bed.particles.add({0.0, -0.3e-3 + 99e-6, 0.5e-3}, 50e-6, 3500.0); // 1 um overlap: settled
  return bed;
}

TEST_F(InputChecks, ImpossibleBedsAreRefusedByName) {
  EXPECT_EQ(error_of([&] { check_bed_geometry(two_particle_bed(), "ok.txt"); }), "");
  Bed zero = two_particle_bed();
  zero.drum_diameter_m = 0.0;
  EXPECT_TRUE(contains(error_of([&] { check_bed_geometry(zero, "zero.txt"); }), "zero.txt"));
  Bed outside = two_particle_bed();
  outside.particles.position()[1] = {0.0, -0.6e-3, 0.5e-3};
  const std::string out = error_of([&] { check_bed_geometry(outside, "outside.txt"); });
  EXPECT_TRUE(contains(out, "outside.txt") && contains(out, "outside the drum")) << out;
  Bed big = two_particle_bed();
  big.particles.add({0.0, 0.0, 0.5e-3}, 0.6e-3, 3500.0);
  EXPECT_TRUE(contains(error_of([&] { check_bed_geometry(big, "big.txt"); }), "as large as"));
  Bed overlap = two_particle_bed();
  overlap.particles.position()[1] = {0.0, -0.3e-3 + 20e-6, 0.5e-3};
  const std::string o = error_of([&] { check_bed_geometry(overlap, "overlap.txt"); });
  EXPECT_TRUE(contains(o, "overlap") && contains(o, "overlap.txt")) << o;
}

TEST_F(InputChecks, AParticleCountThatCannotFitIsRefusedBeforeAllocation) {
  const double gib = 1024.0 * 1024.0 * 1024.0;
  const std::string what =
      error_of([&] { check_memory_fits(1'000'000'000, 8 * gib, "particles.count = 1e9"); });
  EXPECT_TRUE(contains(what, "particles.count = 1e9") && contains(what, "GiB")) << what;
  EXPECT_EQ(error_of([&] { check_memory_fits(5000, 8 * gib, "particles.count = 5000"); }), "");
  EXPECT_GT(available_memory_bytes(), 0.0);
  // make_bed refuses at once (a bad_alloc or the kernel's OOM killer otherwise).
  Config config = parse_config("", "defaults");
  config.particles.count = std::size_t{1} << 50;
  EXPECT_TRUE(contains(error_of([&] { make_bed(config); }), "GiB"));
}

TEST_F(InputChecks, AFillStopsOnRequest) {
  const std::vector<std::string> overrides = {
      "particles.count=50",   "particles.d_min_m=40e-6", "particles.alpha=2",
      "granulation.n_wet=10", "granulation.n_granule=5", "granulation.disappear_threshold=1"};
  const Config config = parse_config("", "defaults", overrides);
  const std::atomic<bool> stop{true};
  try {
    make_bed(config, {}, &stop);
    FAIL() << "the fill ignored the stop request";
  } catch (const FillStopped& e) {
    EXPECT_TRUE(contains(e.what(), "stopped on request")) << e.what();
  }
}

} // namespace
} // namespace granudrum
