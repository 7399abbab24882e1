// Capillary force of a pendular bridge between unequal spheres: the closed-form approximation
// of Willett, Adans, Johnson & Seville, Langmuir 16 (2000) 9396, in the form used by the codes
// that implement it (MercuryDPM's LiquidMigrationWillett, Yade): with the Derjaguin radius
// R* = 2 R_i R_j/(R_i + R_j) and the scaled gap s = gap sqrt(R*/V_b),
//   f_c = -2 pi R* gamma_s cos theta / (1 + 1.05 s + 2.5 s^2)   (= 1 + 2.1 S+ + 10 S+^2, S+ = s/2)
// in contact the value at s = 0, and the rupture distance of the same paper
//   S_c = (1 + theta/2) (V_b^(1/3) + 0.1 V_b^(2/3) / R*).
#pragma once

#include "granudrum/core/constants.hpp"

#include <algorithm>
#include <cmath>

namespace granudrum {

struct WillettCapillary {
  static constexpr bool forms_bridges = true;
  double surface_tension = 0.072; ///< gamma_s (N/m)
  double contact_angle = 0.0698;  ///< theta (rad)

  static double derjaguin_radius(double r_i, double r_j) { return 2.0 * r_i * r_j / (r_i + r_j); }
  double rupture_distance(double bridge_volume, double r_i, double r_j) const {
    const double v13 = std::cbrt(bridge_volume);
    return (1.0 + 0.5 * contact_angle) * (v13 + 0.1 * v13 * v13 / derjaguin_radius(r_i, r_j));
  }
  double force(double gap, double r_i, double r_j, double bridge_volume) const {
    const double R = derjaguin_radius(r_i, r_j);
    const double f0 = -2.0 * pi * R * surface_tension * std::cos(contact_angle);
    if (gap <= 0.0)
      return f0;
    if (gap > rupture_distance(bridge_volume, r_i, r_j))
      return 0.0;
    const double s = gap * std::sqrt(R / bridge_volume);
    return f0 / (1.0 + s * (1.05 + 2.5 * s));
  }
  /// Largest |d f_c / d gap| (N/m): at contact, 1.05 |f0| sqrt(R*/V_b).
  double stiffness(double r_i, double r_j, double bridge_volume) const {
    const double R = derjaguin_radius(r_i, r_j);
    return 1.05 * 2.0 * pi * R * surface_tension * std::cos(contact_angle) *
           std::sqrt(R / bridge_volume);
  }
};

} // namespace granudrum
