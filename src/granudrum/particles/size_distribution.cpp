// Size distributions of docs/study.md §6.
#include "granudrum/particles/size_distribution.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <fmt/format.h>
#include <numeric>

namespace granudrum {

namespace {
std::array<double, 3> class_diameters(double d_min, double d_max) {
  return {d_min, 0.5 * (d_min + d_max), d_max};
}
// Particle counts per class for equal class volume: n_k proportional to d_k^-3.
std::array<std::size_t, 3> class_counts(std::size_t count, const std::array<double, 3>& d) {
  std::array<double, 3> share{};
  double sum = 0.0;
  for (int k = 0; k < 3; ++k)
    sum += share[k] = 1.0 / (d[k] * d[k] * d[k]);
  std::array<std::size_t, 3> n{};
  std::array<double, 3> rem{};
  std::size_t given = 0;
  for (int k = 0; k < 3; ++k) {
    const double exact = static_cast<double>(count) * share[k] / sum;
    n[k] = static_cast<std::size_t>(std::floor(exact));
    rem[k] = exact - static_cast<double>(n[k]);
    given += n[k];
  }
  while (given < count) { // largest remainder
    const auto k = static_cast<std::size_t>(std::max_element(rem.begin(), rem.end()) - rem.begin());
    ++n[k];
    rem[k] = -1.0;
    ++given;
  }
  return n;
}
} // namespace

SizeDistribution::SizeDistribution(double d_min_m, double alpha, SizeDistributionKind kind)
    : d_min_(d_min_m), alpha_(alpha), kind_(kind) {
  if (!(d_min_m > 0.0) || !std::isfinite(d_min_m))
    throw Error(fmt::format("d_min = {} m must be positive", d_min_m));
  if (!(alpha >= 1.0) || !std::isfinite(alpha))
    throw Error(fmt::format("size ratio alpha = {} must be >= 1", alpha));
}

SizeDistribution SizeDistribution::from_mean(double mean_diameter_m, double alpha,
                                             SizeDistributionKind kind) {
  if (!(alpha >= 1.0) || !std::isfinite(alpha))
    throw Error(fmt::format("size ratio alpha = {} must be >= 1", alpha));
  if (kind == SizeDistributionKind::ThreeClasses) {
    // The mean of the three classes is linear in d_min: evaluate it at d_min = 1 and scale.
    return SizeDistribution(mean_diameter_m / SizeDistribution(1.0, alpha, kind).mean_diameter(),
                            alpha, kind);
  }
  return SizeDistribution(mean_diameter_m * (1.0 + alpha) / (2.0 * alpha), alpha,
                          kind); // <d> = d_min 2a/(1+a)
}

double SizeDistribution::mean_diameter() const {
  if (kind_ == SizeDistributionKind::ThreeClasses) {
    const auto d = class_diameters(d_min(), d_max());
    const double w0 = 1.0 / std::pow(d[0], 3), w1 = 1.0 / std::pow(d[1], 3),
                 w2 = 1.0 / std::pow(d[2], 3);
    return (w0 * d[0] + w1 * d[1] + w2 * d[2]) / (w0 + w1 + w2);
  }
  return d_min_ * 2.0 * alpha_ / (1.0 + alpha_); // <d> = d_min 2 alpha / (1 + alpha)
}

double SizeDistribution::mean_volume() const {
  if (kind_ == SizeDistributionKind::ThreeClasses) {
    const auto d = class_diameters(d_min(), d_max());
    const double w0 = 1.0 / std::pow(d[0], 3), w1 = 1.0 / std::pow(d[1], 3),
                 w2 = 1.0 / std::pow(d[2], 3);
    return pi / 6.0 * 3.0 / (w0 + w1 + w2); // each class holds the same volume
  }
  if (alpha_ == 1.0)
    return pi / 6.0 * std::pow(d_min_, 3);
  // <d^3> for density c d^-3 on [a, b]: c (b - a) with c = 2 / (a^-2 - b^-2).
  const double a = d_min_, b = d_max();
  const double mean_d3 = 2.0 * (b - a) / (1.0 / (a * a) - 1.0 / (b * b));
  return pi / 6.0 * mean_d3;
}

std::vector<double> SizeDistribution::sample(std::size_t count, Rng& rng) const {
  std::vector<double> d;
  d.reserve(count);
  if (kind_ == SizeDistributionKind::ThreeClasses) {
    const auto diam = class_diameters(d_min(), d_max());
    const auto n = class_counts(count, diam);
    for (int k = 0; k < 3; ++k)
      d.insert(d.end(), n[k], diam[k]);
    for (std::size_t i = d.size(); i > 1; --i)
      std::swap(d[i - 1], d[rng.below(i)]); // Fisher-Yates
    return d;
  }
  const double a2 = 1.0 / (d_min_ * d_min_), b2 = 1.0 / (d_max() * d_max());
  for (std::size_t i = 0; i < count; ++i) {
    // CDF F(d) = (a^-2 - d^-2) / (a^-2 - b^-2) inverted.
    d.push_back(alpha_ == 1.0 ? d_min_ : 1.0 / std::sqrt(a2 - rng.uniform() * (a2 - b2)));
  }
  return d;
}

} // namespace granudrum
