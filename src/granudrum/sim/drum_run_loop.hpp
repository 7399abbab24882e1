// DrumRun: one drum run's loop over its schedule of analyzers and writers (sim/run/), shared by
// run_drum, resume_drum and SteppedDrumRun; internal to sim/, not part of the library's API.
#pragma once

#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/io/run_folder.hpp"
#include "granudrum/sim/drum_engine.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sim/run/checkpoint_writer.hpp"
#include "granudrum/sim/run/granule_analysis.hpp"
#include "granudrum/sim/run/liquid_addition.hpp"
#include "granudrum/sim/run/sampler.hpp"
#include "granudrum/sim/run/snapshot_writer.hpp"
#include "granudrum/sim/run/summary_writer.hpp"
#include "granudrum/sim/run/trigger.hpp"

#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace granudrum {

/// A drum run on one process or MPI ranks (RunComm): built from a configuration and a bed, started
/// fresh or from its checkpoint, then run to its end, a stop or a pause (SteppedDrumRun).
class DrumRun {
public:
  DrumRun(const Config& config, const Bed& bed, const RunOptions& options, RunComm& comm);

  void start_fresh();

  // inspect_only: the state alone, for reading (SteppedDrumRun::inspect): no lock, and nothing in
  // the folder is touched.
  void start_resumed(bool inspect_only = false);

  // Runs to the end, a stop request or --stop-at-rotations; or, for SteppedDrumRun, returns at
  // step `pause_at` (completed false, stopped() false) and goes on at the next call as if it had
  // not paused: the chunk boundaries, and with them every output, are those of one call.
  RunResult run(std::uint64_t pause_at = std::numeric_limits<std::uint64_t>::max());

  bool stopped() const { return stopped_; }
  const DrumEngine& engine() const { return *engine_; }
  std::uint64_t total_steps() const { return total_steps_; }
  std::uint64_t sample_every() const { return sample_every_; }
  const DrumGeometry& drum() const { return drum_; }
  const Config& config() const { return config_; }
  const std::filesystem::path& output_folder() const { return options_.outdir; }

  // The granule label of each particle by storage index, as the snapshots write it (from the
  // granule analysis of the last sample).
  std::vector<std::int32_t> labels_of(const ParticleStore& particles) const;

  // An output could not be written (disk full, read-only or vanished file system): the run stops
  // at once and writes nothing more. Every file it wrote before is complete (atomic writes, whole
  // rows), and the checkpoint on disk is the last good state, so the message says how to go on.
  OutputError stopped_by_output(const OutputError& e) const;

private:
  RunResult run_on(std::uint64_t pause_at, std::chrono::steady_clock::time_point wall_start);

  // The schedule at each chunk end (a sample step, or the last), in this fixed order, which is
  // the order of the bytes in the files: (1) the wetting, once, at
  // granulation.wet_after_rotations; (2) the liquid addition (spray, drops) and the sample: the
  // time series row, the granule analysis, the late means and the velocity profile; (3) the
  // snapshot, every run.snapshot_every_rotations; (4) the checkpoint, every
  // run.checkpoint_every_rotations short of the last step (the run's end writes its own).
  // Each is collective: every process calls it, the writer alone writes (comm_.on_writer).
  void at_chunk_end();

  // The run's end, collective: the last snapshot (unless the trigger just wrote it), the
  // velocity profile, the checkpoint, the summary, then on the writer the fit and pictures.
  void finish(RunResult& result);

  // At a chunk's end: the simulated rotations reached --stop-at-rotations.
  bool at_stop_rotations() const;

  // Collective: a stop on request or at --stop-at-rotations, with a checkpoint.
  void stop_here(bool signalled, RunResult& result);

  // run_chunk, and after a SimulationError the diagnostic and failed state (record_failure).
  std::uint64_t run_chunk_checked(std::uint64_t chunk);

  void report_progress(std::chrono::steady_clock::time_point& last_report,
                       std::chrono::steady_clock::time_point wall_start);

  static SimulationParameters contained(SimulationParameters p, const DrumGeometry& drum);

