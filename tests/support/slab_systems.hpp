// Seeded random polydisperse systems for the decomposition tests (radii 5, 15, 25 um in equal
// volume per class, every particle field random), bitwise particle comparison, store subsets.
#pragma once

#include "granudrum/contact/history_record.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/core/rng.hpp"
#include "granudrum/core/vec3.hpp"
#include "granudrum/neighbor/verlet_list.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace granudrum::testing {

inline constexpr std::array<double, 3> class_radii_m = {5e-6, 15e-6, 25e-6};
inline constexpr double system_density = 3500.0; // kg/m^3
inline constexpr double liquid_content = 0.09;   // w: V_l = w V_g (docs/study.md §3)

/// `n` particles with centres uniform in [0, box] (overlaps allowed: no physics here), radii of
/// the three classes with the same total volume per class (number ~ R^-3), ids 3 k + 7 (not
/// the storage index), random velocity, angular velocity, force and torque, 30 % wet with
/// V_l = w V_g, 5 % with their rotation locked (inverse inertia 0).
inline ParticleStore random_polydisperse(std::size_t n, const Vec3& box, std::uint64_t seed) {
  Rng rng(seed);
  ParticleStore p;
  double inv_cube_sum = 0.0;
  for (double r : class_radii_m)
    inv_cube_sum += 1.0 / (r * r * r);
  const auto random_vec = [&rng](double scale) {
    return Vec3{rng.uniform(-scale, scale), rng.uniform(-scale, scale), rng.uniform(-scale, scale)};
  };
  for (std::size_t k = 0; k < n; ++k) {
    double u = rng.uniform() * inv_cube_sum, radius = class_radii_m.back();
    for (double r : class_radii_m) {
      u -= 1.0 / (r * r * r);
      if (u < 0.0) {
        radius = r;
        break;
      }
    }
    const double volume = 4.0 / 3.0 * pi * radius * radius * radius;
    const Vec3 x{rng.uniform(0.0, box.x), rng.uniform(0.0, box.y), rng.uniform(0.0, box.z)};
    const auto id = static_cast<ParticleId>(3 * k + 7);
    p.add_with_id(id, x, radius, system_density * volume);
    const std::size_t i = p.size() - 1;
    p.velocity()[i] = random_vec(0.1);
    p.angular_velocity()[i] = random_vec(1e3);
    p.force()[i] = random_vec(1e-6);
    p.torque()[i] = random_vec(1e-11);
    if (rng.uniform() < 0.3) {
      p.wet()[i] = 1;
      p.liquid_volume()[i] = liquid_content * volume;
    }
    if (rng.uniform() < 0.05)
      p.inv_inertia()[i] = 0.0;
  }
  return p;
}

inline bool same_bits(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}
inline bool same_bits(const Vec3& a, const Vec3& b) {
  return same_bits(a.x, b.x) && same_bits(a.y, b.y) && same_bits(a.z, b.z);
}

/// Every field of particle i of a and particle j of b, bit for bit.
inline bool same_particle(const ParticleStore& a, std::size_t i, const ParticleStore& b,
                          std::size_t j) {
  return a.id()[i] == b.id()[j] && a.wet()[i] == b.wet()[j] &&
         same_bits(a.position()[i], b.position()[j]) &&
         same_bits(a.velocity()[i], b.velocity()[j]) &&
         same_bits(a.angular_velocity()[i], b.angular_velocity()[j]) &&
         same_bits(a.force()[i], b.force()[j]) && same_bits(a.torque()[i], b.torque()[j]) &&
         same_bits(a.radius()[i], b.radius()[j]) && same_bits(a.mass()[i], b.mass()[j]) &&
         same_bits(a.inv_mass()[i], b.inv_mass()[j]) &&
         same_bits(a.inv_inertia()[i], b.inv_inertia()[j]) &&
         same_bits(a.liquid_volume()[i], b.liquid_volume()[j]);
}

inline bool same_state(const ContactState& a, const ContactState& b) {
  return same_bits(a.tangential_spring, b.tangential_spring) &&
         same_bits(a.bridge_volume, b.bridge_volume) && same_bits(a.bridge_age, b.bridge_age) &&
         a.flags == b.flags;
}
inline bool same_sweep(const ContactSweepState& a, const ContactSweepState& b) {
  return same_bits(a.drift_offset, b.drift_offset) && same_bits(a.contact_force, b.contact_force) &&
         same_bits(a.rolling_torque, b.rolling_torque) &&
         same_bits(a.tangential_offset, b.tangential_offset) &&
         same_bits(a.tangential_slip, b.tangential_slip);
}
/// Both parts of two records' histories, bit for bit.
template <class Record>
bool same_history(const Record& a, const Record& b) {
  return same_state(a.state, b.state) && same_sweep(a.sweep, b.sweep);
}

