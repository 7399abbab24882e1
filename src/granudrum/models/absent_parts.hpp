// The no-op laws of the parts a run may leave out (STYLE 3): no capillary bridge (a dry run), no
// lubrication (zero viscosity), no rolling resistance. A contact model composed with them
// compiles the part away instead of testing it for every pair.
#pragma once

#include "granudrum/contact/pair_geometry.hpp"
#include "granudrum/core/vec3.hpp"

namespace granudrum {

/// No liquid bridges: no pair is ever wet (a dry run, or the walls, which hold no bridge).
struct NoCapillary {
  static constexpr bool forms_bridges = false;
  double force(double /*gap*/, double /*r_i*/, double /*r_j*/, double /*volume*/) const {
    return 0.0;
  }
  double rupture_distance(double /*volume*/, double /*r_i*/, double /*r_j*/) const { return 0.0; }
  double stiffness(double /*r_i*/, double /*r_j*/, double /*volume*/) const { return 0.0; }
};

/// No viscous resistance of the bridges.
struct NoLubrication {
  double coefficient(double /*gap*/, double /*r_i*/, double /*r_j*/) const { return 0.0; }
};

/// No rolling resistance (rolling_friction = 0, the study): the contact model leaves the rolling
/// torque out at compile time, so such a run is the run without the rolling part, bit for bit.
struct NoRolling {
  static constexpr bool acts = false;
  double stiffness(double /*rolling_radius_m*/) const { return 0.0; }
  double cap_arm(double /*rolling_radius_m*/) const { return 0.0; }
  void turn(const PairGeometry& /*g*/, Vec3& /*torque*/) const {}
  double energy(const Vec3& /*torque*/, double /*rolling_radius_m*/) const { return 0.0; }
};

} // namespace granudrum
