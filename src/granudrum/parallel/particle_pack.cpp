// Packing of particles and history records into BinaryWriter streams, and the checked reading back.
#include "granudrum/parallel/particle_pack.hpp"

#include "granudrum/core/error.hpp"

#include <fmt/format.h>

namespace granudrum {

namespace {
constexpr std::uint32_t pack_magic = 0x4b504447; // "GDPK" in little-endian byte order
} // namespace

void put_pack_header(BinaryWriter& out, PackKind kind) {
  out.put(pack_magic);
  out.put(static_cast<std::uint32_t>(kind));
}

void check_pack_header(BinaryReader& in, PackKind kind) {
  if (in.get<std::uint32_t>() != pack_magic)
    in.fail("not a granudrum particle buffer (bad magic)");
  const auto got = in.get<std::uint32_t>();
  if (got != static_cast<std::uint32_t>(kind)) {
    in.fail(fmt::format("buffer of kind {} where kind {} was expected", got,
                        static_cast<std::uint32_t>(kind)));
  }
}

void put_pack_count(BinaryWriter& out, std::size_t count) {
  out.put(static_cast<std::uint64_t>(count));
}

std::size_t get_pack_count(BinaryReader& in, std::size_t item_bytes) {
  const auto n = in.get<std::uint64_t>();
  if (n > in.remaining() / item_bytes) {
    in.fail(fmt::format("a count of {} items runs past the end of the data", n));
  }
  return static_cast<std::size_t>(n);
}

void pack_particle(BinaryWriter& out, const ParticleStore& p, std::size_t i) {
  out.put(p.id()[i]);
  out.put(p.wet()[i]);
  out.put(p.position()[i]);
  out.put(p.velocity()[i]);
  out.put(p.angular_velocity()[i]);
  out.put(p.force()[i]);
  out.put(p.torque()[i]);
  out.put(p.radius()[i]);
  out.put(p.mass()[i]);
  out.put(p.inv_inertia()[i]);
  out.put(p.liquid_volume()[i]);
}

std::size_t unpack_particle(BinaryReader& in, ParticleStore& p) {
  const auto id = in.get<ParticleId>();
  const auto wet = in.get<std::uint8_t>();
  const auto position = in.get<Vec3>();
  const auto velocity = in.get<Vec3>();
  const auto angular_velocity = in.get<Vec3>();
  const auto force = in.get<Vec3>();
  const auto torque = in.get<Vec3>();
  const auto radius = in.get<double>();
  const auto mass = in.get<double>();
  const auto inv_inertia = in.get<double>();
  const auto liquid_volume = in.get<double>();
  if (wet > 1)
    in.fail(fmt::format("particle {}: wet flag {} is neither 0 nor 1", id, wet));
  try {
    p.add_with_id(id, position, radius, mass);
  } catch (const Error& e) {
    in.fail(e.what());
  }
  const std::size_t i = p.size() - 1;
  p.wet()[i] = wet;
  p.velocity()[i] = velocity;
  p.angular_velocity()[i] = angular_velocity;
  p.force()[i] = force;
  p.torque()[i] = torque;
  p.inv_inertia()[i] = inv_inertia;
  p.liquid_volume()[i] = liquid_volume;
  return i;
}

void pack_contact_state(BinaryWriter& out, const ContactState& s, const ContactSweepState& e) {
  out.put(s.tangential_spring);
  out.put(s.bridge_volume);
  out.put(s.bridge_age);
  out.put(e.contact_force);
  out.put(e.drift_offset);
  out.put(e.rolling_torque);
  out.put(e.tangential_offset);
  out.put(e.tangential_slip);
  out.put(s.flags);
}

void unpack_contact_state(BinaryReader& in, ContactState& s, ContactSweepState& e) {
  s = {};
  e = {};
  s.tangential_spring = in.get<Vec3>();
  s.bridge_volume = in.get<double>();
  s.bridge_age = in.get<double>();
  e.contact_force = in.get<Vec3>();
  e.drift_offset = in.get<double>();
  e.rolling_torque = in.get<Vec3>();
  e.tangential_offset = in.get<Vec3>();
  e.tangential_slip = in.get<Vec3>();
  s.flags = in.get<std::uint8_t>();
  if ((s.flags & ~ContactState::known_flags) != 0) {
    in.fail(fmt::format("contact history flags {:#x} hold unknown bits", s.flags));
  }
}

void pack_record(BinaryWriter& out, const PairHistoryRecord& r) {
  out.put(r.owner);
  out.put(r.other);
  pack_contact_state(out, r.state, r.sweep);
}

PairHistoryRecord unpack_pair_record(BinaryReader& in) {
  PairHistoryRecord r;
  r.owner = in.get<ParticleId>();
  r.other = in.get<ParticleId>();
  unpack_contact_state(in, r.state, r.sweep);
  if (r.owner == invalid_particle_id || r.other == invalid_particle_id || r.owner == r.other) {
    in.fail(
        fmt::format("pair history record ({}, {}) does not name two particles", r.owner, r.other));
  }
  return r;
}

void pack_record(BinaryWriter& out, const WallHistoryRecord& r) {
  out.put(r.particle);
  out.put(r.wall);
  out.put(r.facet);
  pack_contact_state(out, r.state, r.sweep);
}

WallHistoryRecord unpack_wall_record(BinaryReader& in) {
  WallHistoryRecord r;
  r.particle = in.get<ParticleId>();
  r.wall = in.get<std::uint32_t>();
  r.facet = in.get<std::uint32_t>();
  unpack_contact_state(in, r.state, r.sweep);
  if (r.particle == invalid_particle_id)
    in.fail("wall history record of the reserved particle id");
  return r;
}

} // namespace granudrum
