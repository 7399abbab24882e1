// History records that travel between ranks with their particle: a pair's history (ContactState
// and ContactSweepState) keyed by the two global ids, a facet contact's keyed by (particle id,
// wall, facet).
#pragma once

#include "granudrum/contact/contact_state.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <cstdint>

namespace granudrum {

/// The history of the pair (owner, other). The owner is the particle that owns the pair in the
/// half list (VerletList::owns: larger radius, ties by the larger id), so the record's
/// orientation (the tangential spring as seen from the owner) never changes, and the record
/// lives on the rank that owns that particle. A bridge's liquid is counted there only.
struct PairHistoryRecord {
  ParticleId owner = invalid_particle_id;
  ParticleId other = invalid_particle_id;
  ContactState state;
  ContactSweepState sweep;
};

/// The history of a particle's contact with one facet of one wall; it lives with the particle.
struct WallHistoryRecord {
  ParticleId particle = invalid_particle_id;
  std::uint32_t wall = 0;
  std::uint32_t facet = 0;
  ContactState state;
  ContactSweepState sweep;
};

} // namespace granudrum
