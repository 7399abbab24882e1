// LocalDomain: what one rank holds (its owned particles, then the ghosts of its halo, and the
// history records of the pairs and facet contacts its particles own), and the MPI-free halves of
// migration and ghost exchange: choosing, packing, removing and appending particles.
#pragma once

#include "granudrum/contact/history_record.hpp"
#include "granudrum/core/binary_io.hpp"
#include "granudrum/parallel/slab_decomposition.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <cstddef>
#include <span>
#include <string_view>
#include <vector>

namespace granudrum {

/// Storage: particles()[0, owned()) are owned here; particles()[owned(), size()) are ghosts,
/// first those from rank - 1, then those from rank + 1. Ghosts carry no history: a pair's
/// record lives with the particle that owns the pair (VerletList::owns), on that particle's rank.
///
/// The buffers written here are what the MPI layer (parallel/mpi/slab_exchange.hpp) moves
/// between neighbour ranks; an empty buffer means nothing to send and is read as nothing.
class LocalDomain {
public:
  LocalDomain() = default;
  /// Particles all owned here, with the records of the pairs they own and of their facet
  /// contacts; an Error for a record whose particle is not in `particles`, or a pair record
  /// whose two particles are both here and whose owner does not own the pair.
  explicit LocalDomain(ParticleStore particles, std::vector<PairHistoryRecord> pair_history = {},
                       std::vector<WallHistoryRecord> wall_history = {});

  const ParticleStore& particles() const { return particles_; }
  /// Mutable access for the engine (positions, velocities, ...). Adding or removing particles
  /// here breaks the owned/ghost split: use the migration calls.
  ParticleStore& particles() { return particles_; }
  std::size_t owned() const { return owned_; }
  std::size_t ghosts() const { return particles_.size() - owned_; }
  std::size_t ghosts_from_below() const { return ghost_ids_below_.size(); }
  std::size_t ghosts_from_above() const { return ghost_ids_above_.size(); }
  const std::vector<PairHistoryRecord>& pair_history() const { return pair_history_; }
  std::vector<PairHistoryRecord>& pair_history() { return pair_history_; }
  const std::vector<WallHistoryRecord>& wall_history() const { return wall_history_; }
  std::vector<WallHistoryRecord>& wall_history() { return wall_history_; }

  /// Liquid held here (m^3): the owned particles' liquid_volume plus the volume of each bridge
  /// whose record is here, so that over all ranks every bridge counts exactly once.
  double liquid_volume_m3() const;

  /// Removes the ghosts (and forgets the ghost lists).
  void drop_ghosts();

  // Migration: pack_emigrants on every rank, the buffers to the neighbours, unpack_immigrants.
  /// Drops the ghosts, writes into `below` (`above`) a migration buffer holding every owned
  /// particle whose owner rank under `slabs` is below (above) `rank`, each with its history
  /// records, and removes them here; the particles that stay keep their order. Returns the
  /// number sent. An Error, before anything is removed, for a record whose particle is not
  /// owned here; a SimulationError for a position that is not finite.
  std::size_t pack_emigrants(const SlabDecomposition& slabs, int rank, BinaryWriter& below,
                             BinaryWriter& above);
  /// Appends the particles of a migration buffer as owned (after those already owned; ghosts
  /// are dropped first), with their records. An Error for a malformed buffer, a duplicate id or
  /// a record whose particle the buffer does not carry; nothing is added then.
  std::size_t unpack_immigrants(std::string_view bytes);
  /// Owned particles whose owner rank under `slabs` is not `rank` (a particle that moved more
  /// than one slab needs one more migration pass through the ranks between).
  std::size_t misplaced(const SlabDecomposition& slabs, int rank) const;

