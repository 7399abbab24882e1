// Flat byte layout of whole particles and of their history records for the messages between
// ranks: every ParticleStore field bit for bit, keyed by the global id; malformed input is an
// Error.
#pragma once

#include "granudrum/contact/history_record.hpp"
#include "granudrum/core/binary_io.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <cstddef>
#include <cstdint>

namespace granudrum {

/// What a buffer carries; its header names it, and a reader expecting another kind refuses it.
enum class PackKind : std::uint32_t {
  migration = 1,        ///< owned particles changing rank, with their pair and wall history
  ghosts = 2,           ///< copies of particles for another rank's halo
  ghost_update = 3,     ///< position, velocity, angular velocity of the same ghosts, in list order
  ghost_records = 4,    ///< the pair history records owned by the particles sent as ghosts
  ghost_velocities = 5, ///< velocity and angular velocity of the same ghosts, in list order
  ghost_values = 6,     ///< one double per ghost (e.g. its bridge count), in list order
};

/// Bytes of one packed particle: id, wet flag, position, velocity, angular velocity, force,
/// torque, radius, mass, inverse inertia, liquid volume. The inverse mass is 1 / mass, which
/// the receiver recomputes bit for bit.
inline constexpr std::size_t packed_particle_bytes = 4 + 1 + 5 * 24 + 4 * 8;
/// Bytes of one pair's history (ContactState and ContactSweepState): tangential spring, bridge
/// volume and age, contact force, drift offset, rolling torque, tangential offset and slip, flags.
inline constexpr std::size_t packed_contact_state_bytes = 24 + 8 + 8 + 24 + 8 + 24 + 24 + 24 + 1;
inline constexpr std::size_t packed_pair_record_bytes = 4 + 4 + packed_contact_state_bytes;
inline constexpr std::size_t packed_wall_record_bytes = 4 + 4 + 4 + packed_contact_state_bytes;
/// Bytes of one ghost update: position, velocity, angular velocity.
inline constexpr std::size_t packed_ghost_update_bytes = 3 * 24;
/// Bytes of one ghost velocity update: velocity, angular velocity, force.
inline constexpr std::size_t packed_ghost_velocity_bytes = 3 * 24;
/// Bytes of one ghost value.
inline constexpr std::size_t packed_ghost_value_bytes = 8;
/// Bytes of a buffer's header and count.
inline constexpr std::size_t pack_header_bytes = 16;

/// The buffer header: a magic number and the kind.
void put_pack_header(BinaryWriter& out, PackKind kind);
/// Reads and checks the header; an Error when it is not a granudrum buffer of this kind.
void check_pack_header(BinaryReader& in, PackKind kind);
void put_pack_count(BinaryWriter& out, std::size_t count);
/// Reads a count of items of `item_bytes` each; an Error when they cannot fit in what is left.
std::size_t get_pack_count(BinaryReader& in, std::size_t item_bytes);

void pack_particle(BinaryWriter& out, const ParticleStore& particles, std::size_t index);
/// Appends the particle read from `in` to `particles` and returns its storage index; an Error
/// (naming the buffer and offset) for a reserved or duplicate id, a radius or mass that is not
/// positive, or a wet flag other than 0 or 1.
std::size_t unpack_particle(BinaryReader& in, ParticleStore& particles);

void pack_contact_state(BinaryWriter& out, const ContactState& state,
                        const ContactSweepState& sweep);
/// An Error for flag bits that ContactState does not define.
void unpack_contact_state(BinaryReader& in, ContactState& state, ContactSweepState& sweep);

void pack_record(BinaryWriter& out, const PairHistoryRecord& record);
/// An Error for an invalid id or a pair of a particle with itself.
PairHistoryRecord unpack_pair_record(BinaryReader& in);
void pack_record(BinaryWriter& out, const WallHistoryRecord& record);
WallHistoryRecord unpack_wall_record(BinaryReader& in);

} // namespace granudrum
