// Normal lubrication force of a liquid bridge (docs/study.md §3): f_vis = 3/2 pi R^2 eta v_n/(gap +
// d0) for gap > 0 and 3/2 pi R^2 eta v_n/d0 in contact, R = sqrt(R_i R_j), d0 the asperity size. It
// resists approach and separation alike; being dissipative it is integrated by the exact pairwise
// step (integrate/dissipative_step), which receives the coefficient below.
#pragma once

#include "granudrum/core/constants.hpp"

#include <algorithm>

namespace granudrum {

struct NormalLubrication {
  double viscosity = 1e-3; ///< eta (Pa s)
  double asperity = 5e-9;  ///< delta_n0 (m)

  /// Damping coefficient c(gap) = 3/2 pi R^2 eta / (max(gap, 0) + delta_n0) (N s/m).
  double coefficient(double gap, double r_i, double r_j) const {
    return 1.5 * pi * r_i * r_j * viscosity / (std::max(gap, 0.0) + asperity);
  }
};

} // namespace granudrum
