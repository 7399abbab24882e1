// LocalDomain: choosing which particles leave or become ghosts, packing them, removing and
// appending them, with the checks that refuse a malformed buffer without changing the domain.
#include "granudrum/parallel/local_domain.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/neighbor/verlet_list.hpp"
#include "granudrum/parallel/particle_pack.hpp"

#include <fmt/format.h>

namespace granudrum {

namespace {

// An Error when both particles of a pair record are in `p` and the record's owner does not own
// the pair (the tangential spring would be read with the wrong sign).
void check_orientation(const ParticleStore& p, const PairHistoryRecord& r) {
  const std::size_t a = p.index_of(r.owner), b = p.index_of(r.other);
  if (a >= p.size() || b >= p.size())
    return;
  if (!VerletList::owns(p.radius()[a], r.owner, p.radius()[b], r.other)) {
    throw Error(fmt::format("pair history record ({}, {}): particle {} does not own the pair "
                            "(the owner has the larger radius, ties by the larger id)",
                            r.owner, r.other, r.owner));
  }
}

} // namespace

LocalDomain::LocalDomain(ParticleStore particles, std::vector<PairHistoryRecord> pair_history,
                         std::vector<WallHistoryRecord> wall_history)
    : particles_(std::move(particles)), owned_(particles_.size()),
      pair_history_(std::move(pair_history)), wall_history_(std::move(wall_history)) {
  for (const PairHistoryRecord& r : pair_history_) {
    if (particles_.index_of(r.owner) >= owned_) {
      throw Error(fmt::format("pair history record ({}, {}): its owner particle {} is not in the "
                              "domain",
                              r.owner, r.other, r.owner));
    }
    check_orientation(particles_, r);
  }
  for (const WallHistoryRecord& r : wall_history_) {
    if (particles_.index_of(r.particle) >= owned_) {
      throw Error(fmt::format("wall history record (wall {}, facet {}): particle {} is not in the "
                              "domain",
                              r.wall, r.facet, r.particle));
    }
  }
}

double LocalDomain::liquid_volume_m3() const {
  double v = 0.0;
  const auto liquid = particles_.liquid_volume();
  for (std::size_t i = 0; i < owned_; ++i)
    v += liquid[i];
  for (const PairHistoryRecord& r : pair_history_) {
    if (r.state.bridged())
      v += r.state.bridge_volume;
  }
  return v;
}

void LocalDomain::drop_ghosts() {
  particles_.truncate(owned_);
  ghost_ids_below_.clear();
  ghost_ids_above_.clear();
  ghost_pair_history_.clear();
}

std::size_t LocalDomain::pack_emigrants(const SlabDecomposition& slabs, int rank,
                                        BinaryWriter& below, BinaryWriter& above) {
  below.clear();
  above.clear();
  drop_ghosts();
  sent_ids_below_.clear();
  sent_ids_above_.clear();
  const std::size_t leaving = emigrant_destinations(slabs, rank);
  if (leaving == 0)
    return 0;
  write_emigrants(below, rank, true);
  write_emigrants(above, rank, false);
  remove_emigrants(rank);
  return leaving;
}

std::size_t LocalDomain::emigrant_destinations(const SlabDecomposition& slabs, int rank) {
  // Every check before anything is written or removed.
  const auto position = particles_.position();
  const auto id = particles_.id();
  destination_.resize(owned_);
  std::size_t leaving = 0;
  for (std::size_t i = 0; i < owned_; ++i) {
    if (!is_finite(position[i])) {
      throw SimulationError(fmt::format("particle {} has a position that is not finite ({}, {}, "
                                        "{}): it has no owner rank",
                                        id[i], position[i].x, position[i].y, position[i].z));
    }
    destination_[i] = slabs.owner(position[i]);
    if (destination_[i] != rank)
      ++leaving;
  }
  pair_destination_.resize(pair_history_.size());
  for (std::size_t k = 0; k < pair_history_.size(); ++k) {
    const PairHistoryRecord& r = pair_history_[k];
    const std::size_t i = particles_.index_of(r.owner);
    if (i >= owned_) {
      throw Error(fmt::format("pair history record ({}, {}): its owner particle {} is not owned "
                              "by rank {}",
                              r.owner, r.other, r.owner, rank));
    }
    pair_destination_[k] = destination_[i];
  }
  wall_destination_.resize(wall_history_.size());
  for (std::size_t k = 0; k < wall_history_.size(); ++k) {
    const WallHistoryRecord& r = wall_history_[k];
    const std::size_t i = particles_.index_of(r.particle);
    if (i >= owned_) {
      throw Error(fmt::format("wall history record (wall {}, facet {}): particle {} is not owned "
                              "by rank {}",
                              r.wall, r.facet, r.particle, rank));
    }
    wall_destination_[k] = destination_[i];
  }
  return leaving;
}

void LocalDomain::write_emigrants(BinaryWriter& out, int rank, bool to_below) const {
  const auto goes = [rank, to_below](int d) { return to_below ? d < rank : d > rank; };
  std::size_t n = 0, n_pairs = 0, n_walls = 0;
  for (int d : destination_)
    n += goes(d) ? 1 : 0;
  if (n == 0)
    return; // an empty buffer: nothing for that neighbour
  for (int d : pair_destination_)
    n_pairs += goes(d) ? 1 : 0;
  for (int d : wall_destination_)
    n_walls += goes(d) ? 1 : 0;
  put_pack_header(out, PackKind::migration);
  put_pack_count(out, n);
  for (std::size_t i = 0; i < owned_; ++i) {
    if (goes(destination_[i]))
      pack_particle(out, particles_, i);
  }
  put_pack_count(out, n_pairs);
  for (std::size_t k = 0; k < pair_history_.size(); ++k) {
    if (goes(pair_destination_[k]))
      pack_record(out, pair_history_[k]);
  }
  put_pack_count(out, n_walls);
  for (std::size_t k = 0; k < wall_history_.size(); ++k) {
    if (goes(wall_destination_[k]))
      pack_record(out, wall_history_[k]);
  }
}

void LocalDomain::remove_emigrants(int rank) {
  // The particles that stay first, in their order, then truncate.
  order_.clear();
  for (std::size_t i = 0; i < owned_; ++i) {
    if (destination_[i] == rank)
      order_.push_back(i);
  }
  const std::size_t staying = order_.size();
  for (std::size_t i = 0; i < owned_; ++i) {
    if (destination_[i] != rank)
      order_.push_back(i);
  }
  particles_.permute(order_);
  particles_.truncate(staying);
  owned_ = staying;
  std::size_t w = 0;
  for (std::size_t k = 0; k < pair_history_.size(); ++k) {
    if (pair_destination_[k] == rank)
      pair_history_[w++] = pair_history_[k];
  }
  pair_history_.resize(w);
  w = 0;
  for (std::size_t k = 0; k < wall_history_.size(); ++k) {
    if (wall_destination_[k] == rank)
      wall_history_[w++] = wall_history_[k];
  }
  wall_history_.resize(w);
}

std::size_t LocalDomain::unpack_immigrants(std::string_view bytes) {
  drop_ghosts();
  if (bytes.empty())
    return 0;
  const std::size_t n0 = particles_.size(), pairs0 = pair_history_.size();
  const std::size_t walls0 = wall_history_.size();
  try {
    BinaryReader in(bytes, "migration buffer");
    check_pack_header(in, PackKind::migration);
    const std::size_t n = get_pack_count(in, packed_particle_bytes);
    for (std::size_t k = 0; k < n; ++k)
      unpack_particle(in, particles_);
    const auto carried = [&](ParticleId id) {
      const std::size_t i = particles_.index_of(id);
      return i >= n0 && i < particles_.size();
    };
    const std::size_t n_pairs = get_pack_count(in, packed_pair_record_bytes);
    for (std::size_t k = 0; k < n_pairs; ++k) {
      const PairHistoryRecord r = unpack_pair_record(in);
      if (!carried(r.owner)) {
        in.fail(fmt::format("pair history record ({}, {}) without its owner particle", r.owner,
                            r.other));
      }
      try {
        check_orientation(particles_, r);
      } catch (const Error& e) {
        in.fail(e.what());
      }
      pair_history_.push_back(r);
    }
    const std::size_t n_walls = get_pack_count(in, packed_wall_record_bytes);
    for (std::size_t k = 0; k < n_walls; ++k) {
      const WallHistoryRecord r = unpack_wall_record(in);
      if (!carried(r.particle)) {
        in.fail(fmt::format("wall history record (wall {}, facet {}) without its particle {}",
                            r.wall, r.facet, r.particle));
      }
      wall_history_.push_back(r);
    }
    if (!in.at_end())
      in.fail("bytes after the last record");
  } catch (...) {
    particles_.truncate(n0);
    pair_history_.resize(pairs0);
    wall_history_.resize(walls0);
    throw;
  }
  owned_ = particles_.size();
  return owned_ - n0;
}

std::size_t LocalDomain::misplaced(const SlabDecomposition& slabs, int rank) const {
  std::size_t n = 0;
  const auto position = particles_.position();
  for (std::size_t i = 0; i < owned_; ++i)
    n += slabs.owner(position[i]) != rank ? 1 : 0;
  return n;
}

void LocalDomain::pack_ghosts(const SlabDecomposition& slabs, int rank, BinaryWriter& below,
                              BinaryWriter& above) {
  below.clear();
  above.clear();
  drop_ghosts();
  sent_ids_below_.clear();
  sent_ids_above_.clear();
  const auto position = particles_.position();
  const auto id = particles_.id();
  for (std::size_t i = 0; i < owned_; ++i) {
    if (slabs.owner(position[i]) != rank) {
      throw Error(fmt::format("ghost exchange: particle {} owned by rank {} lies in the slab of "
                              "rank {} (migrate before exchanging ghosts)",
                              id[i], rank, slabs.owner(position[i])));
    }
    const HaloRanks h = slabs.halo_ranks(position[i]);
    if (h.below != HaloRanks::no_rank)
      sent_ids_below_.push_back(id[i]);
    if (h.above != HaloRanks::no_rank)
      sent_ids_above_.push_back(id[i]);
  }
  pack_ghost_list(sent_ids_below_, below);
  pack_ghost_list(sent_ids_above_, above);
}

void LocalDomain::pack_ghost_list(std::span<const ParticleId> ids, BinaryWriter& out) const {
  if (ids.empty())
    return;
  put_pack_header(out, PackKind::ghosts);
  put_pack_count(out, ids.size());
  for (ParticleId id : ids)
    pack_particle(out, particles_, particles_.index_of(id));
}

void LocalDomain::unpack_ghosts(std::string_view from_below, std::string_view from_above) {
  drop_ghosts();
  try {
    append_ghosts(from_below, ghost_ids_below_);
    append_ghosts(from_above, ghost_ids_above_);
  } catch (...) {
    drop_ghosts();
    throw;
  }
}

void LocalDomain::append_ghosts(std::string_view bytes, std::vector<ParticleId>& ids) {
  if (bytes.empty())
    return;
  BinaryReader in(bytes, "ghost buffer");
  check_pack_header(in, PackKind::ghosts);
  const std::size_t n = get_pack_count(in, packed_particle_bytes);
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t i = unpack_particle(in, particles_); // may grow the storage: id() after
    ids.push_back(particles_.id()[i]);
  }
  if (!in.at_end())
    in.fail("bytes after the last particle");
}

