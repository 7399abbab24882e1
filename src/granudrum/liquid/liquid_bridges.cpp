// The wet-wet slots, the wet range of the neighbour list and the bridge volumes' redistribution.
#include "granudrum/liquid/liquid_bridges.hpp"

#include "granudrum/core/error.hpp"

#include <algorithm>

namespace granudrum {

void LiquidBridges::rebuild_slots(std::span<const std::uint32_t> offsets,
                                  std::span<const std::uint32_t> neighbors,
                                  std::span<const std::uint8_t> wet) {
  slots_.clear();
  if (!params_.enabled)
    return;
  for (std::size_t i = 0; i + 1 < offsets.size(); ++i) {
    if (!wet[i])
      continue;
    for (std::uint32_t k = offsets[i]; k < offsets[i + 1]; ++k) {
      if (wet[neighbors[k]])
        slots_.push_back({k, static_cast<std::uint32_t>(i), neighbors[k]});
    }
  }
  pending_ = true;
}

double LiquidBridges::wet_range(const ParticleStore& particles) const {
  if (!params_.enabled)
    return 0.0;
  if (fixed_wet_range_)
    return *fixed_wet_range_;
  // Any bridge holds at most twice the largest particle liquid in both modes: in global mode
  // the bridged particles number at most twice the bridges, in local mode V_b <= V_li + V_lj.
  double v_max = 0.0, r_min = 0.0;
  for (std::size_t i = 0; i < particles.size(); ++i) {
    if (!particles.wet()[i])
      continue;
    v_max = std::max(v_max, particles.liquid_volume()[i]);
    if (r_min == 0.0 || particles.radius()[i] < r_min)
      r_min = particles.radius()[i];
  }
  if (v_max <= 0.0)
    return 0.0;
  return rupture_distance(params_.capillary, 2.0 * v_max, r_min, r_min);
}

void LiquidBridges::redistribute(std::span<ContactState> history,
                                 std::span<const double> liquid_volume) {
  redistribute_liquid(params_.mode, slots_, history, liquid_volume, bridge_count_);
  pending_ = false;
}

LiquidBalance LiquidBridges::balance(std::span<const ContactState> history,
                                     std::span<const std::uint8_t> wet,
                                     std::span<const double> liquid_volume,
                                     std::size_t owned) const {
  LiquidBalance b;
  std::vector<std::uint8_t> bridged(wet.size(), 0);
  for (const WetSlot& w : slots_) {
    if (!history[w.slot].bridged())
      continue;
    bridged[w.i] = bridged[w.j] = 1;
    if (w.i < owned) {
      b.in_bridges += history[w.slot].bridge_volume;
      ++b.bridges;
    }
  }
  for (std::size_t k = 0; k < std::min(owned, wet.size()); ++k) {
    if (wet[k] && !bridged[k])
      b.on_particles += liquid_volume[k];
  }
  return b;
}

LiquidShare LiquidBridges::share(std::span<const ContactState> history,
                                 std::span<const double> liquid_volume, std::size_t owned) {
  LiquidShare s;
  s.bridges = count_bridges(slots_, history, liquid_volume.size(), bridge_count_, owned);
  for (std::size_t k = 0; k < owned; ++k) {
    if (bridge_count_[k] > 0)
      s.pool_m3 += liquid_volume[k];
  }
  return s;
}

void LiquidBridges::set_bridge_volume(std::span<ContactState> history, double v_b_m3) {
  set_global_bridge_volume(slots_, history, v_b_m3);
  pending_ = false;
}

void LiquidBridges::set_local_bridge_volumes(std::span<ContactState> history,
                                             std::span<const double> liquid_volume,
                                             std::span<const double> counts) {
  if (counts.size() != liquid_volume.size())
    throw Error("set_local_bridge_volumes: one bridge count per particle needed");
  granudrum::set_local_bridge_volumes(slots_, history, liquid_volume, counts);
  pending_ = false;
}

double LiquidBridges::smallest_bridge_volume(std::span<const ContactState> history,
                                             double start) const {
  double v_b = start;
  for (const WetSlot& w : slots_) {
    if (history[w.slot].bridged())
      v_b = std::min(v_b, history[w.slot].bridge_volume);
  }
  return v_b;
}

} // namespace granudrum
