// summary.json of a drum run: the run's configuration, bed, drum, steps and timings, with the
// parts that the analyzers and writers add (the late means, the snapshots, the liquid added).
#pragma once

#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/sim/drum_setup.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <optional>

namespace granudrum {

class DrumEngine;

/// The wall-clock figures of a run for its summary.
struct RunTimes {
  double wall_s = 0.0;                ///< the whole run, every segment
  double ns_per_particle_step = 0.0;  ///< this segment's
  double checkpoint_s = 0.0;          ///< this segment's, in checkpoints
  std::optional<double> population_s; ///< mode "population": this segment's, in its analysis
};

class SummaryWriter {
public:
  /// `config`, `bed` and `drum` must outlive the writer.
  SummaryWriter(std::filesystem::path outdir, const Config& config, const Bed& bed,
                const DrumGeometry& drum, double dt_s, std::uint64_t total_steps, int ranks);

  /// On the writer: summary.json, with the keys of `parts` (the analyzers' and writers' own)
  /// added to the run's. The engine's figures are the writer's (phases, neighbour builds).
  void write(const DrumEngine& engine, const StabilityReport& stability, const RunTimes& times,
             const nlohmann::json& parts) const;

private:
  nlohmann::json run_part(const DrumEngine& engine) const;

  std::filesystem::path outdir_;
  const Config& config_;
  const Bed& bed_;
  const DrumGeometry& drum_;
  double dt_s_ = 0.0;
  std::uint64_t total_steps_ = 0;
  int ranks_ = 1;
};

} // namespace granudrum
