// The capillary-law interface: a third law is one small struct satisfying this concept plus
// one entry in the table of liquid/liquid_model.hpp. `forms_bridges` is false only for the
// no-op law of a dry run (models/absent_parts.hpp).
#pragma once

#include <concepts>

namespace granudrum {

template <class T>
concept CapillaryForceLaw = requires(const T law, double gap, double r, double v) {
  { T::forms_bridges } -> std::convertible_to<bool>;
  { law.force(gap, r, r, v) } -> std::same_as<double>;
  { law.rupture_distance(v, r, r) } -> std::same_as<double>;
  { law.stiffness(r, r, v) } -> std::same_as<double>;
};

} // namespace granudrum
