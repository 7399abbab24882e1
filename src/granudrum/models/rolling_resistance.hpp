// Rolling resistance: the elastic-plastic spring rolling model of Ai, Chen, Rotter & Ooi (Powder
// Technol. 206 (2011) 269, type C without its dashpot; EPSD2 in LIGGGHTS), a torque spring on the
// relative spin of the two bodies capped at mu_r R_r f_n (docs/models.md, rolling resistance).
#pragma once

#include "granudrum/contact/pair_geometry.hpp"
#include "granudrum/core/vec3.hpp"

#include <cmath>

namespace granudrum {

/// The rolling radius R_r (m): R_i R_j / (R_i + R_j) for two spheres, R_i on a wall (the wall is
/// a sphere of infinite radius).
inline double rolling_radius(double radius_i, double radius_j, bool wall) {
  return wall ? radius_i : radius_i * radius_j / (radius_i + radius_j);
}

/// The spring part of Ai et al.'s model C (EPSD2): the rolling torque M_r (N m) on i, kept in
/// the history, grows by -k_r omega_r dt with the relative rolling spin omega_r = omega_i -
/// omega_j (twist along n dropped) and is capped at |M_r| <= mu_r R_r f_n. The dissipative step
/// integrates it by backward Euler (integrate/dissipative_step.cpp: apply_rolling); here are its
/// parameters, the turn of the stored torque into the current tangent plane and its energy.
struct EpsdRolling {
  static constexpr bool acts = true;
  double mu_r = 0.0; ///< rolling resistance coefficient (-)
  double k_t = 80.0; ///< N/m, the tangential stiffness the rolling stiffness follows

  /// k_r = k_t R_r^2 (N m/rad), EPSD2's choice: a rolling angle theta of the contact gives the
  /// torque of the tangential spring stretched by R_r theta at the arm R_r.
  double stiffness(double rolling_radius_m) const {
    return k_t * rolling_radius_m * rolling_radius_m;
  }
  /// The torque cap per unit normal force (m): mu_r R_r.
  double cap_arm(double rolling_radius_m) const { return mu_r * rolling_radius_m; }

  /// Turns the stored torque (N m) into the current tangent plane, keeping its length, as the
  /// tangential spring is turned: a contact that moves round a sphere keeps its torque.
  void turn(const PairGeometry& g, Vec3& torque) const {
    const double old_len2 = norm2(torque);
    if (old_len2 == 0.0)
      return;
    torque -= g.normal * dot(torque, g.normal);
    const double new_len2 = norm2(torque);
    if (new_len2 > 1e-12 * old_len2) {
      torque *= std::sqrt(old_len2 / new_len2);
    } else {
      torque = Vec3{}; // it lay along the new normal: no rolling torque is left
    }
  }

  /// Energy stored in the rolling spring (J): |M_r|^2 / (2 k_r); 0 where k_r = 0.
  double energy(const Vec3& torque, double rolling_radius_m) const {
    const double k_r = stiffness(rolling_radius_m);
    return k_r > 0.0 ? 0.5 * norm2(torque) / k_r : 0.0;
  }
};

} // namespace granudrum
