// Bed files: a settled bed (particles and drum geometry) saved once and reused by every run
// that starts from it. Versioned text with shortest round-trip numbers (bit-exact on reading
// back) and a checksum that catches truncation and corruption.
#pragma once

#include "granudrum/particles/particle_store.hpp"

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace granudrum {

struct Bed {
  static constexpr int format_version = 1;
  double drum_diameter_m = 0.0;
  double drum_length_m = 0.0;
  int drum_n_facets = 0;
  double density_kg_m3 = 0.0;
  double fill_level = 0.0;
  double packing_fraction = 0.0;
  std::uint64_t seed = 0;
  ParticleStore particles;
};

/// Writes atomically (write_file_atomic: temporary file, rename). Throws OutputError on any I/O
/// failure, Error when `path` is not a regular file.
void write_bed(const std::filesystem::path& path, const Bed& bed);
/// Checks, before a fill, that its bed can be written to `path`: the folder exists, `path` is
/// not a folder, FIFO or device, and an existing file is replaced only with `force` and only
/// when it is a granudrum bed. Throws Error saying what is wrong and what to do.
void check_bed_output(const std::filesystem::path& path, bool force);
std::string format_bed(const Bed& bed);
/// Reads a bed; refuses wrong magic, unsupported version, malformed lines, truncation and
/// checksum mismatch with an Error naming the file, the line and the problem.
Bed read_bed(const std::filesystem::path& path);
Bed parse_bed(std::string_view text, std::string_view name_for_errors);

/// Checks that the bed can be simulated, before the first step: a positive drum diameter and
/// length, at least 3 facets, every particle inside the drum (its centre within the drum's
/// circle and between the end caps, overlapping a wall by less than half its radius), no radius
/// as large as the drum, and no two particles overlapping by more than a quarter of the smaller
/// radius (the engine's guard; a settled bed overlaps by a small fraction of it). Throws Error
/// naming `name`, the particle and what to do (the bed belongs to another drum, or is not a settled
/// bed).
void check_bed_geometry(const Bed& bed, std::string_view name);

/// FNV-1a 64-bit hash, the checksum of bed and checkpoint files.
std::uint64_t fnv1a64(std::string_view bytes);

} // namespace granudrum
