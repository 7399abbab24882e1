// SlabDecomposition: the split of space into one slab per MPI rank along one axis (the drum
// axis), cut so that each slab holds the same particle count, with the halo each rank needs.
#pragma once

#include "granudrum/core/vec3.hpp"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace granudrum {

struct NeighborRange;

enum class SlabAxis : std::uint8_t { x = 0, y = 1, z = 2 };

/// The coordinate of p along the axis (m).
constexpr double axis_coordinate(const Vec3& p, SlabAxis axis) {
  return axis == SlabAxis::x ? p.x : axis == SlabAxis::y ? p.y : p.z;
}

/// The largest interaction reach between any two particles (m): 2 R_max + skin + wet range.
/// A particle of another rank closer than this (along the axis) to a rank's slab is a ghost there.
double halo_width_for(double max_radius_m, const NeighborRange& range);

/// Weighted particle counts in equal bins along the axis over [lo_m, hi_m]; a coordinate
/// outside falls into the first or last bin. The distributed balance reduces these over ranks.
struct AxisHistogram {
  double lo_m = 0.0;
  double hi_m = 0.0;
  std::vector<double> weight;

  /// Empty bins over [lo_m, hi_m] (lo_m <= hi_m, bins >= 1).
  AxisHistogram(double lo, double hi, std::size_t bins);
  /// Adds each coordinate with its weight (weight 1 when `weights` is empty).
  void add(std::span<const Vec3> positions, SlabAxis axis, std::span<const double> weights = {});
};

/// The ranks, other than the owner, whose halo holds a point: only the slab's neighbours, since
/// every inner slab is at least one halo wide. no_rank where there is none.
struct HaloRanks {
  static constexpr int no_rank = -1;
  int below = no_rank; ///< rank owner - 1 when the point lies within the halo above its lower cut
  int above = no_rank; ///< rank owner + 1 when the point lies within the halo below its upper cut
};

struct SlabSettings {
  int ranks = 1;
  double halo_width_m = 0.0;
  SlabAxis axis = SlabAxis::z;
  /// Rebalance when max count / mean count exceeds this.
  double rebalance_threshold = 1.1;
  /// Inner slabs are at least this wide (m), and always at least one halo width. The distributed
  /// step asks for two halo widths, so that no particle interacts across both of its slab's
  /// cuts (docs/mpi.md).
  double min_slab_width_m = 0.0;
  /// The smallest distance between two cuts (m).
  double min_cut_spacing_m() const { return std::max(halo_width_m, min_slab_width_m); }
};

/// Rank r owns the coordinates [cut_{r-1}, cut_r) along the axis, with cut_{-1} = -inf and
/// cut_{ranks-1} = +inf (the end slabs are open, so every coordinate has an owner). The cuts
/// are at least one halo width apart, so a rank only ever talks to r - 1 and r + 1.
class SlabDecomposition {
public:
  /// Cuts evenly spaced over [lo_m, hi_m] (a start before any balancing).
  static SlabDecomposition uniform(const SlabSettings& settings, double lo_m, double hi_m);
  /// Given cuts (m), ranks - 1 of them, ascending and at least one halo width apart.
  SlabDecomposition(const SlabSettings& settings, std::vector<double> cuts_m);

  int ranks() const { return settings_.ranks; }
  SlabAxis axis() const { return settings_.axis; }
  double halo_width_m() const { return settings_.halo_width_m; }
  double rebalance_threshold() const { return settings_.rebalance_threshold; }
  const SlabSettings& settings() const { return settings_; }
  /// The ranks - 1 cut coordinates (m), ascending.
  std::span<const double> cuts() const { return cuts_; }
  void set_cuts(std::vector<double> cuts_m);

  /// Cuts that give every slab the same number of particles (or the same total weight), from
  /// every particle's position: exact up to ties of coordinates. Where balanced slabs would be
  /// narrower than the halo, the cuts are pushed apart to one halo width (the imbalance then
  /// shows it). No particles (or zero total weight): the cuts stay.
  void balance(std::span<const Vec3> positions, std::span<const double> weights = {});
  /// The same from a histogram (the distributed balance): cuts interpolated inside the bins.
  void balance(const AxisHistogram& histogram);

  /// The rank owning a coordinate (m) along the axis; a non-finite coordinate is an error.
  int owner(double coordinate_m) const;
  int owner(const Vec3& p) const { return owner(axis_coordinate(p, settings_.axis)); }
  HaloRanks halo_ranks(double coordinate_m) const;
  HaloRanks halo_ranks(const Vec3& p) const {
    return halo_ranks(axis_coordinate(p, settings_.axis));
  }
  /// Lower and upper bound of a rank's slab (m); -inf / +inf at the ends.
  double slab_lo(int rank) const;
  double slab_hi(int rank) const;

  /// max count / mean count (1 for a perfect balance or no particles at all).
  static double imbalance(std::span<const std::size_t> counts);
  /// True when imbalance(counts) exceeds the rebalance threshold.
  bool needs_rebalance(std::span<const std::size_t> counts) const {
    return imbalance(counts) > settings_.rebalance_threshold;
  }

private:
  explicit SlabDecomposition(const SlabSettings& settings); // settings checked, cuts not set
  void check_cuts(std::span<const double> cuts) const;
  void spread_cuts(); // pushes cuts apart to one halo width

  SlabSettings settings_;
  std::vector<double> cuts_;
};

} // namespace granudrum
