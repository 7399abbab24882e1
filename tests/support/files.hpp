// Small file helpers shared by the tests that read what a run or a writer produced.
#pragma once

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <string_view>

namespace granudrum::testing {

/// The whole file as bytes; empty when it cannot be opened (tests compare or parse the result,
/// so a missing file shows there).
inline std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// A temporary folder of the running test alone: ctest runs each case as its own process, two
/// at a time, so a folder shared by the cases of a fixture would be removed under another case.
/// Named by `prefix`, the case's name and the process id; not created here.
inline std::filesystem::path own_test_folder(std::string_view prefix) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string name = info != nullptr ? info->name() : "no-test";
  return std::filesystem::path(::testing::TempDir()) /
         fmt::format("{}-{}-{}", prefix, name, ::getpid());
}

} // namespace granudrum::testing
