// ContactLists: the pairs and facet contacts a step looks at (the Verlet list, the particle-facet
// list) with the history of each slot, the periodic spatial sort and the one history remap.
#pragma once

#include "granudrum/contact/contact_table.hpp"
#include "granudrum/contact/history_record.hpp"
#include "granudrum/neighbor/verlet_list.hpp"
#include "granudrum/particles/particle_store.hpp"
#include "granudrum/walls/wall.hpp"

#include <cstdint>
#include <span>
#include <vector>

namespace granudrum {

/// A particle-facet slot of the wall list.
struct WallSlot {
  std::uint32_t wall = 0;
  std::uint32_t facet = 0;
};

/// What a rebuild needs of the run.
struct ListSettings {
  double skin_m = 0.0;
  double wet_range_m = 0.0; ///< largest gap of a wet-wet pair kept beyond contact
  /// Re-sort the storage spatially every this many builds (0 = never).
  unsigned sort_every_rebuilds = 0;
  int threads = 1;
  /// Particles [0, owned) are owned; ghosts have no facet slots and no ghost-ghost pairs.
  std::size_t owned = 0;
  double time_s = 0.0; ///< the run's time, from which the walls' displacement is measured
};

/// Builds the facet grids of the walls (once, or again when a larger particle needs a wider
/// margin) for particles of `particles` within `skin_m`.
void ensure_wall_grids(std::vector<Wall>& walls, const ParticleStore& particles, double skin_m);

class ContactLists {
public:
  /// Rebuilds both lists of the current particles (sorting them first when due); the history
  /// follows each active pair and facet contact by particle id.
  void rebuild(ParticleStore& particles, std::vector<Wall>& walls, const ListSettings& settings);
  /// Rebuilds both lists and puts the history back from records (those of the pairs owned here,
  /// those the ghosts own, the owned particles' facet contacts); records of slots not in the new
  /// lists are dropped. The history of the old lists is not kept.
  void rebuild_from(ParticleStore& particles, std::vector<Wall>& walls,
                    const ListSettings& settings, std::span<const PairHistoryRecord> pairs,
                    std::span<const PairHistoryRecord> ghost_pairs,
                    std::span<const WallHistoryRecord> walls_history);
  /// The active history of rows [0, rows) keyed by `ids` (by storage index); `pairs` and `walls`
  /// are replaced.
  void collect_history(std::span<const ParticleId> ids, std::size_t rows,
                       std::vector<PairHistoryRecord>& pairs,
                       std::vector<WallHistoryRecord>& walls) const;

  /// Forces a rebuild before the next force evaluation.
  void invalidate() { valid_ = false; }
  bool valid() const { return valid_; }
  /// Whether the lists must be rebuilt for `particle_count` particles whose largest displacement
  /// since the build is `max_displacement_m`, the walls having turned until `time_s`.
  bool needs_rebuild(std::size_t particle_count, double max_displacement_m,
                     const std::vector<Wall>& walls, double time_s) const;

  const VerletList& neighbor_list() const { return list_; }
  ContactTable& pair_history() { return pair_history_; }
  const ContactTable& pair_history() const { return pair_history_; }
  ContactTable& wall_history() { return wall_history_; }
  const ContactTable& wall_history() const { return wall_history_; }
  std::span<const std::uint32_t> wall_offsets() const { return wall_offsets_; }
  std::span<const WallSlot> wall_slots() const { return wall_slots_; }
  double wall_build_time() const { return wall_build_time_; }
  std::uint64_t sorts() const { return sorts_; }

  /// Takes the lists of a checkpoint (io/simulation_state, which checks them); `valid` as saved.
  void adopt(VerletList list, ContactTable pair_history, std::vector<std::uint32_t> wall_offsets,
             std::vector<WallSlot> wall_slots, ContactTable wall_history, double wall_build_time,
             std::uint64_t sorts, bool valid);

private:
  /// Sorts if due, builds both lists with an empty history.
  void build(ParticleStore& particles, std::vector<Wall>& walls, const ListSettings& settings);
  void build_wall_list(const ParticleStore& particles, std::vector<Wall>& walls,
                       const ListSettings& settings);
  /// The one remap: each record into the slot of its pair (or facet contact) in the new lists.
  void place(const ParticleStore& particles, const ListSettings& settings,
             std::span<const PairHistoryRecord> pairs, std::span<const WallHistoryRecord> walls);
  void sort_particles(ParticleStore& particles, std::size_t owned);

  VerletList list_;
  ContactTable pair_history_;
  std::vector<std::uint32_t> wall_offsets_;
  std::vector<WallSlot> wall_slots_;
  ContactTable wall_history_;
  double wall_build_time_ = 0.0;
  std::uint64_t sorts_ = 0;
  bool valid_ = false;
  // Scratch kept between rebuilds: the old lists' history, and one block of rows of the
  // wall-list build each.
  std::vector<PairHistoryRecord> old_pairs_;
  std::vector<WallHistoryRecord> old_walls_;
  struct WallBlock {
    std::vector<WallSlot> slots;
    std::vector<std::uint32_t> candidates;
  };
  std::vector<WallBlock> wall_blocks_;
};

} // namespace granudrum
