// Liquid parameters of a run and the table from configuration keyword to capillary law
// (STYLE 4: chosen once, outside the hot loop, as a std::variant).
#pragma once

#include "granudrum/models/capillary_richefeu.hpp"
#include "granudrum/models/capillary_willett.hpp"
#include "granudrum/models/concepts_capillary.hpp"
#include "granudrum/models/lubrication.hpp"

#include <cstdint>
#include <variant>

namespace granudrum {

static_assert(CapillaryForceLaw<RichefeuCapillary>);
static_assert(CapillaryForceLaw<WillettCapillary>);

using CapillaryModel = std::variant<RichefeuCapillary, WillettCapillary>;

/// How the liquid of the bridged particles is shared among the bridges (docs/study.md §3).
enum class LiquidMode : std::uint8_t {
  Global, ///< V_b = liquid of all bridged wet particles / number of bridges (the study)
  Local,  ///< V_b = V_li/n_i + V_lj/n_j
};

struct LiquidParameters {
  bool enabled = false; ///< off: no bridge ever forms (dry run)
  CapillaryModel capillary = RichefeuCapillary{};
  NormalLubrication lubrication{};
  LiquidMode mode = LiquidMode::Global;
  /// Whether the Coulomb cap sees f_n + |f_c| instead of f_n (default: it does not).
  bool coulomb_includes_capillary = false;
};

/// Rupture distance of the law for a bridge of the given volume between radii r_i, r_j.
inline double rupture_distance(const CapillaryModel& law, double volume, double r_i, double r_j) {
  return std::visit([&](const auto& l) { return l.rupture_distance(volume, r_i, r_j); }, law);
}

} // namespace granudrum
