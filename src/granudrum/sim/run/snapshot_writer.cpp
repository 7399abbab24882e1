// SnapshotWriter: the frames of a drum run (CSV and VTK) and their .pvd series.
#include "granudrum/sim/run/snapshot_writer.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/io/snapshot_csv.hpp"
#include "granudrum/sim/drum_setup.hpp"
#include "granudrum/walls/wall.hpp"

#include <cmath>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace granudrum {

SnapshotWriter::SnapshotWriter(std::filesystem::path outdir, const OutputConfig& output)
    : outdir_(std::move(outdir)), output_(output), particles_pvd_(outdir_ / "particles.pvd"),
      drum_pvd_(outdir_ / "drum.pvd") {}

void SnapshotWriter::add_to_series(int frame, double time_s) {
  if (!output_.vtk)
    return;
  const std::string stem = fmt::format("frame_{:06d}", frame);
  particles_pvd_.add(time_s, std::filesystem::path("snapshots") / (stem + ".vtu"));
  drum_pvd_.add(time_s, std::filesystem::path("snapshots") / ("drum_" + stem + ".vtu"));
}

void SnapshotWriter::write(const ParticleStore& particles, std::span<const std::int32_t> labels,
                           const Wall& drum, double time_s) {
  const std::string stem = fmt::format("frame_{:06d}", frame_);
  write_snapshot_csv(outdir_ / "snapshots" / (stem + ".csv"), particles, labels);
  if (output_.vtk) {
    const VtkFormat format = output_.vtk_format;
    write_particles_vtu(outdir_ / "snapshots" / (stem + ".vtu"), particles, format, labels,
                        "granule");
    write_mesh_vtu(outdir_ / "snapshots" / ("drum_" + stem + ".vtu"), drum.mesh, drum.motion,
                   format);
  }
  add_to_series(frame_, time_s);
}

void SnapshotWriter::count(double time_s) {
  frame_times_.push_back(time_s);
  ++frame_;
}

void SnapshotWriter::restore_series() {
  for (std::size_t k = 0; k < frame_times_.size(); ++k)
    add_to_series(static_cast<int>(k), frame_times_[k]);
}

nlohmann::json SnapshotWriter::summary_frames(double omega_rad_s) const {
  nlohmann::json frames = nlohmann::json::array();
  for (std::size_t k = 0; k < frame_times_.size(); ++k) {
    frames.push_back({{"file", fmt::format("snapshots/frame_{:06d}.csv", k)},
                      {"N_r", rotations(omega_rad_s, frame_times_[k])},
                      {"angle_rad", std::remainder(omega_rad_s * frame_times_[k], 2.0 * pi)}});
  }
  return frames;
}

void SnapshotWriter::save_counters(BinaryWriter& w) const {
  w.put(frame_);
  w.put(trigger.next());
}

void SnapshotWriter::load_counters(BinaryReader& r) {
  frame_ = r.get<int>();
  trigger.set_next(r.get<std::uint64_t>());
}

} // namespace granudrum