void LocalDomain::pack_ghost_update(BinaryWriter& below, BinaryWriter& above) const {
  below.clear();
  above.clear();
  for (const auto* list : {&sent_ids_below_, &sent_ids_above_}) {
    BinaryWriter& out = list == &sent_ids_below_ ? below : above;
    if (list->empty())
      continue;
    put_pack_header(out, PackKind::ghost_update);
    put_pack_count(out, list->size());
    for (ParticleId id : *list) {
      const std::size_t i = particles_.index_of(id);
      if (i >= owned_) {
        throw Error(fmt::format("ghost update: particle {}, sent at the last ghost exchange, is "
                                "no longer owned here (exchange the ghosts again after a "
                                "migration)",
                                id));
      }
      out.put(particles_.position()[i]);
      out.put(particles_.velocity()[i]);
      out.put(particles_.angular_velocity()[i]);
    }
  }
}

void LocalDomain::unpack_ghost_update(std::string_view from_below, std::string_view from_above) {
  apply_ghost_update(from_below, ghost_ids_below_);
  apply_ghost_update(from_above, ghost_ids_above_);
}

void LocalDomain::apply_ghost_update(std::string_view bytes, std::span<const ParticleId> ids) {
  BinaryReader in(bytes, "ghost update buffer");
  if (bytes.empty()) {
    if (!ids.empty())
      in.fail(fmt::format("no update for {} ghosts", ids.size()));
    return;
  }
  check_pack_header(in, PackKind::ghost_update);
  const std::size_t n = get_pack_count(in, packed_ghost_update_bytes);
  if (n != ids.size()) {
    in.fail(fmt::format("{} updates for {} ghosts (the ghost lists of the two ranks differ)", n,
                        ids.size()));
  }
  if (in.remaining() != n * packed_ghost_update_bytes)
    in.fail("bytes after the last update");
  for (ParticleId id : ids) {
    const std::size_t i = particles_.index_of(id);
    if (i < owned_ || i >= particles_.size())
      in.fail(fmt::format("ghost {} is not here", id));
    particles_.position()[i] = in.get<Vec3>();
    particles_.velocity()[i] = in.get<Vec3>();
    particles_.angular_velocity()[i] = in.get<Vec3>();
  }
}

