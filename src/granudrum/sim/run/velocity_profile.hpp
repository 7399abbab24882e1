// The velocity profile of a drum run: the mean velocity along the free surface across the
// flowing layer, accumulated at the samples of the second half of the run.
#pragma once

#include "granudrum/core/binary_io.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <filesystem>
#include <vector>

namespace granudrum {

/// Along the line through the drum axis perpendicular to the free surface, in bins of a given
/// width: the sums of the velocity along the surface and of the speed, and the counts.
class VelocityProfile {
public:
  void configure(double drum_radius, double bin_width);
  /// The particles within band_half_width of the line, at the free-surface angle beta_rad.
  void add(const ParticleStore& p, double beta_rad, double band_half_width);
  void save(BinaryWriter& out) const;
  void load(BinaryReader& in);
  /// velocity_profile.csv: one row per bin that holds samples.
  void write(const std::filesystem::path& path) const;

private:
  double radius_ = 0.0, bin_ = 1.0;
  std::vector<double> sum_v_, sum_speed_, count_;
};

} // namespace granudrum
