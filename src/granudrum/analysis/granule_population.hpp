// GranulePopulation: every granule of the bed (a cluster of the bridge graph with at least
// min_granule_size particles), each with a persistent identity across samples, and the events
// between two samples: nucleation, coalescence, breakage, accretion, erosion, disappearance.
#pragma once

#include "granudrum/analysis/union_find.hpp"
#include "granudrum/core/vec3.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace granudrum {

/// Identity of a granule: issued in increasing order from 0 and never reused.
using GranuleId = std::uint64_t;

/// One wet particle as the population sees it at a sample.
struct PopulationParticle {
  ParticleId id = 0;
  double volume_m3 = 0.0; ///< solid volume 4/3 pi R^3
  double liquid_m3 = 0.0; ///< liquid the particle carries
  Vec3 position_m{};
};

/// One granule at a sample.
struct Granule {
  GranuleId id = 0;
  std::size_t count = 0;             ///< particles
  double volume_m3 = 0.0;            ///< solid volume of its particles
  double liquid_m3 = 0.0;            ///< liquid of its particles
  Vec3 centre_m{};                   ///< volume-weighted centre
  double radius_of_gyration_m = 0.0; ///< volume-weighted, about centre_m
  double born_s = 0.0;               ///< time of the sample at which the identity was issued
  std::vector<ParticleId> members;   ///< sorted by id
};

enum class PopulationEventKind : std::uint8_t {
  Nucleation,    ///< a granule formed from particles that were in no granule
  Coalescence,   ///< granule-sized parts of two or more granules are now one granule
  Breakage,      ///< a granule's particles are now in two or more granule-sized parts
  Accretion,     ///< one particle joined a granule
  Erosion,       ///< one particle left a granule
  Disappearance, ///< no particle of a granule is in any granule now
};

/// Name of the kind as written in events.csv ("nucleation", ...).
std::string_view to_string(PopulationEventKind kind);

/// A part of a coalescence or breakage: the particles one previous granule gave to one current
/// granule.
struct GranulePart {
  GranuleId granule = 0; ///< coalescence: the previous granule it came from; breakage: the
                         ///< current granule it went to
  std::size_t count = 0;
  double volume_m3 = 0.0;
};

/// An event seen at the sample at time_s; it happened in (previous_time_s, time_s].
struct PopulationEvent {
  PopulationEventKind kind = PopulationEventKind::Nucleation;
  double time_s = 0.0;
  double previous_time_s = 0.0;
  /// Nucleation: the new granule; coalescence: the result; breakage: the parent (whose id goes
  /// on in its largest part, or ends when that part took another id); accretion, erosion: the
  /// granule the particle joined or left; disappearance: the granule that is gone.
  GranuleId granule = 0;
  /// Nucleation, coalescence: the granule now; breakage, disappearance: the granule at the
  /// previous sample; accretion, erosion: the one particle.
  std::size_t count = 0;
  double volume_m3 = 0.0;
  ParticleId particle = invalid_particle_id; ///< accretion, erosion only
  /// Coalescence, breakage: two or more parts, by decreasing count, then increasing granule id.
  std::vector<GranulePart> parts;
};

/// The granules of a bed and their history. At each sample the wet particles are grouped into
/// clusters by the active bridges, and the clusters with at least min_granule_size particles are
/// the granules. The transition from the previous granules P to the current ones C is read from
/// their overlaps |P n C| (particles in both):
///
/// - heir(P): the current granule holding most of P's particles (ties: the larger current
///   granule, then the one with the smaller smallest member id). P has no heir when none of its
///   particles is in a granule now: P disappeared.
/// - A P-C link is structural when C = heir(P) or |P n C| >= min_granule_size (a granule-sized
///   chunk of P went to C). A smaller overlap with a granule other than the heir is a few
///   particles moving one by one: erosion from P and accretion to C, per particle.
/// - Identity: C keeps the id of the P, among those whose heir it is, that gave it most
///   particles (ties: the larger P at the previous sample, then the smaller, older id). So a
///   granule keeps its id through accretion and erosion, a merger keeps the id of the larger
///   part, and a split keeps it in the part with most of the granule. A C with no such P gets a
///   new id; ids of one sample are issued by decreasing count, then increasing smallest member.
/// - Events: C with two or more structural links in: coalescence (parts = the overlaps). P with
///   two or more structural links out: breakage (parts = the overlaps). C with no structural
///   link in: nucleation. P with no heir: disappearance. A particle of C that was in no
///   previous granule, or came over a non-structural link, is an accretion to C unless C is a
///   nucleation (then it is part of the new granule); a particle of P that is in no granule now,
///   or left over a non-structural link, is an erosion from P unless P disappeared.
///
/// Hence, per granule, count(C) = sum of its structural overlaps + its accretions, and
/// count(P) = sum of its structural overlaps + its erosions (checked at every update). The first
/// update sets the initial granules and reports no events: there is nothing to compare with.
class GranulePopulation {
public:
  /// An active liquid bridge between two wet particles.
  struct Bond {
    ParticleId a;
    ParticleId b;
  };

  /// min_granule_size >= 2 (a single particle is not a granule): an Error otherwise.
  explicit GranulePopulation(std::size_t min_granule_size);

  /// One sample at time_s (later than the previous sample's): particles are all wet particles
  /// (any order, no duplicate ids, finite non-negative volumes and liquid, finite positions),
  /// bridges the active bridges between two of them (a bridge to a particle not in the list is
  /// an Error naming it; a bridge from a particle to itself is ignored). Returns the events
  /// since the previous sample: by kind in the order of PopulationEventKind, then by granule id,
  /// then by particle id.
  const std::vector<PopulationEvent>& update(double time_s,
                                             std::span<const PopulationParticle> particles,
                                             std::span<const Bond> bridges);

  /// The granules of the last sample, by increasing id.
  const std::vector<Granule>& granules() const { return granules_; }
  const std::vector<PopulationEvent>& events() const { return events_; }
  std::size_t min_granule_size() const { return min_size_; }
  std::uint64_t sample_count() const { return sample_count_; }
  double time() const { return time_s_; }
  /// The id the next new granule will get.
  GranuleId next_id() const { return next_id_; }

  /// The state a restart needs, as text ("granudrum-granule-population 1" first line); a
  /// population read back with deserialize gives the same granules and events on the same later
  /// samples.
  std::string serialize() const;
  /// Reads serialize()'s text; throws Error naming the problem on malformed input.
  static GranulePopulation deserialize(std::string_view text);

  static constexpr int format_version = 1;

private:
  std::size_t min_size_ = 2;
  std::uint64_t sample_count_ = 0;
  double time_s_ = 0.0;
  GranuleId next_id_ = 0;
  std::vector<Granule> granules_;
  std::vector<PopulationEvent> events_;
  // Every member of granules_, sorted by id: (id, index in granules_, volume). The next update
  // reads previous membership and the volume of a particle that is no longer wet from it.
  struct Member {
    ParticleId id;
    std::uint32_t granule;
    double volume_m3;
  };
  std::vector<Member> members_;
  void index_members();
  UnionFind forest_;
  // The phases of one update() and the state they share (granule_population.cpp).
  class Update;
};

} // namespace granudrum
