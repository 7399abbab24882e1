// GranuleTracker: follows the identity of the seed granule through the clusters of wet particles
// joined by active liquid bridges, and counts accretion and erosion from its membership
// (docs/study.md §7).
#pragma once

#include "granudrum/analysis/union_find.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace granudrum {

/// What one GranuleTracker::update measured.
struct GranuleSample {
  std::size_t size = 0;             ///< N_g: members of the granule now
  std::uint64_t accreted_total = 0; ///< N_g+: cumulative joins since construction
  std::uint64_t eroded_total = 0;   ///< N_g-: cumulative departures since construction
  std::size_t joined = 0;           ///< members now that were not members at the last sample
  std::size_t left = 0;             ///< members at the last sample that are not members now
  std::size_t clusters = 0;         ///< clusters among the wet particles, singletons included
  std::size_t largest_cluster = 0;  ///< size of the largest cluster (granule or not)
  std::size_t free_wet = 0;         ///< wet particles outside the granule
  bool disappeared = false;         ///< the granule has ever been at or below the threshold
};

/// The granule of docs/study.md §7. At each sample the wet particles are grouped into clusters by
/// the active bridges, and the granule becomes the cluster holding most of its previous members;
/// ties go to the larger cluster, then to the cluster with the smallest member id, so the
/// result does not depend on the order of the inputs. A split is the same rule: the part with
/// most previous members keeps the identity, whatever the sizes of the parts. If no previous
/// member is wet any more (or the granule was already empty) the granule is empty from then on:
/// there is no identity left to carry, and picking some unrelated cluster would invent one.
///
/// Disappearance: once the size is <= disappear_threshold (at construction or at any sample)
/// `disappeared` is set for good, but the identity cluster is still tracked and counted, so the
/// balance N_g = N_g0 + N_g+ - N_g- keeps holding and a re-grown cluster stays visible in N_g.
///
/// Bookkeeping: joined = new members not in the previous membership, left = previous members
/// not in the new one; N_g+ and N_g- add them up. A particle that leaves and later rejoins is
/// counted in both, once per event.
class GranuleTracker {
public:
  /// An active liquid bridge between two wet particles.
  struct Bond {
    ParticleId a;
    ParticleId b;
  };

  /// The seed granule (N_g0 = initial_members.size()), in any order. Duplicate ids are an Error.
  explicit GranuleTracker(std::vector<ParticleId> initial_members,
                          std::size_t disappear_threshold = 10);

  /// One sample: wet_ids are the ids of all wet particles (any order, no duplicates), bridges
  /// the active bridges, each between two ids of wet_ids (a bridge to a particle that is not in
  /// wet_ids is an Error; a bridge from a particle to itself is ignored). A wet particle with no
  /// bridge is a cluster of its own. Previous members missing from wet_ids count as left.
  GranuleSample update(std::span<const ParticleId> wet_ids, std::span<const Bond> bridges);

  /// Current members, sorted by id.
  const std::vector<ParticleId>& members() const { return members_; }
  std::size_t size() const { return members_.size(); }
  /// N_g0.
  std::size_t initial_size() const { return initial_size_; }
  std::size_t disappear_threshold() const { return disappear_threshold_; }
  std::uint64_t accreted_total() const { return accreted_total_; }
  std::uint64_t eroded_total() const { return eroded_total_; }
  bool disappeared() const { return disappeared_; }
  /// Number of update() calls so far.
  std::uint64_t sample_count() const { return sample_count_; }
  /// The sample_count() at which the granule disappeared (0: already at construction).
  std::optional<std::uint64_t> disappeared_at_sample() const { return disappeared_at_sample_; }

  /// Cluster label of each particle of the last update's wet_ids, in that order: 0 for the
  /// granule, 1..k for the other clusters by decreasing size, then increasing smallest member
  /// id. When the granule is empty no particle has label 0. Empty before the first update and
  /// after deserialize (labels describe a sample, not the state a restart needs).
  std::span<const std::int32_t> labels() const { return labels_; }

  /// The state a restart needs, as text ("granudrum-granule-tracker 1" first line); a tracker
  /// read back with deserialize gives the same results on the same later samples.
  std::string serialize() const;
  /// Reads serialize()'s text; throws Error naming the problem on malformed or inconsistent input.
  static GranuleTracker deserialize(std::string_view text);

  static constexpr int format_version = 1;

private:
  GranuleTracker() = default;
  void mark_disappeared_if_small();
  // Index in the current wet_ids of a particle id (binary search in id_index_), or nullopt.
  std::optional<std::uint32_t> wet_index_of(ParticleId id) const;
  // The phases of update(), in order; each fills the scratch below that the next one reads.
  void index_wet_ids(std::span<const ParticleId> wet_ids);     // id_index_, duplicates an Error
  void unite_bridges(std::span<const Bond> bridges);           // forest_
  std::size_t find_roots(std::span<const ParticleId> wet_ids); // root_, smallest_id_; largest
  void count_previous_members();                               // previous_in_
  // The cluster that carries the identity on, or nullopt when no previous member is wet.
  std::optional<std::uint32_t> choose_identity();
  void collect_new_members(std::optional<std::uint32_t> best); // new_members_, sorted by id
  void assign_labels(std::optional<std::uint32_t> best);       // labels_

  std::vector<ParticleId> members_;
  std::size_t initial_size_ = 0;
  std::size_t disappear_threshold_ = 10;
  std::uint64_t accreted_total_ = 0;
  std::uint64_t eroded_total_ = 0;
  std::uint64_t sample_count_ = 0;
  bool disappeared_ = false;
  std::optional<std::uint64_t> disappeared_at_sample_;

  std::vector<std::int32_t> labels_;

  // Scratch reused between updates so that a sample allocates nothing once sized.
  UnionFind forest_;
  std::vector<std::pair<ParticleId, std::uint32_t>> id_index_; // (id, index in wet_ids)
  std::vector<std::uint32_t> root_;        // per wet index: its cluster's representative
  std::vector<std::uint32_t> previous_in_; // per representative: previous members it holds
  std::vector<ParticleId> smallest_id_;    // per representative: smallest member id
  std::vector<std::uint32_t> order_;       // representatives of the other clusters, for labels
  std::vector<std::int32_t> root_label_;   // per representative: its label
  std::vector<ParticleId> new_members_;
};

} // namespace granudrum
