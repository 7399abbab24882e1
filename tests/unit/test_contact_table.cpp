// The contact history's storage: a slot's sweep record exists only once it is written, reads as
// zero before, survives chunk boundaries and threads taking records at once; the sweep's pair
// list keeps its order across chunks.
#include "granudrum/contact/contact_table.hpp"
#include "granudrum/integrate/dissipative_pair_list.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <set>
#include <vector>

namespace granudrum {
namespace {

bool all_zero(const ContactSweepState& e) {
  const ContactSweepState none{};
  return std::memcmp(&e, &none, sizeof e) == 0;
}

TEST(ContactTable, ASlotWithoutARecordReadsZeroAndTakesOneWhenWritten) {
  ContactTable t;
  t.assign(10);
  EXPECT_EQ(t.sweep_records(), 0u);
  EXPECT_TRUE(all_zero(t.sweep(3)));
  EXPECT_FALSE(t.has_sweep_record(3));
  t.sweep_to_write(3).drift_offset = 0.5;
  EXPECT_TRUE(t.has_sweep_record(3));
  EXPECT_EQ(t.sweep_records(), 1u);
  EXPECT_EQ(t.sweep(3).drift_offset, 0.5);
  // Written again: the same record, no new one.
  t.sweep_to_write(3).contact_force = {1.0, 2.0, 3.0};
  EXPECT_EQ(t.sweep_records(), 1u);
  EXPECT_EQ(t.sweep(3).drift_offset, 0.5);
  EXPECT_EQ(t.sweep(3).contact_force.z, 3.0);
  EXPECT_TRUE(all_zero(t.sweep(4)));
}

TEST(ContactTable, SetTakesARecordOnlyForNonZeroBytes) {
  ContactTable t;
  t.assign(4);
  ContactState state;
  state.flags = ContactState::has_bridge;
  state.bridge_volume = 1e-18;
  t.set(0, state, ContactSweepState{});
  EXPECT_EQ(t.state(0).bridge_volume, 1e-18);
  EXPECT_FALSE(t.has_sweep_record(0));
  // A negative zero is not the zero record: a checkpoint must give back its bytes.
  ContactSweepState negative_zero;
  negative_zero.drift_offset = -0.0;
  t.set(1, state, negative_zero);
  ASSERT_TRUE(t.has_sweep_record(1));
  EXPECT_TRUE(std::signbit(t.sweep(1).drift_offset));
  // A slot that has a record takes a zero one into it (it must read zero afterwards).
  ContactSweepState some;
  some.tangential_slip = {1e-9, 0.0, 0.0};
  t.set(2, state, some);
  t.set(2, state, ContactSweepState{});
  EXPECT_TRUE(all_zero(t.sweep(2)));
}

TEST(ContactTable, ANewBuildForgetsTheRecordsAndGivesZeroedOnes) {
  ContactTable t;
  t.assign(3000); // three chunks of records
  for (std::size_t s = 0; s < 3000; ++s)
    t.sweep_to_write(s).drift_offset = static_cast<double>(s) + 1.0;
  EXPECT_EQ(t.sweep_records(), 3000u);
  for (std::size_t s = 0; s < 3000; s += 499)
    EXPECT_EQ(t.sweep(s).drift_offset, static_cast<double>(s) + 1.0);
  const std::size_t held = t.bytes();
  t.assign(3000);
  EXPECT_EQ(t.sweep_records(), 0u);
  EXPECT_EQ(t.bytes(), held); // the chunks are kept for the next build
  for (std::size_t s = 0; s < 3000; s += 7)
    EXPECT_TRUE(all_zero(t.sweep(s)));
  // A reused record comes back zeroed, not with the last build's values.
  EXPECT_TRUE(all_zero(t.sweep_to_write(2999)));
}

TEST(ContactTable, ThreadsTakingRecordsAtOnceGetDistinctOnes) {
  constexpr int slots = 20000;
  ContactTable t;
  t.assign(slots);
#pragma omp parallel for num_threads(4) schedule(static, 1)
  for (int s = 0; s < slots; ++s)
    t.sweep_to_write(static_cast<std::size_t>(s)).drift_offset = s;
  EXPECT_EQ(t.sweep_records(), static_cast<std::size_t>(slots));
  std::set<const ContactSweepState*> addresses;
  for (int s = 0; s < slots; ++s) {
    EXPECT_EQ(t.sweep(static_cast<std::size_t>(s)).drift_offset, s);
    addresses.insert(&t.sweep(static_cast<std::size_t>(s)));
  }
  EXPECT_EQ(addresses.size(), static_cast<std::size_t>(slots));
}

TEST(ContactTable, SwapExchangesStatesAndRecords) {
  ContactTable a, b;
  a.assign(2);
  b.assign(5);
  a.sweep_to_write(1).drift_offset = 7.0;
  a.swap(b);
  EXPECT_EQ(a.size(), 5u);
  EXPECT_EQ(b.size(), 2u);
  EXPECT_EQ(b.sweep(1).drift_offset, 7.0);
  EXPECT_EQ(a.sweep_records(), 0u);
  EXPECT_EQ(b.sweep_records(), 1u);
}

TEST(DissipativePairList, KeepsTheOrderAcrossChunksAndItsChunksWhenCleared) {
  DissipativePairList list;
  const std::size_t n = 2 * DissipativePairList::chunk_pairs + 5;
  for (std::size_t k = 0; k < n; ++k) {
    DissipativePair p;
    p.i = static_cast<std::uint32_t>(k);
    list.push_back(p);
  }
  ASSERT_EQ(list.size(), n);
  EXPECT_EQ(list.chunk_count(), 3u);
  EXPECT_EQ(list.chunk(2).size(), 5u);
  std::vector<std::uint32_t> seen;
  list.for_each([&](const DissipativePair& p) { seen.push_back(p.i); });
  ASSERT_EQ(seen.size(), n);
  for (std::size_t k = 0; k < n; ++k)
    EXPECT_EQ(seen[k], k);
  std::size_t in_chunks = 0;
  list.for_each_chunk([&](std::span<const DissipativePair> c) { in_chunks += c.size(); });
  EXPECT_EQ(in_chunks, n);
  list.clear();
  EXPECT_TRUE(list.empty());
  EXPECT_EQ(list.chunk_count(), 0u);
  DissipativePair p;
  p.i = 42;
  list.push_back(p);
  EXPECT_EQ(list.chunk(0).size(), 1u);
  EXPECT_EQ(list.chunk(0)[0].i, 42u);
}

} // namespace
} // namespace granudrum
