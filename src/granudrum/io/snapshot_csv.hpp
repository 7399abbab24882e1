// Snapshot CSV: one compact frame of the particles (positions, sizes, speeds, wet state, granule
// label) for tools/plot_drum.py and quick inspection.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>

namespace granudrum {

class ParticleStore;

/// Writes one row per particle (storage order) with the columns
/// id,x,y,z,radius,vx,vy,vz,speed,wet,label — SI units (m, m/s), wet 0/1, label the granule id
/// or -1 (an empty `label` span writes -1 for every particle; otherwise it needs one value per
/// particle, Error if not). Reals have 9 significant digits ("%.9g", as in the VTK files); the
/// file reads back with read_csv_numeric. Written atomically (write_file_atomic): errors are Error
/// naming the file and the system error text.
void write_snapshot_csv(const std::filesystem::path& path, const ParticleStore& particles,
                        std::span<const std::int32_t> label = {});

} // namespace granudrum
