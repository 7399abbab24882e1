// The drum run, the dry or wet drum of docs/study.md §5 and §7 end to end from a Config: run_drum,
// resume_drum and the stepped run; with the set-up (run_setup.hpp) and the fit (fit_writer.hpp).
#pragma once

#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/sim/drum_setup.hpp"
#include "granudrum/sim/run/checkpoint_writer.hpp" // read_checkpoint_payload
#include "granudrum/sim/run/fit_writer.hpp"
#include "granudrum/sim/run_setup.hpp"

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace granudrum {

class RunComm;

struct RunOptions {
  std::filesystem::path outdir;
  /// Replace an existing OUTDIR, but only a run folder of granudrum (it carries the marker) that
  /// is not the current folder and holds no input of the run (docs/outputs.md, "Safety").
  bool force = false;
  /// The files the run reads (CONFIG, --bed): --force never deletes a folder that holds one.
  std::vector<std::filesystem::path> inputs;
  /// How errors about the bed name it (its file; resume_drum names OUTDIR/bed.txt).
  std::string bed_name = "the bed";
  /// Set (e.g. by a SIGINT/SIGTERM handler) to stop at the next chunk boundary with a checkpoint.
  const std::atomic<bool>* stop_requested = nullptr;
  /// When > 0: stop at the first chunk boundary (run.sample_every_steps) at or after this many
  /// simulated rotations N_r, with a checkpoint, as on SIGINT (granudrum run --stop-at-rotations;
  /// a resumed run must be short of it). The same step on every process and every machine.
  double stop_at_rotations = 0.0;
  std::filesystem::path tools_dir; ///< where plot_drum.py lives; empty: no picture
  ProgressCallback progress;
  std::function<void(const std::string&)> log; ///< start-up report and notices
  /// The processes of the run (an MPI job: parallel/mpi/distributed_drum); null: one process.
  RunComm* comm = nullptr;
  /// Mode "population": follow the granules (granules.csv, events.csv, granule_psd.csv,
  /// population.json). false runs the same physics (wetting, spray, drops) without the analysis
  /// and writes none of them, nor a resumable population: only for measuring the analysis's cost
  /// (bench/bench_population.cpp); no command-line option sets it.
  bool follow_population = true;
};

struct RunResult {
  bool completed = true; ///< false when stopped on request (resume with --resume)
  std::uint64_t steps = 0;
  double simulated_rotations = 0.0;
  double wall_seconds = 0.0;
  double ns_per_particle_step = 0.0;
  bool picture_written = false;
};

/// Turns the drum with the bed for config.run.rotations rotations, writing into OUTDIR:
/// timeseries.csv, summary.json, config.toml (resolved), snapshots/ (VTK + CSV),
/// velocity_profile.csv, checkpoint.bin and the pictures. With granulation enabled the bed is
/// wetted (docs/study.md §7) and the granule is tracked and fitted.
RunResult run_drum(const Config& config, const Bed& bed, const RunOptions& options);

/// Continues the run in options.outdir from its last checkpoint: the results are bit-identical
/// to an uninterrupted run (same binary, same thread count; on MPI the same rank count). A
/// checkpoint of one process continues on MPI ranks and the other way round (docs/mpi.md).
RunResult resume_drum(const RunOptions& options);

/// A drum run driven in steps by its caller (the Python package, docs/python.md): the run of
/// run_drum or resume_drum on one process, with the same outputs byte for byte, which returns at
/// the steps the caller asks for, so that the caller can read the state in between.
class SteppedDrumRun {
public:
  /// Starts a run as run_drum does: the checks, the folder, the wetting, the first sample and
  /// checkpoint (options.comm is not used: one process).
  static SteppedDrumRun start(const Config& config, const Bed& bed, const RunOptions& options);
  /// Continues the run in options.outdir from its checkpoint, as resume_drum does.
  static SteppedDrumRun resume(const RunOptions& options);
  /// The state of the checkpoint in `outdir`, for reading: the folder is checked as by a resume
  /// but neither locked nor changed; advance_to is refused.
  static SteppedDrumRun inspect(const std::filesystem::path& outdir);
  SteppedDrumRun(SteppedDrumRun&&) noexcept;
  SteppedDrumRun& operator=(SteppedDrumRun&&) noexcept;
  ~SteppedDrumRun();

  /// Runs up to step `step` (at most the last step), a stop request or the stop at
  /// options.stop_at_rotations. At the last step the run ends as run_drum's does (the last
  /// snapshot, the velocity profile, the checkpoint, summary, fit and pictures) and the result
  /// is completed; at a pause or a stop it is not (stopped() tells which). Refused once
  /// finished(). The samples, snapshots and checkpoints fall on the steps of an uninterrupted
  /// run whatever the steps asked for.
  RunResult advance_to(std::uint64_t step);
  /// Completed, stopped or failed: nothing more to run here (a stopped run resumes).
  bool finished() const;
  bool stopped() const;
  bool read_only() const;
  std::uint64_t step() const;
  std::uint64_t total_steps() const;
  std::uint64_t sample_every() const; ///< run.sample_every_steps
  double time_s() const;
  double rotations() const;
  const Config& config() const;
  const DrumGeometry& drum() const;
  /// The engine: particles (storage order), neighbour list, contact and bridge history.
  const Simulation& simulation() const;
  /// The granule label of each particle by storage index, as the snapshots write it, from the
  /// granule analysis of the last sample: 0 for the seed granule's members, the granule's id in
  /// mode "population", -1 otherwise.
  std::vector<std::int32_t> granule_labels() const;

private:
  struct Impl;
  explicit SteppedDrumRun(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

} // namespace granudrum
