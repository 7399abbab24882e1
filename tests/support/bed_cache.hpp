// A settled bed made once per build and configuration and shared by the test processes (ctest
// runs each test in a process of its own, and most drum tests start from the same small bed).
#pragma once

#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/sim/drum_run.hpp"

#include <chrono>
#include <filesystem>
#include <fmt/format.h>
#include <string>
#include <system_error>
#include <unistd.h>

namespace granudrum::testing {

/// make_bed(config), kept in GRANUDRUM_BINARY_DIR/test-beds/. make_bed is deterministic and
/// the bed file round-trips bit for bit (BedFile.FileRoundTripIsBitExact), so the cached bed is
/// the bed itself. The file name hashes the whole configuration and the library's build time,
/// so a changed fill code or configuration makes a new bed; an unreadable file is made again.
/// Tests of make_bed itself call it directly.
inline Bed cached_bed(const Config& config) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(GRANUDRUM_BINARY_DIR) / "test-beds";
  std::error_code ec;
  const auto built =
      fs::last_write_time(fs::path(GRANUDRUM_BINARY_DIR) / "src/libgranudrum_lib.a", ec);
  const auto stamp = ec ? 0 : built.time_since_epoch().count();
  const fs::path path =
      dir /
      fmt::format("{:016x}.bed", fnv1a64(to_toml(config) + "\n# library " + std::to_string(stamp)));
  if (fs::exists(path)) {
    try {
      return read_bed(path);
    } catch (const std::exception&) {
      // A damaged cache file: make the bed again below (and replace the file).
    }
  }
  Bed bed = make_bed(config);
  // Written under a name of this process and renamed, so that processes filling side by side
  // never read a half-written file.
  fs::create_directories(dir, ec);
  const fs::path tmp = path.string() + ".tmp" + std::to_string(getpid());
  try {
    write_bed(tmp, bed);
    fs::rename(tmp, path);
  } catch (const std::exception&) {
    fs::remove(tmp, ec); // no cache then; the test goes on with the bed it made
  }
  return bed;
}

} // namespace granudrum::testing