/// Copies particle i of `from` to the end of `to`, every field, without the packing code.
inline void copy_particle(const ParticleStore& from, std::size_t i, ParticleStore& to) {
  to.add_with_id(from.id()[i], from.position()[i], from.radius()[i], from.mass()[i]);
  const std::size_t j = to.size() - 1;
  to.velocity()[j] = from.velocity()[i];
  to.angular_velocity()[j] = from.angular_velocity()[i];
  to.force()[j] = from.force()[i];
  to.torque()[j] = from.torque()[i];
  to.inv_inertia()[j] = from.inv_inertia()[i];
  to.wet()[j] = from.wet()[i];
  to.liquid_volume()[j] = from.liquid_volume()[i];
}

/// The particles of `from` for which keep(storage index) holds, in storage order.
template <class Keep>
ParticleStore subset(const ParticleStore& from, Keep keep) {
  ParticleStore to;
  for (std::size_t i = 0; i < from.size(); ++i) {
    if (keep(i))
      copy_particle(from, i, to);
  }
  return to;
}

/// A random history state: a touching pair's spring, a bridge's volume and age (and the flag
/// of the exact step's offsets, which random_sweep gives).
inline ContactState random_state(Rng& rng, bool touching, bool bridged) {
  ContactState s;
  s.tangential_spring = {rng.uniform(-1e-7, 1e-7), rng.uniform(-1e-7, 1e-7),
                         rng.uniform(-1e-7, 1e-7)};
  if (bridged) {
    s.bridge_volume = rng.uniform(1e-17, 1e-15);
    s.bridge_age = rng.uniform(0.0, 1e-3);
  }
  s.flags = static_cast<std::uint8_t>((touching ? ContactState::in_contact : 0) |
                                      (bridged ? ContactState::has_bridge : 0));
  if (touching)
    s.flags |= ContactState::tangential_offset_valid;
  return s;
}

/// The rest of a random history: a touching pair's force and the exact pair step's offsets
/// (integrate/dissipative_step.cpp).
inline ContactSweepState random_sweep(Rng& rng, bool touching) {
  ContactSweepState e;
  e.contact_force = {rng.uniform(-1e-5, 1e-5), rng.uniform(-1e-5, 1e-5), rng.uniform(-1e-5, 1e-5)};
  if (touching) {
    e.tangential_offset = {rng.uniform(-1e-3, 1e-3), rng.uniform(-1e-3, 1e-3), 0.0};
    e.tangential_slip = {rng.uniform(-1e-9, 1e-9), 0.0, rng.uniform(-1e-9, 1e-9)};
  }
  return e;
}

/// Records for the pairs of `p` closer than their reach (gap <= `reach_gap_m`), each owned per
/// VerletList::owns; a random share touching and, for wet-wet pairs, bridged. Brute force.
inline std::vector<PairHistoryRecord> random_pair_records(const ParticleStore& p,
                                                          double reach_gap_m, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<PairHistoryRecord> records;
  for (std::size_t i = 0; i < p.size(); ++i) {
    for (std::size_t j = i + 1; j < p.size(); ++j) {
      const double gap = norm(p.position()[i] - p.position()[j]) - p.radius()[i] - p.radius()[j];
      if (gap > reach_gap_m)
        continue;
      const bool bridged = p.wet()[i] != 0 && p.wet()[j] != 0 && rng.uniform() < 0.8;
      const bool touching = gap <= 0.0;
      if (!bridged && !touching)
        continue;
      const bool i_owns = VerletList::owns(p.radius()[i], p.id()[i], p.radius()[j], p.id()[j]);
      const std::size_t owner = i_owns ? i : j, other = i_owns ? j : i;
      // (a braced list is evaluated left to right: the draws come in this order)
      records.push_back({p.id()[owner], p.id()[other], random_state(rng, touching, bridged),
                         random_sweep(rng, touching)});
    }
  }
  return records;
}

} // namespace granudrum::testing
