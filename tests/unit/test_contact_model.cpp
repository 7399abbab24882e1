// The contact model (contact/contact_model.hpp): what a touching contact and a bridge give, the
// one Coulomb cap, the laws' energies, and the table from configuration to model.
#include "granudrum/contact/contact_model.hpp"
#include "granudrum/models/coulomb.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace granudrum {
namespace {

// Two 10 um spheres overlapping by 0.1 um, sliding past each other at 1 mm/s.
PairGeometry touching_pair() {
  PairGeometry g;
  g.normal = {1.0, 0.0, 0.0};
  g.gap = -1e-7;
  g.radius_i = g.radius_j = 5e-6;
  g.branch_i = g.branch_j = 5e-6 - 0.5e-7;
  g.contact_velocity = {0.0, 1e-3, 0.0};
  return g;
}

ContactLaw study_law() {
  ContactLaw law;
  law.normal.k_n = 100.0;
  law.tangential.k_t = 80.0;
  law.tangential.mu = 0.5;
  law.gamma_n = 5e-5;
  law.gamma_t = 4e-5;
  return law;
}

TEST(ContactModel, TouchingContactGivesItsSpringAndFillsTheSweepPair) {
  const auto model = dry_contact_model<DryContactModel>(study_law());
  const PairGeometry g = touching_pair();
  ContactState h;
  ContactSweepState sweep;
  DissipativePair p;
  const auto f = model.touch(g, h, sweep, 0.0, 1e-7, DissipationScheme::Implicit, p);
  EXPECT_DOUBLE_EQ(f.normal, 100.0 * 1e-7); // k_n overlap
  EXPECT_EQ(f.tangential, Vec3{});          // the implicit sweep applies it
  EXPECT_TRUE(h.touching());
  EXPECT_DOUBLE_EQ(h.tangential_spring.y, 1e-3 * 1e-7); // grown by v_t dt
  EXPECT_EQ(p.history, &h);
  EXPECT_EQ(p.sweep, &sweep);
  EXPECT_DOUBLE_EQ(p.elastic_normal, 1e-5);
  EXPECT_DOUBLE_EQ(p.k_t, 80.0);
  EXPECT_DOUBLE_EQ(p.gamma_n, 5e-5);
  EXPECT_DOUBLE_EQ(p.gamma_t, 4e-5);
  EXPECT_DOUBLE_EQ(p.mu, 0.5);
  EXPECT_DOUBLE_EQ(p.branch_i, g.branch_i);
}

TEST(ContactModel, ExplicitSchemeCapsTheSpringForceByCoulomb) {
  const auto model = dry_contact_model<DryContactModel>(study_law());
  ContactState h;
  ContactSweepState sweep;
  h.tangential_spring = {0.0, 1e-6, 0.0}; // k_t delta = 8e-5 N, far beyond mu f_n = 5e-6 N
  DissipativePair p;
  const auto f = model.touch(touching_pair(), h, sweep, 0.0, 1e-7, DissipationScheme::Explicit, p);
  EXPECT_NEAR(norm(f.tangential), 0.5 * 1e-5, 1e-18);
  EXPECT_LT(f.tangential.y, 0.0);                                   // opposes the spring
  EXPECT_NEAR(80.0 * norm(h.tangential_spring), 0.5 * 1e-5, 1e-18); // rescaled: sliding
  EXPECT_EQ(p.k_t, 0.0);                                            // nothing left for the sweep
}

TEST(ContactModel, CoulombCapScalesOntoTheConeOnlyOutsideIt) {
  Vec3 inside{3.0, 0.0, 0.0};
  EXPECT_FALSE(coulomb_cap(inside, 3.0).sliding);
  EXPECT_EQ(inside.x, 3.0);
  Vec3 outside{3.0, 4.0, 0.0};
  const CoulombOutcome c = coulomb_cap(outside, 2.5);
  EXPECT_TRUE(c.sliding);
  EXPECT_DOUBLE_EQ(c.scale, 0.5);
  EXPECT_DOUBLE_EQ(outside.x, 1.5);
  EXPECT_DOUBLE_EQ(outside.y, 2.0);
  Vec3 no_normal{1e-9, 0.0, 0.0};
  EXPECT_TRUE(coulomb_cap(no_normal, 0.0).sliding); // no normal force: nothing is transmitted
  EXPECT_EQ(no_normal.x, 0.0);
}

TEST(ContactModel, CapillaryEntersTheNormalForceAndOptionallyTheCap) {
  LiquidParameters liquid;
  liquid.enabled = true;
  liquid.coulomb_includes_capillary = true;
  const PairContactModel table = make_pair_model(study_law(), liquid);
  using Wet = LinearContactModel<RichefeuCapillary, NormalLubrication>;
  ASSERT_TRUE(std::holds_alternative<Wet>(table));
  const Wet& model = std::get<Wet>(table);
  const PairGeometry g = touching_pair();
  ContactState h;
  ContactSweepState sweep;
  double fc = 0.0, lub = 0.0;
  EXPECT_EQ(model.bridge(g, true, h, 1e-7, fc, lub), BridgeEvent::formed);
  EXPECT_TRUE(h.bridged());
  const double kappa = 2.0 * pi * 0.072 * std::cos(0.0698);
  EXPECT_NEAR(fc, -kappa * 5e-6, 1e-15);                    // -kappa R in contact
  EXPECT_NEAR(lub, 1.5 * pi * 25e-12 * 1e-3 / 5e-9, 1e-12); // 3/2 pi R^2 eta / delta_0
  DissipativePair p;
  const auto f = model.touch(g, h, sweep, fc, 1e-7, DissipationScheme::Implicit, p);
  EXPECT_DOUBLE_EQ(f.normal, 1e-5 + fc);
  EXPECT_DOUBLE_EQ(p.coulomb_extra, -fc);
}

TEST(ContactModel, BridgeBreaksBeyondTheRuptureDistance) {
  LiquidParameters liquid;
  liquid.enabled = true;
  using Wet = LinearContactModel<RichefeuCapillary, NormalLubrication>;
  const Wet model = std::get<Wet>(make_pair_model(study_law(), liquid));
  ContactState h;
  h.flags = ContactState::has_bridge;
  h.bridge_volume = 1e-18; // d_rupt = (1 + theta/2) 1 um
  PairGeometry g = touching_pair();
  double fc = 0.0, lub = 0.0;
  g.gap = 0.9e-6;
  EXPECT_EQ(model.bridge(g, false, h, 1e-7, fc, lub), BridgeEvent::none);
  EXPECT_LT(fc, 0.0);
  g.gap = 1.1e-6;
  EXPECT_EQ(model.bridge(g, false, h, 1e-7, fc, lub), BridgeEvent::ruptured);
  EXPECT_FALSE(h.bridged());
  EXPECT_EQ(h.bridge_volume, 0.0);
}

TEST(ContactModel, TableLeavesOutTheAbsentParts) {
  LiquidParameters liquid;
  EXPECT_TRUE(std::holds_alternative<DryContactModel>(make_pair_model(study_law(), liquid)));
  static_assert(!DryContactModel::forms_bridges);
  liquid.enabled = true;
  liquid.capillary = WillettCapillary{};
  liquid.lubrication.viscosity = 0.0;
  EXPECT_TRUE((std::holds_alternative<LinearContactModel<WillettCapillary, NoLubrication>>(
      make_pair_model(study_law(), liquid))));
}

TEST(ContactModel, LawsGiveTheirOwnEnergy) {
  const auto model = dry_contact_model<DryContactModel>(study_law());
  EXPECT_DOUBLE_EQ(model.normal_energy(2e-7), 0.5 * 100.0 * 4e-14);
  EXPECT_EQ(model.normal_energy(-1e-7), 0.0); // apart: nothing stored
  ContactState h;
  h.tangential_spring = {0.0, 3e-8, 4e-8};
  EXPECT_DOUBLE_EQ(model.tangential_energy(h), 0.5 * 80.0 * 25e-16);
}

TEST(ContactModel, EndingAContactClearsItsTangentialHistoryButKeepsTheBridge) {
  ContactState h;
  h.flags = ContactState::in_contact | ContactState::has_bridge;
  h.tangential_spring = {1.0, 2.0, 3.0};
  ContactSweepState sweep;
  sweep.contact_force = {4.0, 5.0, 6.0};
  sweep.drift_offset = 7.0; // the exit velocity's offset stays for the sweep
  h.bridge_volume = 1e-18;
  h.end_contact(sweep);
  EXPECT_FALSE(h.touching());
  EXPECT_TRUE(h.bridged());
  EXPECT_EQ(h.tangential_spring, Vec3{});
  EXPECT_EQ(sweep.contact_force, Vec3{});
  EXPECT_EQ(sweep.drift_offset, 7.0);
  EXPECT_EQ(h.bridge_volume, 1e-18);
}

} // namespace
} // namespace granudrum
