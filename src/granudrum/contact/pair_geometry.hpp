// PairGeometry: what a force law sees of a particle pair or a particle-wall pair — the normal,
// the gap, the branch vectors and the relative velocity at the contact point.
#pragma once

#include "granudrum/core/vec3.hpp"

namespace granudrum {

struct PairGeometry {
  Vec3 normal{};           ///< n_ij, unit, from j (or the wall) to i (docs/study.md §1)
  double gap = 0.0;        ///< delta_n = |r_i - r_j| - (R_i + R_j) (m); < 0 in contact
  double radius_i = 0.0;   ///< R_i (m)
  double radius_j = 0.0;   ///< R_j (m); a wall counts as infinite (see is_wall)
  double branch_i = 0.0;   ///< |c_i| (m): distance from the centre of i to the contact point
  double branch_j = 0.0;   ///< |c_j| (m); 0 for a wall
  Vec3 contact_velocity{}; ///< velocity of i's material point minus j's at the contact point (m/s)
  bool is_wall = false;

  double overlap() const { return gap < 0.0 ? -gap : 0.0; }
  /// Normal approach speed v_n (> 0 when the gap closes).
  double approach_speed() const { return -dot(contact_velocity, normal); }
  Vec3 tangential_velocity() const {
    return contact_velocity - normal * dot(contact_velocity, normal);
  }
};

} // namespace granudrum
