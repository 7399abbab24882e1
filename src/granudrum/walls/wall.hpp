// Wall: a rigid facet mesh with its prescribed motion and its facet grid in the body frame.
#pragma once

#include "granudrum/walls/facet_grid.hpp"
#include "granudrum/walls/facet_mesh.hpp"
#include "granudrum/walls/rigid_motion.hpp"

#include <string>

namespace granudrum {

struct Wall {
  std::string name;
  FacetMesh mesh; ///< in the body frame
  RigidRotation motion;
  FacetGrid grid; ///< built by the simulation once the particle sizes are known
  double grid_margin = 0.0;
  /// Largest distance of the mesh from the rotation axis (m): bounds how far a wall point moves
  /// for a given rotation, which the neighbour rebuild criterion needs.
  double reach_from_axis = 0.0;
};

} // namespace granudrum
