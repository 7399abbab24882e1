// Bridge volumes and liquid conservation (docs/study.md §3): each wet particle owns V_l = w V_g;
// the liquid of the particles that hold bridges is shared among their bridges (global or local
// mode), recomputed whenever a bridge forms or breaks, so that the liquid in bridges plus the
// liquid on unbridged wet particles always equals the initial total.
#pragma once

#include "granudrum/contact/contact_state.hpp"
#include "granudrum/liquid/liquid_model.hpp"

#include <cstdint>
#include <span>
#include <vector>

namespace granudrum {

/// A wet-wet slot of the neighbour list.
struct WetSlot {
  std::uint32_t slot = 0, i = 0, j = 0;
};

struct LiquidBalance {
  double in_bridges = 0.0;   ///< m^3, sum of V_b
  double on_particles = 0.0; ///< m^3, liquid of wet particles without a bridge
  std::size_t bridges = 0;
  double total() const { return in_bridges + on_particles; }
};

/// The pieces of the redistribution, also used rank by rank in a distributed run (docs/mpi.md).
/// Counts each particle's bridges into `bridge_count` (resized to the particles); returns the
/// number of bridges whose first particle (the pair's owner, WetSlot::i) is below `owner_limit`.
std::size_t count_bridges(std::span<const WetSlot> wet_slots, std::span<const ContactState> history,
                          std::size_t particle_count, std::vector<std::uint32_t>& bridge_count,
                          std::size_t owner_limit = static_cast<std::size_t>(-1));
/// Global mode: every active bridge gets V_b = v_b_m3.
void set_global_bridge_volume(std::span<const WetSlot> wet_slots, std::span<ContactState> history,
                              double v_b_m3);
/// Local mode: V_b = V_li/n_i + V_lj/n_j with each particle's bridge count n (any number type).
template <class Count>
void set_local_bridge_volumes(std::span<const WetSlot> wet_slots, std::span<ContactState> history,
                              std::span<const double> liquid_volume,
                              std::span<const Count> bridge_count) {
  for (const WetSlot& w : wet_slots) { // V_b = V_li/n_i + V_lj/n_j
    ContactState& h = history[w.slot];
    if (h.bridged())
      h.bridge_volume = liquid_volume[w.i] / static_cast<double>(bridge_count[w.i]) +
                        liquid_volume[w.j] / static_cast<double>(bridge_count[w.j]);
  }
}

/// Recomputes V_b of every active bridge. `bridge_count` is scratch of the particles' size.
void redistribute_liquid(LiquidMode mode, std::span<const WetSlot> wet_slots,
                         std::span<ContactState> history, std::span<const double> liquid_volume,
                         std::vector<std::uint32_t>& bridge_count);

/// Where the liquid is now.
LiquidBalance liquid_balance(std::span<const WetSlot> wet_slots,
                             std::span<const ContactState> history,
                             std::span<const std::uint8_t> wet,
                             std::span<const double> liquid_volume);

} // namespace granudrum
