// The quick wet example (examples/quick-wet.toml) cut down for the drum tests of the regression
// and mpi tiers: 400 particles of 40-80 um, 40 in the seed granule and 100 wet in all, no
// pictures or VTK, one thread; each test file chooses the length and the output cadence.
#pragma once

#include "granudrum/io/config.hpp"

#include "support/files.hpp"

#include <filesystem>
#include <fmt/format.h>
#include <string>
#include <vector>

namespace granudrum::testing {

/// The length of a cut-down quick wet run and its cadences, in drum rotations N_r.
struct QuickWetCadence {
  double rotations = 0.0;
  double checkpoint_every = 0.0;
  double snapshot_every = 0.0;
};

/// The cut-down quick wet configuration; `extra` overrides (section.key=value) come last.
inline Config quick_wet_config(const QuickWetCadence& cadence,
                               const std::vector<std::string>& extra = {}) {
  std::vector<std::string> o = {
      "particles.count=400",
      "granulation.n_granule=40",
      "granulation.n_wet=100",
      fmt::format("run.rotations={}", cadence.rotations),
      fmt::format("run.checkpoint_every_rotations={}", cadence.checkpoint_every),
      fmt::format("run.snapshot_every_rotations={}", cadence.snapshot_every),
      "output.picture=false",
      "output.vtk=false",
      "run.threads=1"};
  o.insert(o.end(), extra.begin(), extra.end());
  return parse_config(
      read_text(std::filesystem::path(GRANUDRUM_SOURCE_DIR) / "examples/quick-wet.toml"),
      "quick-wet.toml", o);
}

} // namespace granudrum::testing
