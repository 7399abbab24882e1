// Bridge volume redistribution and the liquid balance.
#include "granudrum/liquid/bridge_liquid.hpp"

namespace granudrum {

std::size_t count_bridges(std::span<const WetSlot> wet_slots, std::span<const ContactState> history,
                          std::size_t particle_count, std::vector<std::uint32_t>& bridge_count,
                          std::size_t owner_limit) {
  bridge_count.assign(particle_count, 0);
  std::size_t bridges = 0;
  for (const WetSlot& w : wet_slots) {
    if (!history[w.slot].bridged())
      continue;
    ++bridge_count[w.i];
    ++bridge_count[w.j];
    if (w.i < owner_limit)
      ++bridges;
  }
  return bridges;
}

void set_global_bridge_volume(std::span<const WetSlot> wet_slots, std::span<ContactState> history,
                              double v_b_m3) {
  for (const WetSlot& w : wet_slots) {
    if (history[w.slot].bridged())
      history[w.slot].bridge_volume = v_b_m3;
  }
}

void redistribute_liquid(LiquidMode mode, std::span<const WetSlot> wet_slots,
                         std::span<ContactState> history, std::span<const double> liquid_volume,
                         std::vector<std::uint32_t>& bridge_count) {
  const std::size_t bridges = count_bridges(wet_slots, history, liquid_volume.size(), bridge_count);
  if (bridges == 0)
    return;
  if (mode == LiquidMode::Global) {
    double pool = 0.0; // liquid of every wet particle that holds at least one bridge
    for (std::size_t k = 0; k < liquid_volume.size(); ++k) {
      if (bridge_count[k] > 0)
        pool += liquid_volume[k];
    }
    set_global_bridge_volume(wet_slots, history, pool / static_cast<double>(bridges));
    return;
  }
  set_local_bridge_volumes(wet_slots, history, liquid_volume,
                           std::span<const std::uint32_t>(bridge_count));
}

LiquidBalance liquid_balance(std::span<const WetSlot> wet_slots,
                             std::span<const ContactState> history,
                             std::span<const std::uint8_t> wet,
                             std::span<const double> liquid_volume) {
  LiquidBalance b;
  std::vector<std::uint8_t> bridged(wet.size(), 0);
  for (const WetSlot& w : wet_slots) {
    if (!history[w.slot].bridged())
      continue;
    b.in_bridges += history[w.slot].bridge_volume;
    ++b.bridges;
    bridged[w.i] = bridged[w.j] = 1;
  }
  for (std::size_t k = 0; k < wet.size(); ++k) {
    if (wet[k] && !bridged[k])
      b.on_particles += liquid_volume[k];
  }
  return b;
}

} // namespace granudrum
