// ContactTable: the history of every slot of a neighbour or facet list, in two arrays of one
// length: the part the force loop reads of every slot and the part only a contact's sweep needs.
#pragma once

#include "granudrum/contact/contact_state.hpp"

#include <cstddef>
#include <span>
#include <utility>
#include <vector>

namespace granudrum {

/// Slot s holds states()[s] and sweeps()[s]. Split so that the force loop, which reads the flags
/// of every slot (about 15 per particle, most of them not touching), walks 48 bytes a slot
/// instead of 152 (docs/ARCHITECTURE.md, "Contact history").
class ContactTable {
public:
  /// n empty slots.
  void assign(std::size_t n) {
    states_.assign(n, ContactState{});
    sweeps_.assign(n, ContactSweepState{});
  }
  std::size_t size() const { return states_.size(); }

  ContactState& state(std::size_t s) { return states_[s]; }
  const ContactState& state(std::size_t s) const { return states_[s]; }
  ContactSweepState& sweep(std::size_t s) { return sweeps_[s]; }
  const ContactSweepState& sweep(std::size_t s) const { return sweeps_[s]; }

  std::span<ContactState> states() { return states_; }
  std::span<const ContactState> states() const { return states_; }
  std::span<const ContactSweepState> sweeps() const { return sweeps_; }

  void set(std::size_t s, const ContactState& state, const ContactSweepState& sweep) {
    states_[s] = state;
    sweeps_[s] = sweep;
  }
  /// Slot `to` takes the history of slot `from` of `other` (the remap at a rebuild).
  void copy_from(std::size_t to, const ContactTable& other, std::size_t from) {
    states_[to] = other.states_[from];
    sweeps_[to] = other.sweeps_[from];
  }
  void swap(ContactTable& other) noexcept {
    states_.swap(other.states_);
    sweeps_.swap(other.sweeps_);
  }

private:
  std::vector<ContactState> states_;
  std::vector<ContactSweepState> sweeps_;
};

} // namespace granudrum
