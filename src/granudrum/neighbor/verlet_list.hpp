// VerletList: half neighbour list in CSR form, built from one uniform cell grid, for
// polydisperse spheres; rebuilt only when some particle has moved more than half the skin.
#pragma once

#include "granudrum/core/binary_io.hpp"
#include "granudrum/core/vec3.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace granudrum {

/// What the list must hold: every pair with gap <= skin, and wet-wet pairs with
/// gap <= wet_range + skin (liquid bridges act beyond contact, docs/study.md §3).
struct NeighborRange {
  double skin = 0.0;      ///< m, extra distance so the list stays valid between rebuilds
  double wet_range = 0.0; ///< m, largest gap at which a wet-wet pair can still interact
};

/// Half list: each pair appears once, in the row of its *owner*, the particle with the larger
/// (radius, id). Because radius and id never change, the owner of a pair never changes either,
/// so pair history keeps its orientation across rebuilds and reorderings. The owner searches
/// only out to 2 R_owner + range, so a small particle never scans the big stencil that a large
/// one needs and the search stays O(N) at any size ratio.
class VerletList {
public:
  /// `owned` for build(): every particle is owned (no ghosts).
  static constexpr std::size_t all_owned = static_cast<std::size_t>(-1);
  /// Builds the list; `threads` > 1 builds blocks of rows side by side. The list is the same,
  /// slot for slot, for any thread count. Particles [owned, size) are ghosts (copies of another
  /// MPI rank's particles, docs/mpi.md): a pair of two ghosts is left out.
  void build(const ParticleStore& particles, const NeighborRange& range, int threads = 1,
             std::size_t owned = all_owned);

  /// True when the list may miss a pair: the largest displacement since the build plus
  /// `extra_displacement` (e.g. wall motion) exceeds half the skin.
  bool needs_rebuild(std::span<const Vec3> positions, double extra_displacement = 0.0) const;
  double max_displacement(std::span<const Vec3> positions) const;
  /// Positions at the last build (the reference of the displacement test).
  std::span<const Vec3> positions_at_build() const { return positions_at_build_; }
  /// The rebuild test for a largest displacement computed elsewhere (m).
  bool needs_rebuild_for(double max_displacement_m, double extra_displacement = 0.0) const {
    return builds_ == 0 || max_displacement_m + extra_displacement > 0.5 * range_.skin;
  }

  std::size_t rows() const { return offsets_.empty() ? 0 : offsets_.size() - 1; }
  std::size_t size() const { return neighbors_.size(); }
  std::span<const std::uint32_t> offsets() const { return offsets_; }
  std::span<const std::uint32_t> neighbors() const { return neighbors_; }
  /// Neighbours of owner i: neighbors()[offsets()[i] .. offsets()[i+1]).
  std::span<const std::uint32_t> row(std::size_t i) const {
    return std::span<const std::uint32_t>(neighbors_)
        .subspan(offsets_[i], offsets_[i + 1] - offsets_[i]);
  }
  /// The particle ids at build time, by storage index (for history remapping).
  std::span<const ParticleId> ids_at_build() const { return ids_at_build_; }
  const NeighborRange& range() const { return range_; }
  std::size_t builds() const { return builds_; }

  /// Exact state for checkpoints (the list decides the order of the force sums).
  void save(BinaryWriter& out) const;
  void load(BinaryReader& in, std::size_t particle_count);

  /// True when particle a owns the pair (a, b): larger radius, ties broken by the larger id.
  static bool owns(double radius_a, ParticleId id_a, double radius_b, ParticleId id_b) {
    return radius_a > radius_b || (radius_a == radius_b && id_a > id_b);
  }

private:
  std::vector<std::uint32_t> offsets_;
  std::vector<std::uint32_t> neighbors_;
  std::vector<Vec3> positions_at_build_;
  std::vector<ParticleId> ids_at_build_;
  NeighborRange range_;
  std::size_t builds_ = 0;
  // Cell grid scratch, kept to avoid allocation at each rebuild.
  std::vector<std::uint32_t> cell_start_;
  std::vector<std::uint32_t> cell_particles_;
  std::vector<std::uint32_t> cell_of_;
  std::vector<std::vector<std::uint32_t>> block_neighbors_; ///< rows of each block, threads > 1
};

} // namespace granudrum