std::size_t LocalDomain::sent_index(ParticleId id) const {
  const std::size_t i = particles_.index_of(id);
  if (i >= owned_) {
    throw Error(fmt::format("ghost update: particle {}, sent at the last ghost exchange, is no "
                            "longer owned here (exchange the ghosts again after a migration)",
                            id));
  }
  return i;
}

void LocalDomain::pack_ghost_velocities(BinaryWriter& below, BinaryWriter& above) const {
  below.clear();
  above.clear();
  for (const auto* list : {&sent_ids_below_, &sent_ids_above_}) {
    BinaryWriter& out = list == &sent_ids_below_ ? below : above;
    if (list->empty())
      continue;
    put_pack_header(out, PackKind::ghost_velocities);
    put_pack_count(out, list->size());
    for (ParticleId id : *list) {
      const std::size_t i = sent_index(id);
      out.put(particles_.velocity()[i]);
      out.put(particles_.angular_velocity()[i]);
      out.put(particles_.force()[i]); // the load the exact pair step shares (docs/models.md)
    }
  }
}

void LocalDomain::unpack_ghost_velocities(std::string_view from_below,
                                          std::string_view from_above) {
  apply_ghost_velocities(from_below, ghost_ids_below_);
  apply_ghost_velocities(from_above, ghost_ids_above_);
}

