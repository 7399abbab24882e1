// Brute-force O(N^2) pair search: the test oracle for VerletList.
#pragma once

#include "granudrum/neighbor/verlet_list.hpp"

#include <utility>
#include <vector>

namespace granudrum {

/// Every pair (lower id, higher id) that VerletList::build must contain, sorted.
std::vector<std::pair<ParticleId, ParticleId>> brute_force_pairs(const ParticleStore& particles,
                                                                 const NeighborRange& range);

/// The pairs of a built list as (lower id, higher id), sorted.
std::vector<std::pair<ParticleId, ParticleId>> list_pairs(const VerletList& list,
                                                          const ParticleStore& particles);

} // namespace granudrum
