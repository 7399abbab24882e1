// Replays the fuzz inputs in the normal suite: every file of fuzz/corpus/<target>/ (the seeds)
// and fuzz/crashers/<target>/ (inputs that once crashed or hung a reader, kept after the fix) is
// fed to its reader exactly as the libFuzzer target feeds it (fuzz/fuzz_readers.hpp). The
// reader must return or throw granudrum::Error; any other exception fails the test, and a crash
// or a sanitizer report (build-dev) fails it too. docs/testing.md tells how to add a crasher.
#include "../../fuzz/fuzz_readers.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <new>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

// A reader given a few kilobytes has no business allocating a gigabyte: a damaged count or id
// that sizes a table is a bug (fuzz/crashers/bed/huge-particle-id.txt once asked for 32 GiB).
// This test executable's operator new refuses such requests with std::bad_alloc, which the
// test reports as a failure, instead of letting one input exhaust the machine's memory.
namespace {
constexpr std::size_t allocation_limit = std::size_t{1} << 30;
}

// GCC cannot see that these replacements pair malloc with free on purpose.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  if (n > allocation_limit)
    throw std::bad_alloc();
  if (void* p = std::malloc(n == 0 ? 1 : n))
    return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  return ::operator new(n);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
#pragma GCC diagnostic pop

namespace granudrum {
namespace {

namespace fs = std::filesystem;

const fs::path fuzz_dir = fs::path(GRANUDRUM_SOURCE_DIR) / "fuzz";

// The regular files of a folder in name order, none when it does not exist.
std::vector<fs::path> files_in(const fs::path& dir) {
  std::vector<fs::path> files;
  if (!fs::is_directory(dir))
    return files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file())
      files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Feeds one file; returns what happened, for the messages: "accepted", "refused: ..." or a
// failure description starting with "FAIL".
std::string feed(std::string_view target, const fs::path& path) {
  // Printed before the reader runs, so that a crash log names the input.
  std::printf("fuzz regression: %s <- %s\n", std::string(target).c_str(), path.string().c_str());
  std::fflush(stdout);
  const std::string bytes = read_bytes(path);
  try {
    fuzzing::read(target, bytes);
    return "accepted";
  } catch (const Error& e) {
    return std::string("refused: ") + e.what();
  } catch (const std::bad_alloc&) {
    return "FAIL: std::bad_alloc (an allocation of more than 1 GiB, or out of memory)";
  } catch (const std::exception& e) {
    return std::string("FAIL: an exception other than granudrum::Error: ") + e.what();
  } catch (...) {
    return "FAIL: a non-standard exception";
  }
}

class FuzzRegression : public ::testing::TestWithParam<std::string_view> {};

TEST_P(FuzzRegression, SeedsReturnOrThrowError) {
  const std::string_view target = GetParam();
  const auto seeds = files_in(fuzz_dir / "corpus" / target);
  ASSERT_FALSE(seeds.empty()) << "no seed inputs in " << (fuzz_dir / "corpus" / target);
  for (const fs::path& path : seeds) {
    const std::string outcome = feed(target, path);
    EXPECT_FALSE(outcome.starts_with("FAIL")) << path << ": " << outcome;
  }
}

TEST_P(FuzzRegression, CrashersReturnOrThrowError) {
  const std::string_view target = GetParam();
  for (const fs::path& path : files_in(fuzz_dir / "crashers" / target)) {
    const std::string outcome = feed(target, path);
    EXPECT_FALSE(outcome.starts_with("FAIL")) << path << ": " << outcome;
  }
}

INSTANTIATE_TEST_SUITE_P(Readers, FuzzRegression, ::testing::ValuesIn(fuzzing::target_names),
                         [](const ::testing::TestParamInfo<std::string_view>& param) {
                           return std::string(param.param);
                         });

// Every folder under fuzz/corpus and fuzz/crashers names a target, so that no input is skipped.
TEST(FuzzRegression, EveryInputFolderNamesATarget) {
  for (const char* kind : {"corpus", "crashers"}) {
    if (!fs::is_directory(fuzz_dir / kind))
      continue;
    for (const auto& entry : fs::directory_iterator(fuzz_dir / kind)) {
      if (!entry.is_directory())
        continue;
      const std::string name = entry.path().filename().string();
      EXPECT_NE(std::find(fuzzing::target_names.begin(), fuzzing::target_names.end(), name),
                fuzzing::target_names.end())
          << entry.path() << " is not one of the fuzz targets";
    }
  }
}

} // namespace
} // namespace granudrum
