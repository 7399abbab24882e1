// The capillary-law interface: a third law is one small struct satisfying this concept plus
// one entry in the table of liquid/liquid_model.hpp.
#pragma once

#include <concepts>

namespace granudrum {

template <class T>
concept CapillaryForceLaw = requires(const T law, double gap, double r, double v) {
  { law.force(gap, r, r, v) } -> std::convertible_to<double>;
  { law.rupture_distance(v, r, r) } -> std::convertible_to<double>;
  { law.stiffness(r, r, v) } -> std::convertible_to<double>;
};

} // namespace granudrum
