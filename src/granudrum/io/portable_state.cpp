// The portable state's canonical order, byte layout and checked reading.
#include "granudrum/io/portable_state.hpp"

#include "granudrum/neighbor/verlet_list.hpp"
#include "granudrum/parallel/particle_pack.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <numeric>
#include <tuple>

namespace granudrum {

namespace {

constexpr std::uint32_t portable_magic = 0x53504447; // "GDPS"
// 2: records with the drift offset and rolling torque; 3: with the tangential offset
constexpr std::uint32_t portable_version = 3;

auto pair_key(const PairHistoryRecord& r) {
  return std::tuple(r.owner, r.other);
}
auto wall_key(const WallHistoryRecord& r) {
  return std::tuple(r.particle, r.wall, r.facet);
}

template <class Record, class Key>
void sort_by_key(std::vector<Record>& records, Key key) {
  std::sort(records.begin(), records.end(),
            [key](const Record& a, const Record& b) { return key(a) < key(b); });
}

// Whether two records share a key, found in a sorted copy (the records keep their order).
template <class Record, class Key>
bool has_repeated_key(std::vector<Record> records, Key key) {
  sort_by_key(records, key);
  return std::adjacent_find(records.begin(), records.end(),
                            [key](const Record& a, const Record& b) { return key(a) == key(b); }) !=
         records.end();
}

} // namespace

void PortableState::sort() {
  particles.sort_by_id();
  sort_by_key(pairs, pair_key);
  sort_by_key(walls, wall_key);
}

void PortableState::save(BinaryWriter& out) const {
  out.put(portable_magic);
  out.put(portable_version);
  out.put(clock.time_s);
  out.put(clock.step);
  out.put_vector(clock.wall_angles_rad);
  out.put(clock.bridges_formed);
  out.put(clock.bridges_ruptured);
  out.put_vector(cuts_m);
  particles.save(out);
  out.put<std::uint64_t>(pairs.size());
  for (const PairHistoryRecord& r : pairs)
    pack_record(out, r);
  out.put<std::uint64_t>(walls.size());
  for (const WallHistoryRecord& r : walls)
    pack_record(out, r);
}

bool PortableState::next_is_portable(const BinaryReader& in) {
  BinaryReader probe = in; // a copy: the caller's position does not move
  return probe.remaining() >= sizeof(std::uint32_t) && probe.get<std::uint32_t>() == portable_magic;
}

PortableState PortableState::load(BinaryReader& in) {
  if (in.get<std::uint32_t>() != portable_magic)
    in.fail("not a granudrum portable state");
  const auto version = in.get<std::uint32_t>();
  if (version != portable_version) {
    in.fail(fmt::format("portable state version {} is not supported (this granudrum reads {})",
                        version, portable_version));
  }
  PortableState s;
  s.clock.time_s = in.get<double>();
  s.clock.step = in.get<std::uint64_t>();
  s.clock.wall_angles_rad = in.get_vector<double>();
  s.clock.bridges_formed = in.get<std::uint64_t>();
  s.clock.bridges_ruptured = in.get<std::uint64_t>();
  s.cuts_m = in.get_vector<double>();
  for (std::size_t k = 0; k < s.cuts_m.size(); ++k) {
    if (!std::isfinite(s.cuts_m[k]) || (k > 0 && !(s.cuts_m[k] > s.cuts_m[k - 1])))
      in.fail("the slab cuts are not finite and increasing");
  }
  s.particles.load(in);
  const ParticleStore& p = s.particles;
  const auto known = [&](ParticleId id) { return p.index_of(id) < p.size(); };
  const auto n_pairs = in.get<std::uint64_t>();
  if (n_pairs > in.remaining() / packed_pair_record_bytes)
    in.fail("the pair record count runs past the end of the data");
  s.pairs.reserve(static_cast<std::size_t>(n_pairs));
  for (std::uint64_t k = 0; k < n_pairs; ++k) {
    const PairHistoryRecord r = unpack_pair_record(in);
    if (!known(r.owner) || !known(r.other))
      in.fail(fmt::format("a pair record names a particle that is not in the state ({}, {})",
                          r.owner, r.other));
    const std::size_t a = p.index_of(r.owner), b = p.index_of(r.other);
    if (!VerletList::owns(p.radius()[a], r.owner, p.radius()[b], r.other))
      in.fail(fmt::format("the pair record ({}, {}) is not held by the pair's owner", r.owner,
                          r.other));
    s.pairs.push_back(r);
  }
  const auto n_walls = in.get<std::uint64_t>();
  if (n_walls > in.remaining() / packed_wall_record_bytes)
    in.fail("the facet record count runs past the end of the data");
  s.walls.reserve(static_cast<std::size_t>(n_walls));
  for (std::uint64_t k = 0; k < n_walls; ++k) {
    const WallHistoryRecord r = unpack_wall_record(in);
    if (!known(r.particle))
      in.fail(
          fmt::format("a facet record names particle {}, which is not in the state", r.particle));
    s.walls.push_back(r);
  }
  // Duplicates would put two histories into one slot: refused.
  if (has_repeated_key(s.pairs, pair_key))
    in.fail("a pair has two history records");
  if (has_repeated_key(s.walls, wall_key))
    in.fail("a facet contact has two history records");
  return s;
}

} // namespace granudrum
