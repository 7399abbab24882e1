// Bridge volume redistribution and the liquid balance.
#include "granudrum/liquid/bridge_liquid.hpp"

namespace granudrum {

void redistribute_liquid(LiquidMode mode, std::span<const WetSlot> wet_slots, std::span<ContactState> history,
                         std::span<const double> liquid_volume, std::vector<std::uint32_t>& bridge_count) {
  bridge_count.assign(liquid_volume.size(), 0);
  std::size_t bridges = 0;
  for (const WetSlot& w : wet_slots) {
    if (!history[w.slot].bridged()) continue;
    ++bridge_count[w.i];
    ++bridge_count[w.j];
    ++bridges;
  }
  if (bridges == 0) return;
  if (mode == LiquidMode::Global) {
    double pool = 0.0; // liquid of every wet particle that holds at least one bridge
    for (std::size_t k = 0; k < liquid_volume.size(); ++k) {
      if (bridge_count[k] > 0) pool += liquid_volume[k];
    }
    const double v_b = pool / static_cast<double>(bridges);
    for (const WetSlot& w : wet_slots) {
      if (history[w.slot].bridged()) history[w.slot].bridge_volume = v_b;
    }
    return;
  }
  for (const WetSlot& w : wet_slots) { // V_b = V_li/n_i + V_lj/n_j
    ContactState& h = history[w.slot];
    if (h.bridged()) h.bridge_volume = liquid_volume[w.i] / bridge_count[w.i] + liquid_volume[w.j] / bridge_count[w.j];
  }
}

LiquidBalance liquid_balance(std::span<const WetSlot> wet_slots, std::span<const ContactState> history,
                             std::span<const std::uint8_t> wet, std::span<const double> liquid_volume) {
  LiquidBalance b;
  std::vector<std::uint8_t> bridged(wet.size(), 0);
  for (const WetSlot& w : wet_slots) {
    if (!history[w.slot].bridged()) continue;
    b.in_bridges += history[w.slot].bridge_volume;
    ++b.bridges;
    bridged[w.i] = bridged[w.j] = 1;
  }
  for (std::size_t k = 0; k < wet.size(); ++k) {
    if (wet[k] && !bridged[k]) b.on_particles += liquid_volume[k];
  }
  return b;
}

} // namespace granudrum
