// Tangential spring with history and Coulomb cap of docs/study.md §2 (Cundall-Strack): the spring
// delta_t is rotated into the current tangent plane and grown by v_t dt. In the default
// (implicit) scheme its force is applied with the dashpot by the dissipative step, which caps
// the total and rescales the spring on sliding; the explicit scheme caps it here.
#pragma once

#include "granudrum/contact/pair_geometry.hpp"
#include "granudrum/models/coulomb.hpp"

#include <cmath>

namespace granudrum {

struct LinearTangential {
  double k_t = 80.0; ///< N/m
  double mu = 0.5;   ///< Coulomb friction coefficient

  double stiffness() const { return k_t; }
  double friction() const { return mu; }
  /// Energy stored in the spring (J): k_t |delta_t|^2 / 2.
  double energy(const Vec3& spring) const { return 0.5 * k_t * norm2(spring); }

  /// Turns `spring` (m) into the current tangent plane, preserving its length, so that a contact
  /// that turns (rolling, sliding round a sphere) keeps a bounded spring, and grows it by v_t dt.
  void grow(const PairGeometry& g, Vec3& spring, double dt) const {
    const double old_len2 = norm2(spring);
    spring -= g.normal * dot(spring, g.normal);
    const double new_len2 = norm2(spring);
    if (new_len2 > 1e-12 * old_len2) {
      spring *= std::sqrt(old_len2 / new_len2);
    } else {
      spring = Vec3{}; // the old spring lay along the new normal: nothing tangential is left
    }
    spring += g.tangential_velocity() * dt; // d(delta_t)/dt = v_t
  }

  /// Grows `spring` (m) and returns the elastic tangential force on i (N), capped by Coulomb:
  /// the explicit spring. `normal_force` is the normal force the cap sees (N, >= 0).
  Vec3 spring_force(const PairGeometry& g, Vec3& spring, double normal_force, double dt) const {
    grow(g, spring, dt);
    Vec3 f = spring * (-k_t);                                     // f_t^e = -k_t delta_t
    const CoulombOutcome cap = coulomb_cap(f, mu * normal_force); // |f_t| <= mu f_n
    if (cap.sliding)
      spring *= cap.scale; // the spring stretches no further than the cap allows
    return f;
  }
};

} // namespace granudrum