namespace {

// Reads the header and count of a per-ghost buffer and checks them against the ghost list.
void check_ghost_list_buffer(BinaryReader& in, std::string_view bytes, PackKind kind,
                             std::size_t item_bytes, std::size_t ghosts) {
  if (bytes.empty()) {
    if (ghosts != 0)
      in.fail(fmt::format("no update for {} ghosts", ghosts));
    return;
  }
  check_pack_header(in, kind);
  const std::size_t n = get_pack_count(in, item_bytes);
  if (n != ghosts) {
    in.fail(fmt::format("{} updates for {} ghosts (the ghost lists of the two ranks differ)", n,
                        ghosts));
  }
  if (in.remaining() != n * item_bytes)
    in.fail("bytes after the last update");
}

} // namespace

void LocalDomain::apply_ghost_velocities(std::string_view bytes, std::span<const ParticleId> ids) {
  BinaryReader in(bytes, "ghost velocity buffer");
  check_ghost_list_buffer(in, bytes, PackKind::ghost_velocities, packed_ghost_velocity_bytes,
                          ids.size());
  for (ParticleId id : ids) {
    const std::size_t i = particles_.index_of(id);
    if (i < owned_ || i >= particles_.size())
      in.fail(fmt::format("ghost {} is not here", id));
    particles_.velocity()[i] = in.get<Vec3>();
    particles_.angular_velocity()[i] = in.get<Vec3>();
    particles_.force()[i] = in.get<Vec3>();
  }
}

