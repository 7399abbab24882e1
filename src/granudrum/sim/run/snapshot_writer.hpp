// The snapshots of a drum run: snapshots/frame_NNNNNN.csv, the particles' and the drum's .vtu
// (output.vtk) and their .pvd series, triggered every run.snapshot_every_rotations.
#pragma once

#include "granudrum/core/binary_io.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/vtk_writer.hpp"
#include "granudrum/particles/particle_store.hpp"
#include "granudrum/sim/run/trigger.hpp"

#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

namespace granudrum {

struct Wall;

class SnapshotWriter {
public:
  /// Its trigger is set by the run (run.snapshot_every_rotations in steps).
  SnapshotWriter(std::filesystem::path outdir, const OutputConfig& output);

  /// On the writer: the frame's files (CSV, and with output.vtk the two .vtu) and the .pvd.
  void write(const ParticleStore& particles, std::span<const std::int32_t> labels, const Wall& drum,
             double time_s);
  /// On every process, after write(): the frame is counted and its time kept.
  void count(double time_s);
  /// On the writer at a resume: the .pvd series of the frames written before.
  void restore_series();

  /// The frames' times (s), one per frame written.
  const std::vector<double>& frame_times() const { return frame_times_; }
  int frames() const { return frame_; }
  /// The frame list of summary.json: file, N_r and the drum's angle of each frame.
  nlohmann::json summary_frames(double omega_rad_s) const;

  // The snapshots' part of a checkpoint, in the checkpoint's order: the frame count and next
  // snapshot step first, the frame times later (DrumRun::save_state).
  void save_counters(BinaryWriter& w) const;
  void load_counters(BinaryReader& r);
  void save_times(BinaryWriter& w) const { w.put_vector(frame_times_); }
  void load_times(BinaryReader& r) { frame_times_ = r.get_vector<double>(); }

  PeriodicTrigger trigger;

private:
  void add_to_series(int frame, double time_s);

  std::filesystem::path outdir_;
  OutputConfig output_;
  int frame_ = 0;
  std::vector<double> frame_times_;
  PvdWriter particles_pvd_;
  PvdWriter drum_pvd_;
};

} // namespace granudrum
