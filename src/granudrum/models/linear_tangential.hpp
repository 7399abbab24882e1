// Tangential spring with history and Coulomb cap of SPEC 2 (Cundall-Strack): the spring
// delta_t is rotated into the current tangent plane, grown by v_t dt, and rescaled so that
// |k_t delta_t| <= mu f_n. The tangential dashpot gamma_t acts in the dissipative step, which
// applies the cap again to the total (spring + dashpot) tangential impulse.
#pragma once

#include "granudrum/contact/pair_geometry.hpp"

#include <cmath>

namespace granudrum {

struct LinearTangential {
  double k_t = 80.0; ///< N/m
  double mu = 0.5;   ///< Coulomb friction coefficient

  double stiffness() const { return k_t; }
  double friction() const { return mu; }

  /// Updates `spring` (m) and returns the elastic tangential force on i (N).
  /// `normal_force` is the normal force the Coulomb cap sees (N, >= 0).
  Vec3 spring_force(const PairGeometry& g, Vec3& spring, double normal_force, double dt) const {
    // Keep the stored displacement in the current tangent plane, preserving its length, so
    // that a contact that turns (rolling, sliding round a sphere) keeps a bounded spring.
    const double old_len2 = norm2(spring);
    spring -= g.normal * dot(spring, g.normal);
    const double new_len2 = norm2(spring);
    if (new_len2 > 1e-12 * old_len2) {
      spring *= std::sqrt(old_len2 / new_len2);
    } else {
      spring = Vec3{}; // the old spring lay along the new normal: nothing tangential is left
    }
    spring += g.tangential_velocity() * dt; // d(delta_t)/dt = v_t
    Vec3 f = spring * (-k_t);               // f_t^e = -k_t delta_t
    const double cap = mu * normal_force;   // Coulomb: |f_t| <= mu f_n
    const double f2 = norm2(f);
    if (f2 > cap * cap) {
      const double scale = f2 > 0.0 ? cap / std::sqrt(f2) : 0.0;
      f *= scale;
      spring *= scale; // sliding: the spring stretches no further than the cap allows
    }
    return f;
  }
};

} // namespace granudrum
