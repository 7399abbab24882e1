// The history of one pair (particle-particle or particle-facet), in two parts: what the force
// loop reads of every neighbour slot (ContactState) and what only a contact's sweep needs
// (ContactSweepState). contact/contact_table.hpp keeps the first for every slot, the second only
// for a slot that touched.
#pragma once

#include "granudrum/core/vec3.hpp"

#include <cstdint>

namespace granudrum {

/// What the dissipative sweep keeps of a contact between steps: the exact step's offsets, the
/// rolling spring and the recorded contact force. Apart from the slots it is read only where a
/// contact is, so the force loop, which visits every slot, does not stream it
/// (docs/ARCHITECTURE.md).
struct ContactSweepState {
  /// The exact normal motion's rate minus the drift rate the step used (m/s), kept across a
  /// step where the contact began, ended or was clamped (flag offset_valid): the next step
  /// continues from the exact velocity (integrate/dissipative_step, docs/models.md).
  double drift_offset = 0.0;
  /// Contact force on the owner i at the last step (N): elastic normal plus the dashpot's
  /// normal share, and the tangential spring-dashpot force after the Coulomb cap. Written by
  /// the dissipative step; zero when not touching.
  Vec3 contact_force{};
  /// Rolling resistance torque M_r on the owner i (N m; -M_r on j), in the current tangent
  /// plane: the rolling spring of models/rolling_resistance.hpp, written by the dissipative step
  /// after its cap. Zero without rolling resistance and when not touching.
  Vec3 rolling_torque{};
  /// The exact tangential motion's velocity at the contact point minus the one the sweep will
  /// find there (m/s, flag tangential_offset_valid): the contact impulse of the last step minus
  /// its time average, over m_t. An isolated contact's next step continues from the exact
  /// velocity, and a contact that opened inside the step leaves with it (docs/models.md).
  Vec3 tangential_offset{};
  /// The slip of the spring over the coming step that the exact step found (m, flag
  /// tangential_offset_valid): the next sweep adds it to the spring the force loop grew by the
  /// drift, which moved the contact point by the exact displacement (docs/models.md).
  Vec3 tangential_slip{};
};

struct ContactState {
  /// What the slot holds (the constants below). First, with the spring and the bridge after it:
  /// this record is what the force loop reads of every neighbour slot.
  std::uint8_t flags = 0;
  /// The padding after the flags, named and zeroed: checkpoints store the table as raw bytes,
  /// and unnamed padding would carry whatever the memory held (two identical runs would write
  /// different files).
  std::uint8_t reserved[7] = {};
  /// Tangential spring displacement delta_t (m), as seen from the owner i: the force on i is
  /// -k_t delta_t. Kept in the current tangent plane (docs/study.md §2). Orientation is fixed
  /// because the owner of a pair never changes (VerletList::owns); a facet contact is always owned
  /// by the particle.
  Vec3 tangential_spring{};
  /// Liquid bridge volume V_b (m^3) while a bridge exists (docs/study.md §3); symmetric in i and j.
  double bridge_volume = 0.0;
  /// Simulated time (s) since the bridge formed.
  double bridge_age = 0.0;

  static constexpr std::uint8_t in_contact = 1;
  static constexpr std::uint8_t has_bridge = 2;
  /// The sweep integrated this contact at the last step (it is not new).
  static constexpr std::uint8_t swept = 4;
  /// drift_offset holds the exact rate's offset (after an event inside the last step).
  static constexpr std::uint8_t offset_valid = 8;
  /// The last step ended with the contact clamped (overlapping, exerting nothing).
  static constexpr std::uint8_t clamped = 16;
  /// tangential_offset holds the exact tangential motion's offset (the last step was exact).
  static constexpr std::uint8_t tangential_offset_valid = 32;
  /// Every bit above: a stored or received record with another bit set is not one of ours.
  static constexpr std::uint8_t known_flags =
      in_contact | has_bridge | swept | offset_valid | clamped | tangential_offset_valid;

  bool touching() const { return (flags & in_contact) != 0; }
  bool bridged() const { return (flags & has_bridge) != 0; }
  /// The contact ended (the pair no longer touches): its tangential and rolling history go with
  /// it (docs/study.md §2: the history lives exactly as long as the contact); a bridge may outlive
  /// it. The exit velocity's offsets stay for the sweep that gives it (separating()).
  void end_contact(ContactSweepState& sweep) {
    tangential_spring = {};
    sweep.tangential_slip = {};
    sweep.contact_force = {};
    sweep.rolling_torque = {};
    flags &= static_cast<std::uint8_t>(~(in_contact | swept | clamped));
  }
  /// The exact tangential step's offset and slip are no longer wanted (the exit velocity was given,
  /// or another scheme takes the contact over).
  void drop_tangential_offset(ContactSweepState& sweep) {
    sweep.tangential_offset = {};
    sweep.tangential_slip = {};
    flags &= static_cast<std::uint8_t>(~tangential_offset_valid);
  }
  /// The exit velocity of a contact that opened inside the last step is still to be given.
  bool separating() const { return (flags & (in_contact | offset_valid)) == offset_valid; }
  /// Holds history worth keeping.
  bool active() const { return (flags & (in_contact | has_bridge | offset_valid)) != 0; }
};

static_assert(sizeof(ContactState) == 48 && sizeof(ContactSweepState) == 104,
              "the checkpoint stores each slot's history as 48 + 104 raw bytes");

} // namespace granudrum
