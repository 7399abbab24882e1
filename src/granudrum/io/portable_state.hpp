// PortableState: a run's state that does not depend on how it is split over processes, ranks or
// threads (particles, contact and bridge history keyed by ids, clock), for checkpoints that
// restart on another number of ranks (docs/mpi.md, docs/outputs.md).
#pragma once

#include "granudrum/contact/history_record.hpp"
#include "granudrum/core/binary_io.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <cstdint>
#include <vector>

namespace granudrum {

/// Time, step count, wall angles and counters of a run: what a Simulation holds besides its
/// particles and history.
struct RunClock {
  double time_s = 0.0;
  std::uint64_t step = 0;
  std::vector<double> wall_angles_rad; ///< one per wall, in the order they were added
  std::uint64_t bridges_formed = 0, bridges_ruptured = 0;
};

/// Every field of every particle (forces and torques of the last step included, which the next
/// step's first half-kick uses), the active history of every pair (once, by its owner particle)
/// and of every facet contact, and the clock. Built by Simulation::export_state (one process)
/// or DistributedSimulation::export_state (gathered on rank 0); Simulation::restore and the
/// DistributedSimulation constructor continue from it.
struct PortableState {
  RunClock clock;
  ParticleStore particles;
  std::vector<PairHistoryRecord> pairs;
  std::vector<WallHistoryRecord> walls;
  /// The slab cuts of the distributed run that saved it (m; empty for one process): a run
  /// resumed on the same number of ranks starts from the same decomposition.
  std::vector<double> cuts_m;

  /// The canonical order: particles by id, pair records by (owner, other), facet records by
  /// (particle, wall, facet). Two states of the same run in this order are the same bytes.
  void sort();
  /// Magic "GDPS", version, clock, particles, records (little-endian, binary_io).
  void save(BinaryWriter& out) const;
  /// Reads and checks a state (magic, version, counts, records of known particles whose owner
  /// owns the pair, no duplicates); an Error naming the offset otherwise.
  static PortableState load(BinaryReader& in);
  /// Whether the next bytes of `in` are a portable state (its magic), without reading them.
  static bool next_is_portable(const BinaryReader& in);
};

} // namespace granudrum
