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

/// Writes atomically (temporary file, flush, rename). Throws Error on any I/O failure.
void write_bed(const std::filesystem::path& path, const Bed& bed);
std::string format_bed(const Bed& bed);
/// Reads a bed; refuses wrong magic, unsupported version, malformed lines, truncation and
/// checksum mismatch with an Error naming the file, the line and the problem.
Bed read_bed(const std::filesystem::path& path);
Bed parse_bed(std::string_view text, std::string_view name_for_errors);

/// FNV-1a 64-bit hash, the checksum of bed and checkpoint files.
std::uint64_t fnv1a64(std::string_view bytes);

} // namespace granudrum
