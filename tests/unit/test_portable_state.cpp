// PortableState (the checkpoint of a distributed run): its canonical order, a round trip through
// its bytes, and the refusal of states that would put history where it cannot belong.
#include "granudrum/core/error.hpp"
#include "granudrum/io/portable_state.hpp"

#include <gtest/gtest.h>

#include <string>

namespace granudrum {
namespace {

// Three particles (ids 0, 1, 2; particle 2 is the largest, so it owns its pairs), two pair
// records and two facet records, deliberately out of the canonical order.
PortableState small_state() {
  PortableState s;
  s.clock.time_s = 1.5e-3;
  s.clock.step = 42;
  s.clock.wall_angles_rad = {0.25};
  s.cuts_m = {1e-4};
  s.particles.add({0.0, 0.0, 0.0}, 10e-6, 2500.0);
  s.particles.add({20e-6, 0.0, 0.0}, 10e-6, 2500.0);
  s.particles.add({0.0, 25e-6, 0.0}, 15e-6, 2500.0);
  PairHistoryRecord a{2, 1, {}, {}}, b{2, 0, {}, {}};
  a.state.flags = ContactState::in_contact;
  b.state.flags = ContactState::has_bridge;
  b.state.bridge_volume = 1e-18;
  s.pairs = {a, b};
  WallHistoryRecord w1{1, 0, 7, {}, {}}, w0{0, 0, 3, {}, {}};
  w1.state.flags = w0.state.flags = ContactState::in_contact;
  s.walls = {w1, w0};
  return s;
}

std::string bytes_of(const PortableState& s) {
  BinaryWriter w;
  s.save(w);
  return w.take();
}

PortableState load_bytes(const std::string& bytes) {
  BinaryReader in(bytes, "portable state");
  return PortableState::load(in);
}

// The message of the Error that loading `s` throws, or "" when it loads.
std::string refusal(const PortableState& s) {
  try {
    load_bytes(bytes_of(s));
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(PortableState, SortedStateRoundTripsThroughItsBytes) {
  PortableState s = small_state();
  s.sort();
  EXPECT_EQ(s.pairs[0].other, 0u); // (2, 0) before (2, 1)
  EXPECT_EQ(s.walls[0].particle, 0u);
  const std::string bytes = bytes_of(s);
  const PortableState back = load_bytes(bytes);
  EXPECT_EQ(bytes_of(back), bytes);
  EXPECT_EQ(back.clock.step, 42u);
  ASSERT_EQ(back.pairs.size(), 2u);
  EXPECT_EQ(back.pairs[0].state.bridge_volume, 1e-18);
  BinaryReader probe(bytes, "probe");
  EXPECT_TRUE(PortableState::next_is_portable(probe));
}

TEST(PortableState, RepeatedRecordsAreRefusedWhereverTheyStand) {
  PortableState pairs = small_state();
  pairs.pairs.push_back(pairs.pairs[1]); // (2, 0) again, apart from its twin
  pairs.pairs.push_back(pairs.pairs[0]);
  EXPECT_NE(refusal(pairs).find("a pair has two history records"), std::string::npos)
      << refusal(pairs);
  PortableState walls = small_state();
  walls.walls.push_back(walls.walls[0]);
  EXPECT_NE(refusal(walls).find("a facet contact has two history records"), std::string::npos)
      << refusal(walls);
  // The same particle on another facet is another contact.
  PortableState other_facet = small_state();
  other_facet.walls.push_back({1, 0, 8, {}, {}});
  EXPECT_EQ(refusal(other_facet), "");
}

TEST(PortableState, RecordsThatCannotBelongAreRefused) {
  PortableState unknown = small_state();
  unknown.pairs[0].other = 9;
  EXPECT_NE(refusal(unknown).find("not in the state"), std::string::npos) << refusal(unknown);
  PortableState not_owner = small_state();
  not_owner.pairs[0] = {1, 2, {}, {}}; // particle 2 is larger: the record belongs to it
  EXPECT_NE(refusal(not_owner).find("not held by the pair's owner"), std::string::npos)
      << refusal(not_owner);
  PortableState facet_of_nobody = small_state();
  facet_of_nobody.walls[0].particle = 5;
  EXPECT_NE(refusal(facet_of_nobody).find("names particle 5"), std::string::npos)
      << refusal(facet_of_nobody);
  PortableState cuts = small_state();
  cuts.cuts_m = {2e-4, 1e-4};
  EXPECT_NE(refusal(cuts).find("slab cuts"), std::string::npos) << refusal(cuts);
  const std::string bytes = bytes_of(small_state());
  EXPECT_THROW(load_bytes(bytes.substr(0, bytes.size() - 5)), Error);
  EXPECT_THROW(load_bytes("XXXX" + bytes.substr(4)), Error);
}

} // namespace
} // namespace granudrum
