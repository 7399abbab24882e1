// The Coulomb cap of docs/study.md §2 (Cundall & Strack 1979), written once: the tangential force
// (or impulse) of a contact is limited to mu times its normal force (or impulse).
#pragma once

#include "granudrum/core/vec3.hpp"

#include <cmath>

namespace granudrum {

/// What the cap did: whether the contact slides, and the factor the tangential part was scaled by
/// (1 when it sticks).
struct CoulombOutcome {
  bool sliding = false;
  double scale = 1.0;
};

/// |f_t| <= mu f_n: scales `tangential` (N, or N s for an impulse) back onto the cone of radius
/// `cap` (= mu f_n, >= 0) where it lies outside.
inline CoulombOutcome coulomb_cap(Vec3& tangential, double cap) {
  const double t2 = norm2(tangential);
  if (t2 <= cap * cap)
    return {}; // sticks
  const double scale = cap / std::sqrt(t2);
  tangential *= scale;
  return {true, scale};
}

} // namespace granudrum
