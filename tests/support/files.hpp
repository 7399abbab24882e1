// Small file helpers shared by the tests that read what a run or a writer produced.
#pragma once

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace granudrum::testing {

/// The whole file as bytes; empty when it cannot be opened (tests compare or parse the result,
/// so a missing file shows there).
inline std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

} // namespace granudrum::testing
