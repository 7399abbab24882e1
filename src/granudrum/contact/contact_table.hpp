// ContactTable: the history of every slot of a neighbour or facet list: the part the force loop
// reads of every slot, and the sweep record that only a slot which touched needs, kept apart.
#pragma once

#include "granudrum/contact/contact_state.hpp"

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <span>
#include <vector>

namespace granudrum {

/// The sweep records of one table, in chunks whose addresses never move: the force loop's
/// threads take records at the same time (a new contact), and the dissipative step holds
/// pointers to them. Chunks are kept from one list build to the next, so a run allocates them
/// once (docs/ARCHITECTURE.md, "Contact history").
class SweepRecordPool {
public:
  static constexpr std::size_t chunk_records = 1024;

  SweepRecordPool() = default;
  SweepRecordPool(const SweepRecordPool&) = delete;
  SweepRecordPool& operator=(const SweepRecordPool&) = delete;
  SweepRecordPool(SweepRecordPool&& other) noexcept { swap(other); }
  SweepRecordPool& operator=(SweepRecordPool&& other) noexcept {
    swap(other);
    return *this;
  }
  ~SweepRecordPool() {
    for (std::size_t c = 0; c < chunk_count_; ++c)
      delete[] chunks_[c].load(std::memory_order_relaxed);
  }

  /// Forgets every record and makes room for up to `records` (not thread-safe: between loops).
  void reset(std::size_t records) {
    next_.store(0, std::memory_order_relaxed);
    const std::size_t need = (records + chunk_records - 1) / chunk_records;
    if (need <= chunk_count_)
      return;
    auto grown = std::make_unique<std::atomic<ContactSweepState*>[]>(need);
    for (std::size_t c = 0; c < need; ++c)
      grown[c].store(c < chunk_count_ ? chunks_[c].load(std::memory_order_relaxed) : nullptr,
                     std::memory_order_relaxed);
    chunks_ = std::move(grown);
    chunk_count_ = need;
  }
  /// A zeroed record's index; safe to call from several threads at once. A table never takes
  /// more records than it has slots (each slot at most one per build), the room reset() made.
  std::uint32_t allocate() {
    const std::uint32_t k = next_.fetch_add(1, std::memory_order_relaxed);
    ContactSweepState* const chunk = chunk_for(k / chunk_records);
    chunk[k % chunk_records] = ContactSweepState{};
    return k;
  }
  // Relaxed: a record's chunk was made visible to this thread when it took the record
  // (chunk_for), or at the barrier that ended the loop that took it; a chunk never moves.
  ContactSweepState& at(std::uint32_t k) {
    return chunks_[k / chunk_records].load(std::memory_order_relaxed)[k % chunk_records];
  }
  const ContactSweepState& at(std::uint32_t k) const {
    return chunks_[k / chunk_records].load(std::memory_order_relaxed)[k % chunk_records];
  }
  /// Records taken since the last reset.
  std::size_t size() const { return next_.load(std::memory_order_relaxed); }
  /// Bytes held in chunks.
  std::size_t bytes() const {
    std::size_t held = 0;
    for (std::size_t c = 0; c < chunk_count_; ++c)
      held += chunks_[c].load(std::memory_order_relaxed) ? chunk_records : 0;
    return held * sizeof(ContactSweepState);
  }

  void swap(SweepRecordPool& other) noexcept {
    chunks_.swap(other.chunks_);
    std::swap(chunk_count_, other.chunk_count_);
    const std::uint32_t mine = next_.load(std::memory_order_relaxed);
    next_.store(other.next_.load(std::memory_order_relaxed), std::memory_order_relaxed);
    other.next_.store(mine, std::memory_order_relaxed);
  }

private:
  // The first thread to reach a chunk that does not exist yet makes it; one that loses the
  // race frees its own and takes the winner's.
  ContactSweepState* chunk_for(std::size_t c) {
    ContactSweepState* chunk = chunks_[c].load(std::memory_order_acquire);
    if (chunk != nullptr)
      return chunk;
    auto* fresh = new ContactSweepState[chunk_records];
    if (chunks_[c].compare_exchange_strong(chunk, fresh, std::memory_order_acq_rel))
      return fresh;
    delete[] fresh;
    return chunk;
  }

  std::unique_ptr<std::atomic<ContactSweepState*>[]> chunks_;
  std::size_t chunk_count_ = 0;
  std::atomic<std::uint32_t> next_{0};
};

/// Slot s holds state(s) and sweep(s). The states are one array, which the force loop walks (about
/// 3 slots per particle, most of them not touching); a slot's sweep record exists only once the
/// slot has touched (or was given a non-zero record): 0.1-0.2 per particle in a flowing drum, under
/// 2 in a dense resting bed. A slot without one reads as a zero record (docs/ARCHITECTURE.md).
class ContactTable {
public:
  /// n empty slots.
  void assign(std::size_t n) {
    states_.assign(n, ContactState{});
    records_.assign(n, 0);
    pool_.reset(n);
  }
  std::size_t size() const { return states_.size(); }

  ContactState& state(std::size_t s) { return states_[s]; }
  const ContactState& state(std::size_t s) const { return states_[s]; }
  /// Slot s's sweep record, a zero one where the slot has none.
  const ContactSweepState& sweep(std::size_t s) const {
    return records_[s] != 0 ? pool_.at(records_[s] - 1) : no_record;
  }
  /// Slot s's sweep record to write, taken from the pool where the slot has none. Threads may call
  /// it at once for different slots.
  ContactSweepState& sweep_to_write(std::size_t s) {
    std::uint32_t& record = records_[s];
    if (record == 0)
      record = pool_.allocate() + 1;
    return pool_.at(record - 1);
  }
  bool has_sweep_record(std::size_t s) const { return records_[s] != 0; }
  /// Sweep records held (slots that touched since the list was built).
  std::size_t sweep_records() const { return pool_.size(); }
  /// Bytes this table holds: the states, the record indices and the pool's chunks.
  std::size_t bytes() const {
    return states_.capacity() * sizeof(ContactState) + records_.capacity() * sizeof(std::uint32_t) +
           pool_.bytes();
  }

  std::span<ContactState> states() { return states_; }
  std::span<const ContactState> states() const { return states_; }

  /// Slot s takes `state` and `sweep`; a record of zero bytes takes no room (threads may call it at
  /// once for different slots).
  void set(std::size_t s, const ContactState& state, const ContactSweepState& sweep) {
    states_[s] = state;
    if (is_zero(sweep) && records_[s] == 0)
      return;
    sweep_to_write(s) = sweep;
  }
  void swap(ContactTable& other) noexcept {
    states_.swap(other.states_);
    records_.swap(other.records_);
    pool_.swap(other.pool_);
  }

private:
  // Byte for byte, so that a -0.0 is kept and a checkpoint round-trips exactly.
  static bool is_zero(const ContactSweepState& sweep) {
    return std::memcmp(&sweep, &no_record, sizeof(ContactSweepState)) == 0;
  }
  /// What a slot without a record reads.
  static constexpr ContactSweepState no_record{};

  std::vector<ContactState> states_;
  /// 1 + the pool index of each slot's sweep record, 0 for none.
  std::vector<std::uint32_t> records_;
  SweepRecordPool pool_;
};

} // namespace granudrum
