// The force-law interfaces as C++20 concepts: the pair loop is written once against these,
// and each law is a small value type with pure functions (STYLE conventions 1, 2, 6).
#pragma once

#include "granudrum/contact/contact_state.hpp"
#include "granudrum/contact/pair_geometry.hpp"

#include <concepts>

namespace granudrum {

/// Elastic normal force magnitude (N, >= 0 pushes apart) from the overlap (m).
template <class T>
concept NormalElasticLaw = requires(const T law, double overlap) {
  { law.force(overlap) } -> std::convertible_to<double>;
  { law.stiffness() } -> std::convertible_to<double>;
};

/// Tangential spring with Coulomb cap: updates the spring held in the history and returns the
/// elastic tangential force on i (N). The damping part is applied by the dissipative step.
template <class T>
concept TangentialLaw = requires(const T law, const PairGeometry& g, Vec3& spring,
                                 double normal_force, double dt) {
  { law.spring_force(g, spring, normal_force, dt) } -> std::same_as<Vec3>;
  { law.stiffness() } -> std::convertible_to<double>;
  { law.friction() } -> std::convertible_to<double>;
};

} // namespace granudrum
