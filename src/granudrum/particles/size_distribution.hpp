// SizeDistribution: particle diameters of docs/study.md §6, uniform by volume on [d_min, d_max]
// (number density proportional to d^-3), or its discrete three-class variant.
#pragma once

#include "granudrum/core/rng.hpp"

#include <cstddef>
#include <vector>

namespace granudrum {

enum class SizeDistributionKind { VolumeUniform, ThreeClasses };

class SizeDistribution {
public:
  /// d_min (m) and the size ratio alpha = d_max / d_min >= 1.
  SizeDistribution(double d_min_m, double alpha,
                   SizeDistributionKind kind = SizeDistributionKind::VolumeUniform);
  /// From the number-mean diameter <d> = d_min 2 alpha / (1 + alpha) (docs/study.md §6).
  static SizeDistribution
  from_mean(double mean_diameter_m, double alpha,
            SizeDistributionKind kind = SizeDistributionKind::VolumeUniform);

  double d_min() const { return d_min_; }
  double d_max() const { return d_min_ * alpha_; }
  double alpha() const { return alpha_; }
  SizeDistributionKind kind() const { return kind_; }
  /// Number-mean diameter: d_min 2 alpha/(1 + alpha) for the continuous law; the count-weighted
  /// mean of the three classes for the discrete one.
  double mean_diameter() const;
  /// Mean particle volume (m^3) of the law.
  double mean_volume() const;

  /// N diameters (m). Continuous: drawn by inverting the CDF of d^-3. Three classes: exact counts
  /// with equal total volume per class (largest remainder), in random order.
  std::vector<double> sample(std::size_t count, Rng& rng) const;

private:
  double d_min_, alpha_;
  SizeDistributionKind kind_;
};

} // namespace granudrum
