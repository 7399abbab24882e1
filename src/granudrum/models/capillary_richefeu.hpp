// Capillary force of a liquid bridge after Richefeu, El Youssoufi & Radjai, Phys. Rev. E 73
// (2006) 051304, as written in docs/study.md §3: f_c = -kappa R in contact, -kappa R
// exp(-gap/lambda) up to the rupture distance d_rupt = (1 + theta/2) V_b^(1/3), zero beyond.
#pragma once

#include "granudrum/core/constants.hpp"

#include <algorithm>
#include <cmath>

namespace granudrum {

struct RichefeuCapillary {
  static constexpr bool forms_bridges = true;
  double surface_tension = 0.072; ///< gamma_s (N/m)
  double contact_angle = 0.0698;  ///< theta (rad)
  double c = 0.9;                 ///< prefactor of lambda

  double kappa() const {
    return 2.0 * pi * surface_tension * std::cos(contact_angle);
  } // 2 pi gamma_s cos theta
  /// d_rupt = (1 + theta/2) V_b^(1/3) (m)
  double rupture_distance(double bridge_volume, double /*r_i*/, double /*r_j*/) const {
    return (1.0 + 0.5 * contact_angle) * std::cbrt(bridge_volume);
  }
  /// lambda = c h(r) sqrt(V_b / R'), h(r) = r^(-1/2), R' = 2 R_i R_j/(R_i + R_j), r = max ratio (m)
  double decay_length(double bridge_volume, double r_i, double r_j) const {
    const double ratio = std::max(r_i / r_j, r_j / r_i);
    const double r_prime = 2.0 * r_i * r_j / (r_i + r_j);
    return c / std::sqrt(ratio) * std::sqrt(bridge_volume / r_prime);
  }
  /// Normal capillary force (N, negative = attraction) at the given gap (m).
  double force(double gap, double r_i, double r_j, double bridge_volume) const {
    const double R = std::sqrt(r_i * r_j); // R = sqrt(R_i R_j)
    if (gap < 0.0)
      return -kappa() * R; // f_c = -kappa R in contact
    if (gap > rupture_distance(bridge_volume, r_i, r_j))
      return 0.0;
    return -kappa() * R * std::exp(-gap / decay_length(bridge_volume, r_i, r_j));
  }
  /// Largest |d f_c / d gap| (N/m) of a pair: at contact, kappa R / lambda.
  double stiffness(double r_i, double r_j, double bridge_volume) const {
    return kappa() * std::sqrt(r_i * r_j) / decay_length(bridge_volume, r_i, r_j);
  }
};

} // namespace granudrum
