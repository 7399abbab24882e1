// Small scenes shared by the validation tests: flat facet walls (a square, a closed box),
// sphere masses, and look-ups of a pair's or a facet contact's history slot.
#pragma once

#include "granudrum/core/constants.hpp"
#include "granudrum/core/vec3.hpp"
#include "granudrum/sim/simulation.hpp"
#include "granudrum/walls/facet_mesh.hpp"
#include "granudrum/walls/wall.hpp"

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <utility>

namespace granudrum::testing {

/// m = rho 4/3 pi R^3 (docs/study.md §1).
inline double sphere_mass(double radius, double density) {
  return density * 4.0 / 3.0 * pi * radius * radius * radius;
}

/// The square [x0, x1] x [z0, z1] in the plane y = y0, normal +y (wound counter-clockwise seen
/// from +y).
inline std::array<Vec3, 4> square_y(double x0, double x1, double z0, double z1, double y0 = 0.0) {
  return {Vec3{x0, y0, z0}, Vec3{x0, y0, z1}, Vec3{x1, y0, z1}, Vec3{x1, y0, z0}};
}

/// One square facet [-half, half]^2 in the plane y = 0, normal +y.
inline FacetMesh floor_mesh(double half) {
  FacetMesh mesh;
  mesh.add_polygon(square_y(-half, half, -half, half));
  return mesh;
}

/// The six inner faces of the box [lo, hi], normals pointing into the box.
inline FacetMesh box_mesh(const Vec3& lo, const Vec3& hi) {
  FacetMesh mesh;
  const auto add = [&mesh](std::array<Vec3, 4> v) { mesh.add_polygon(v); };
  // floor (normal +y) and ceiling (normal -y)
  add({Vec3{lo.x, lo.y, lo.z}, Vec3{lo.x, lo.y, hi.z}, Vec3{hi.x, lo.y, hi.z},
       Vec3{hi.x, lo.y, lo.z}});
  add({Vec3{lo.x, hi.y, lo.z}, Vec3{hi.x, hi.y, lo.z}, Vec3{hi.x, hi.y, hi.z},
       Vec3{lo.x, hi.y, hi.z}});
  // x = lo.x (normal +x) and x = hi.x (normal -x)
  add({Vec3{lo.x, lo.y, lo.z}, Vec3{lo.x, hi.y, lo.z}, Vec3{lo.x, hi.y, hi.z},
       Vec3{lo.x, lo.y, hi.z}});
  add({Vec3{hi.x, lo.y, lo.z}, Vec3{hi.x, lo.y, hi.z}, Vec3{hi.x, hi.y, hi.z},
       Vec3{hi.x, hi.y, lo.z}});
  // z = lo.z (normal +z) and z = hi.z (normal -z)
  add({Vec3{lo.x, lo.y, lo.z}, Vec3{hi.x, lo.y, lo.z}, Vec3{hi.x, hi.y, lo.z},
       Vec3{lo.x, hi.y, lo.z}});
  add({Vec3{lo.x, lo.y, hi.z}, Vec3{lo.x, hi.y, hi.z}, Vec3{hi.x, hi.y, hi.z},
       Vec3{hi.x, lo.y, hi.z}});
  return mesh;
}

/// A wall at rest (or turning with `motion`) made of `mesh`.
inline Wall make_wall(FacetMesh mesh, std::string name = "wall", RigidRotation motion = {}) {
  Wall w;
  w.name = std::move(name);
  w.mesh = std::move(mesh);
  w.motion = motion;
  return w;
}

/// The slot of the pair (a, b), given by particle ids, in Simulation::pair_history(), or
/// nothing when the pair is not in the neighbour list.
inline std::optional<std::size_t> pair_slot(const Simulation& sim, ParticleId a, ParticleId b) {
  const ParticleStore& p = sim.particles();
  const VerletList& list = sim.neighbor_list();
  const std::size_t ia = p.index_of(a), ib = p.index_of(b);
  if (ia >= p.size() || ib >= p.size() || list.rows() != p.size())
    return std::nullopt;
  for (const auto& [owner, other] : {std::pair{ia, ib}, std::pair{ib, ia}}) {
    const auto offsets = list.offsets();
    const auto nbr = list.neighbors();
    for (std::uint32_t s = offsets[owner]; s < offsets[owner + 1]; ++s) {
      if (nbr[s] == other)
        return s;
    }
  }
  return std::nullopt;
}

/// The slot of the contact of particle `id` with facet `facet` of wall `wall` in
/// Simulation::wall_history(), or nothing when that facet is not in the particle's wall list.
inline std::optional<std::size_t> wall_slot(const Simulation& sim, ParticleId id,
                                            std::uint32_t wall, std::uint32_t facet) {
  const std::size_t i = sim.particles().index_of(id);
  const auto offsets = sim.wall_offsets();
  if (i + 1 >= offsets.size())
    return std::nullopt;
  for (std::uint32_t s = offsets[i]; s < offsets[i + 1]; ++s) {
    if (sim.wall_slots()[s].wall == wall && sim.wall_slots()[s].facet == facet)
      return s;
  }
  return std::nullopt;
}

} // namespace granudrum::testing
