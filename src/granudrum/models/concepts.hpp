// The force-law interfaces as C++20 concepts (STYLE 2): the contact model (contact/
// contact_model.hpp) composes one law of each and is constrained by these, so a law that lacks
// a function, or returns the wrong kind of value, does not compile.
#pragma once

#include "granudrum/contact/pair_geometry.hpp"
#include "granudrum/core/vec3.hpp"

#include <concepts>

namespace granudrum {

/// Elastic normal force (N, >= 0 pushes apart) from the overlap (m), its stiffness (N/m) and
/// its stored energy (J).
template <class T>
concept NormalElasticLaw = requires(const T law, double overlap) {
  { law.force(overlap) } -> std::same_as<double>;
  { law.stiffness() } -> std::same_as<double>;
  { law.energy(overlap) } -> std::same_as<double>;
};

/// Contact dashpots (N s/m): normal and tangential coefficients of a touching pair.
template <class T>
concept DampingLaw = requires(const T law) {
  { law.normal_coefficient() } -> std::same_as<double>;
  { law.tangential_coefficient() } -> std::same_as<double>;
};

/// Tangential spring with history and Coulomb friction: grows the spring (m) held in the
/// history by the contact point's tangential motion, gives the explicit spring force on i (N,
/// capped), its stiffness (N/m), friction coefficient and stored energy (J).
template <class T>
concept TangentialLaw = requires(const T law, const PairGeometry& g, Vec3& spring,
                                 const Vec3& const_spring, double normal_force, double dt) {
  { law.grow(g, spring, dt) } -> std::same_as<void>;
  { law.spring_force(g, spring, normal_force, dt) } -> std::same_as<Vec3>;
  { law.stiffness() } -> std::same_as<double>;
  { law.friction() } -> std::same_as<double>;
  { law.energy(const_spring) } -> std::same_as<double>;
};

/// Normal lubrication of a bridge: the damping coefficient (N s/m) at a gap (m).
template <class T>
concept LubricationLaw = requires(const T law, double gap, double r) {
  { law.coefficient(gap, r, r) } -> std::same_as<double>;
};

/// Rolling resistance: whether it acts at all (false: compiled away), its stiffness (N m/rad)
/// and cap arm mu_r R_r (m) at a rolling radius (m), the turn of the stored torque (N m) into the
/// current tangent plane and its stored energy (J).
template <class T>
concept RollingLaw = requires(const T law, const PairGeometry& g, Vec3& torque,
                              const Vec3& const_torque, double rolling_radius) {
  { T::acts } -> std::convertible_to<bool>;
  { law.stiffness(rolling_radius) } -> std::same_as<double>;
  { law.cap_arm(rolling_radius) } -> std::same_as<double>;
  { law.turn(g, torque) } -> std::same_as<void>;
  { law.energy(const_torque, rolling_radius) } -> std::same_as<double>;
};

} // namespace granudrum