void LocalDomain::pack_ghost_values(std::span<const double> values, BinaryWriter& below,
                                    BinaryWriter& above) const {
  if (values.size() < owned_)
    throw Error("ghost values: one value per owned particle needed");
  below.clear();
  above.clear();
  for (const auto* list : {&sent_ids_below_, &sent_ids_above_}) {
    BinaryWriter& out = list == &sent_ids_below_ ? below : above;
    if (list->empty())
      continue;
    put_pack_header(out, PackKind::ghost_values);
    put_pack_count(out, list->size());
    for (ParticleId id : *list)
      out.put(values[sent_index(id)]);
  }
}

void LocalDomain::unpack_ghost_values(std::string_view from_below, std::string_view from_above,
                                      std::span<double> values) const {
  if (values.size() != particles_.size())
    throw Error("ghost values: one value per particle needed");
  apply_ghost_values(from_below, ghost_ids_below_, values);
  apply_ghost_values(from_above, ghost_ids_above_, values);
}

void LocalDomain::apply_ghost_values(std::string_view bytes, std::span<const ParticleId> ids,
                                     std::span<double> values) const {
  BinaryReader in(bytes, "ghost value buffer");
  check_ghost_list_buffer(in, bytes, PackKind::ghost_values, packed_ghost_value_bytes, ids.size());
  for (ParticleId id : ids) {
    const std::size_t i = particles_.index_of(id);
    if (i < owned_ || i >= particles_.size())
      in.fail(fmt::format("ghost {} is not here", id));
    values[i] = in.get<double>();
  }
}

void LocalDomain::pack_ghost_records(BinaryWriter& below, BinaryWriter& above) const {
  below.clear();
  above.clear();
  sent_to_.assign(owned_, 0);
  for (ParticleId id : sent_ids_below_)
    sent_to_[sent_index(id)] |= 1;
  for (ParticleId id : sent_ids_above_)
    sent_to_[sent_index(id)] |= 2;
  for (const std::uint8_t bit : {std::uint8_t{1}, std::uint8_t{2}}) {
    BinaryWriter& out = bit == 1 ? below : above;
    const auto goes = [&](const PairHistoryRecord& r) {
      const std::size_t i = particles_.index_of(r.owner);
      return i < owned_ && (sent_to_[i] & bit) != 0;
    };
    std::size_t n = 0;
    for (const PairHistoryRecord& r : pair_history_)
      n += goes(r) ? 1 : 0;
    if (n == 0)
      continue;
    put_pack_header(out, PackKind::ghost_records);
    put_pack_count(out, n);
    for (const PairHistoryRecord& r : pair_history_) {
      if (goes(r))
        pack_record(out, r);
    }
  }
}

void LocalDomain::unpack_ghost_records(std::string_view from_below, std::string_view from_above) {
  ghost_pair_history_.clear();
  try {
    append_ghost_records(from_below);
    append_ghost_records(from_above);
  } catch (...) {
    ghost_pair_history_.clear();
    throw;
  }
}

void LocalDomain::append_ghost_records(std::string_view bytes) {
  if (bytes.empty())
    return;
  BinaryReader in(bytes, "ghost record buffer");
  check_pack_header(in, PackKind::ghost_records);
  const std::size_t n = get_pack_count(in, packed_pair_record_bytes);
  for (std::size_t k = 0; k < n; ++k) {
    const PairHistoryRecord r = unpack_pair_record(in);
    const std::size_t i = particles_.index_of(r.owner);
    if (i < owned_ || i >= particles_.size()) {
      in.fail(fmt::format("pair history record ({}, {}): its owner is not a ghost here", r.owner,
                          r.other));
    }
    ghost_pair_history_.push_back(r);
  }
  if (!in.at_end())
    in.fail("bytes after the last record");
}

} // namespace granudrum
