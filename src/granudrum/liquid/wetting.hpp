// Wetting of the settled bed (docs/study.md §7): the probe at the bed's centre of mass that holds
// exactly N_g0 particle centres becomes the seed granule; N_w - N_g0 further particles drawn at
// random (seeded) among the particles that do not touch the granule become free wet particles. Wet
// particles carry V_l = w V_g.
#pragma once

#include "granudrum/core/rng.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <cstdint>
#include <vector>

namespace granudrum {

struct WettingResult {
  std::vector<ParticleId> granule;  ///< the N_g0 probe particles, nearest the centre first
  std::vector<ParticleId> free_wet; ///< the N_w - N_g0 others
  double probe_radius_m = 0.0;      ///< radius holding exactly the granule's centres
  double total_liquid_m3 = 0.0;
};

/// Wets the particles in place. Same particles (ids, positions) + same seed = same wet set.
/// Throws Error when N_g0 > N_w or N_w exceeds the particle count.
WettingResult wet_particles(ParticleStore& particles, std::size_t n_granule, std::size_t n_wet,
                            double liquid_content, std::uint64_t seed);

} // namespace granudrum