  // One process runs a chunk in pieces of about a fifth of a second, so that a stop request is
  // honoured within a second even when a chunk takes minutes (a large bed); the pieces give
  // the same bits as one call. Returns the steps done: fewer than `chunk` when a stop was
  // requested. MPI ranks run the chunk whole and stop at its end: each call of the distributed
  // engine starts with a canonical restart, so pieces would change the results there.
  std::uint64_t run_chunk(std::uint64_t chunk);

  // The run left its valid state: keep the last good checkpoint, add the failed state and the
  // diagnostic next to it, and let the error (which says what to change) reach the user. Every
  // process of a distributed run gets here together, but no collective call is made (the
  // writer writes what it has: the diagnostic is the failing rank's, printed by that rank).
  void record_failure(const SimulationError& e);

  std::uint64_t steps_for(double rotations_count) const;
  static double seconds_since(std::chrono::steady_clock::time_point t);
  void log(const std::string& s) const;
  // The wall-clock seconds of this segment (since the start or resume) and of the whole run
  // (the segments before, up to the checkpoint resumed from, as saved next to it).
  double segment_seconds() const;
  void end_segment() { segment_seconds_ = seconds_since(segment_start_); }
  double wall_seconds() const { return wall_before_ + segment_seconds(); }
  static std::string describe(const std::filesystem::path& checkpoint);

  double ns_per_particle_step() const;

  void report_start();

  // Collective. Before the first step every process wets its own copy of the whole bed (the
  // same set: wet_particles depends on ids, positions and the seed only); later the writer
  // wets the gathered particles. The tracker lives where the wetting ran (the writer at least).
  void wet_now();

  // Collective: the sums and the gathered particles and bridges, then the writer's analysis.
  void sample(bool check_inside);

  // The writer's part of a sample, in this order: the check that every particle is inside, the
  // seed granule, the time series row, the population, the late means and profile.
  void analyse_sample(const ParticleStore& p, const EngineSums& sums, bool check_inside);

  // Collective.
  void snapshot();

  // Collective.
  void checkpoint();

  // Collective when refresh_stability (the stability report of the current state); else the
  // writer alone may call it (after a failure) with the report of the start.
  void write_summary(bool refresh_stability);

  bool make_pictures();

  Config config_;
  RunOptions options_;
  RunComm& comm_;
  DrumGeometry drum_;
  SimulationParameters params_;
  std::unique_ptr<DrumEngine> engine_;
  Bed bed_;
  SnapshotWriter snapshots_{options_.outdir, config_.output};
  CheckpointWriter checkpoints_{options_.outdir, config_, bed_};
  std::optional<SummaryWriter> summary_; ///< made once the step count is known
  double period_s_ = 2.0 * pi / std::abs(drum_.omega_rad_s);
  LiquidAddition liquid_{config_, drum_, period_s_, bed_.particles.min_radius()};
  std::uint64_t total_steps_ = 0, sample_every_ = 1;
  EveryNSteps samples_{1, 0}; ///< the chunk ends: every run.sample_every_steps and the last step
  std::uint64_t start_step_ = 0;
  double start_time_ = 0.0;
  double checkpoint_seconds_ = 0.0;
  double population_seconds_ = 0.0; ///< this segment's, in the population analysis
  std::optional<std::uint64_t> last_checkpoint_step_; ///< of the checkpoint.bin on disk, if any
  double last_checkpoint_rotations_ = 0.0;
  StabilityReport stability_;
  bool wetted_ = false;
  std::optional<RunFolderLock> lock_; ///< held by the writer while it works in OUTDIR
  std::chrono::steady_clock::time_point segment_start_ = std::chrono::steady_clock::now();
  std::optional<double> segment_seconds_; ///< set when the segment ended
  std::uint64_t piece_steps_ = 16;        ///< steps between two looks at a stop request
  double wall_before_ = 0.0;
  bool entered_ = false;    ///< run() was called (SteppedDrumRun calls it again)
  bool chunk_ended_ = true; ///< the last step ends a chunk (or the run starts here)
  bool stopped_ = false;    ///< stopped on request or at --stop-at-rotations
  GranuleAnalysis granules_{config_, options_.outdir, options_.follow_population,
                            bed_.particles.size()};
  Sampler sampler_{options_.outdir, 0.5 * config_.run.rotations, 0.5 * drum_.diameter_m,
                   0.5 * config_.particles.d_min_m};
};

} // namespace granudrum