  // Ghosts: pack_ghosts, the buffers to the neighbours, unpack_ghosts; then every step
  // pack_ghost_update, the buffers, unpack_ghost_update.
  /// Drops the ghosts and writes into `below` (`above`) a ghost buffer of the owned particles
  /// inside the halo of rank - 1 (rank + 1), remembering the two lists for the updates. Every
  /// owned particle must lie in `rank`'s slab (migrate first): an Error otherwise.
  void pack_ghosts(const SlabDecomposition& slabs, int rank, BinaryWriter& below,
                   BinaryWriter& above);
  /// Appends the ghosts received from rank - 1, then those from rank + 1. An Error for a
  /// malformed buffer or an id already here; no ghost is added then.
  void unpack_ghosts(std::string_view from_below, std::string_view from_above);
  /// Position, velocity and angular velocity of the particles sent by the last pack_ghosts, in
  /// the same order. An Error when one of them is no longer owned here.
  void pack_ghost_update(BinaryWriter& below, BinaryWriter& above) const;
  /// Writes the updates into the ghosts received by the last unpack_ghosts. An Error for a
  /// malformed buffer or one that does not match the ghost list.
  void unpack_ghost_update(std::string_view from_below, std::string_view from_above);
  /// Velocity and angular velocity only, in the same way (after the owners' second half-kick).
  void pack_ghost_velocities(BinaryWriter& below, BinaryWriter& above) const;
  void unpack_ghost_velocities(std::string_view from_below, std::string_view from_above);
  /// One value per particle sent by the last pack_ghosts, taken from `values` by storage index.
  void pack_ghost_values(std::span<const double> values, BinaryWriter& below,
                         BinaryWriter& above) const;
  /// Writes the received values into `values` at the ghosts' storage indices.
  void unpack_ghost_values(std::string_view from_below, std::string_view from_above,
                           std::span<double> values) const;

  // History of the pairs a ghost owns (after the ghost exchange, at each rebuild): a rank needs
  // the history of a pair of its own particle and a ghost that owns the pair, which lives with
  // the ghost's owner rank.
  /// The records of pair_history() whose owner was sent by the last pack_ghosts, to the same
  /// neighbours.
  void pack_ghost_records(BinaryWriter& below, BinaryWriter& above) const;
  /// Replaces ghost_pair_history() with the received records. An Error for a malformed buffer
  /// or a record whose owner is not a ghost here; nothing is kept then.
  void unpack_ghost_records(std::string_view from_below, std::string_view from_above);
  /// Records owned by the ghosts (copies; the owner rank keeps the original). Cleared with
  /// the ghosts.
  const std::vector<PairHistoryRecord>& ghost_pair_history() const { return ghost_pair_history_; }

private:
  // The three parts of pack_emigrants.
  /// Each owned particle's and record's destination rank (destination_, pair_destination_,
  /// wall_destination_) after every check; returns how many particles leave.
  std::size_t emigrant_destinations(const SlabDecomposition& slabs, int rank);
  /// The migration buffer of the particles (and their records) bound below or above `rank`.
  void write_emigrants(BinaryWriter& out, int rank, bool to_below) const;
  /// Keeps the particles and records staying on `rank`, in their order.
  void remove_emigrants(int rank);
  void append_ghosts(std::string_view bytes, std::vector<ParticleId>& ids);
  void pack_ghost_list(std::span<const ParticleId> ids, BinaryWriter& out) const;
  void apply_ghost_update(std::string_view bytes, std::span<const ParticleId> ids);
  void apply_ghost_velocities(std::string_view bytes, std::span<const ParticleId> ids);
  void apply_ghost_values(std::string_view bytes, std::span<const ParticleId> ids,
                          std::span<double> values) const;
  void append_ghost_records(std::string_view bytes);
  /// The storage index of each id sent by the last pack_ghosts; an Error when one of them is no
  /// longer owned here.
  std::size_t sent_index(ParticleId id) const;

  ParticleStore particles_;
  std::size_t owned_ = 0;
  std::vector<PairHistoryRecord> pair_history_;
  std::vector<WallHistoryRecord> wall_history_;
  // Ghost lists: ids of the owned particles sent to each neighbour, and of the ghosts received
  // from each, in buffer order (ids, so that a reordering of the storage keeps them valid).
  std::vector<ParticleId> sent_ids_below_, sent_ids_above_;
  std::vector<ParticleId> ghost_ids_below_, ghost_ids_above_;
  std::vector<PairHistoryRecord> ghost_pair_history_;
  // Scratch kept between calls: destination rank per owned particle and per record, new order.
  std::vector<int> destination_, pair_destination_, wall_destination_;
  std::vector<std::size_t> order_;
  mutable std::vector<std::uint8_t> sent_to_; ///< scratch: bit 1 sent below, bit 2 sent above
};

} // namespace granudrum
