// The rolling resistance law (models/rolling_resistance.hpp) and its step (apply_rolling) on
// hand-worked values: the backward-Euler update, the cap, the tangent-plane projection, the
// pairwise opposite torques, the turn of the stored torque, its energy, and the model choice.
#include "granudrum/contact/contact_model.hpp"
#include "granudrum/integrate/dissipative_step.hpp"
#include "granudrum/integrate/stability.hpp"
#include "granudrum/io/simulation_state.hpp"
#include "granudrum/parallel/particle_pack.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sim/simulation.hpp"
#include "granudrum/walls/facet_mesh.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>
#include <vector>

namespace granudrum {
namespace {

constexpr double dt = 1e-7;

struct Bodies {
  std::vector<Vec3> v{Vec3{}, Vec3{}}, w;
  std::vector<double> inv_m{1.0, 1.0}, inv_i;
  std::vector<Vec3> force{Vec3{}, Vec3{}};
  std::vector<std::uint32_t> contacts{1, 1};
  DissipativeState state() { return {v, w, inv_m, inv_i, force, contacts}; }
};

DissipativePair rolling_pair(ContactSweepState& h, bool wall, double k_r, double arm) {
  DissipativePair p;
  p.i = 0;
  p.j = wall ? DissipativePair::wall_partner : 1;
  p.normal = {0.0, 1.0, 0.0};
  p.sweep = &h;
  p.k_r = k_r;
  p.rolling_arm = arm;
  return p;
}

TEST(RollingLaw, StiffnessRadiusCapAndEnergy) {
  const EpsdRolling law{0.1, 80.0};
  EXPECT_DOUBLE_EQ(rolling_radius(5e-6, 5e-6, false), 2.5e-6); // R_i R_j / (R_i + R_j)
  EXPECT_DOUBLE_EQ(rolling_radius(5e-6, 20e-6, false), 4e-6);
  EXPECT_DOUBLE_EQ(rolling_radius(5e-6, 0.0, true), 5e-6);  // a wall: R_r = R_i
  EXPECT_DOUBLE_EQ(law.stiffness(2.5e-6), 80.0 * 6.25e-12); // k_t R_r^2
  EXPECT_DOUBLE_EQ(law.cap_arm(2.5e-6), 2.5e-7);            // mu_r R_r
  // |M|^2 / (2 k_r): M = 5e-12 N m, k_r = 5e-10 N m -> 2.5e-14 J.
  EXPECT_DOUBLE_EQ(law.energy({3e-12, 0.0, 4e-12}, 2.5e-6), 25e-24 / (2.0 * 5e-10));
}

TEST(RollingLaw, BackwardEulerOnASpinningSphereOnAWall) {
  // A wall contact, I = 1e-20 kg m^2, k_r = 1e-9 N m: k_r dt^2 / I = 1e-3. Spin 10 rad/s about
  // z (in the tangent plane of n = y), no stored torque: omega' = omega / (1 + 1e-3) and the
  // stored torque M' = -k_r dt omega', the backward-Euler spring, uncapped.
  Bodies b;
  b.w = {Vec3{0.0, 0.0, 10.0}};
  b.inv_i = {1e20};
  ContactSweepState h;
  const double k_r = 1e-9;
  apply_rolling(rolling_pair(h, true, k_r, 1.0), b.state(), dt, 1.0);
  const double w_new = 10.0 / (1.0 + 1e-3);
  EXPECT_NEAR(b.w[0].z, w_new, 1e-12 * w_new);
  EXPECT_NEAR(h.rolling_torque.z, -k_r * dt * w_new, 1e-12 * k_r * dt * w_new);
  EXPECT_EQ(h.rolling_torque.x, 0.0);
}

TEST(RollingLaw, TwistAlongTheNormalIsNotResisted) {
  Bodies b;
  b.w = {Vec3{0.0, 7.0, 0.0}}; // along n = y: pure twist
  b.inv_i = {1e20};
  ContactSweepState h;
  apply_rolling(rolling_pair(h, true, 1e-9, 1.0), b.state(), dt, 1.0);
  EXPECT_EQ(b.w[0], (Vec3{0.0, 7.0, 0.0}));
  EXPECT_EQ(h.rolling_torque, Vec3{});
}

TEST(RollingLaw, TheCapHoldsTheTorqueAtMuRRrFn) {
  // A large stored torque against a cap of mu_r R_r f_n = 1e-6 m * 2e-9 N: the applied torque is
  // the cap, along the spring's direction, and the history keeps the capped value.
  Bodies b;
  b.w = {Vec3{}};
  b.inv_i = {1e20};
  ContactSweepState h;
  h.rolling_torque = {-1.0, 0.0, 0.0};
  const double arm = 1e-6, fn = 2e-9;
  apply_rolling(rolling_pair(h, true, 1e-9, arm), b.state(), dt, fn * dt);
  EXPECT_NEAR(h.rolling_torque.x, -arm * fn, 1e-12 * arm * fn);
  EXPECT_NEAR(b.w[0].x, -arm * fn * dt * 1e20, 1e-9 * arm * fn * dt * 1e20);
  EXPECT_EQ(h.rolling_torque.z, 0.0);
}

TEST(RollingLaw, APairGetsOppositeTorquesAndKeepsItsAngularMomentum) {
  // Two spheres (I_i = 1e-20, I_j = 4e-20 kg m^2) spinning against each other: the update is
  // +L on i and -L on j, so I_i omega_i + I_j omega_j is unchanged, and 1/I_eff = 1/I_i + 1/I_j
  // enters the denominator.
  Bodies b;
  b.w = {Vec3{3.0, 0.0, 0.0}, Vec3{-1.0, 0.0, 2.0}};
  b.inv_i = {1e20, 0.25e20};
  ContactSweepState h;
  const double k_r = 1e-9;
  const Vec3 before = b.w[0] * 1e-20 + b.w[1] * 4e-20;
  apply_rolling(rolling_pair(h, false, k_r, 1.0), b.state(), dt, 1.0);
  const Vec3 after = b.w[0] * 1e-20 + b.w[1] * 4e-20;
  EXPECT_NEAR(after.x, before.x, 1e-32);
  EXPECT_NEAR(after.z, before.z, 1e-32);
  // omega_r' = omega_r / (1 + k_r dt^2 (1/I_i + 1/I_j)) with omega_r = (4, 0, -2).
  const double f = 1.0 / (1.0 + k_r * dt * dt * 1.25e20);
  EXPECT_NEAR(b.w[0].x - b.w[1].x, 4.0 * f, 1e-12);
  EXPECT_NEAR(b.w[0].z - b.w[1].z, -2.0 * f, 1e-12);
}

TEST(RollingLaw, TheStoredTorqueTurnsIntoTheTangentPlaneKeepingItsLength) {
  const EpsdRolling law{0.1, 80.0};
  PairGeometry g;
  g.normal = {0.0, 1.0, 0.0};
  Vec3 torque{3.0, 1.0, 4.0};
  law.turn(g, torque);
  EXPECT_EQ(torque.y, 0.0);
  EXPECT_NEAR(norm(torque), std::sqrt(26.0), 1e-12);
  Vec3 along{0.0, 2.0, 0.0};
  law.turn(g, along);
  EXPECT_EQ(along, Vec3{});
}

TEST(RollingLaw, EndContactClearsTheTorque) {
  ContactState h;
  ContactSweepState sweep;
  h.flags = ContactState::in_contact;
  sweep.rolling_torque = {1.0, 2.0, 3.0};
  h.end_contact(sweep);
  EXPECT_EQ(sweep.rolling_torque, Vec3{});
}

TEST(RollingLaw, TheModelHasARollingPartOnlyWhereMuRIsPositive) {
  ContactLaw law;
  LiquidParameters dry;
  EXPECT_TRUE(std::holds_alternative<DryContactModel>(make_pair_model(law, dry)));
  EXPECT_TRUE(std::holds_alternative<DryContactModel>(make_wall_model(law)));
  law.rolling_friction = 0.1;
  EXPECT_TRUE(std::holds_alternative<DryRollingContactModel>(make_pair_model(law, dry)));
  const auto wall = make_wall_model(law);
  ASSERT_TRUE(std::holds_alternative<DryRollingContactModel>(wall));
  EXPECT_EQ(std::get<DryRollingContactModel>(wall).rolling.mu_r, 0.1);
  EXPECT_EQ(std::get<DryRollingContactModel>(wall).rolling.k_t, law.tangential.k_t);
  LiquidParameters wet;
  wet.enabled = true;
  const auto pair = make_pair_model(law, wet);
  EXPECT_TRUE(std::visit([](const auto& m) { return m.resists_rolling && m.forms_bridges; }, pair));
}

TEST(RollingLaw, ASimulationRefusesRollingWithoutTangentialStiffnessOrWithTheExplicitScheme) {
  ParticleStore p;
  p.add({0.0, 0.0, 0.0}, 5e-6, 3500.0);
  SimulationParameters sp;
  sp.wall.rolling_friction = 0.1;
  sp.wall.tangential.k_t = 0.0;
  EXPECT_THROW(Simulation(p, sp), Error);
  sp.wall.tangential.k_t = 80.0;
  sp.scheme = DissipationScheme::Explicit;
  EXPECT_THROW(Simulation(p, sp), Error);
  sp.scheme = DissipationScheme::Implicit;
  EXPECT_NO_THROW(Simulation(p, sp));
}

TEST(RollingLaw, TheStabilityReportListsTheRollingSpringsAsImplicit) {
  // 10 um spheres (m = 1.8326e-12 kg), k_t = 80 N/m, dt = 1e-7 s: omega dt of the rolling spring
  // is sqrt(1.25 k_t/m) dt = 0.739 for a pair and sqrt(2.5 k_t/m) dt = 1.045 on a wall.
  StabilityInputs in;
  in.dt = 1e-7;
  in.min_mass = 3500.0 * 4.0 / 3.0 * 3.141592653589793 * 125e-18;
  in.particle = {100.0, 80.0, 5e-5, 5e-5};
  in.wall = in.particle;
  const auto rolling_entries = [](const StabilityReport& r) {
    std::vector<StabilityEntry> out;
    for (const StabilityEntry& e : r.entries) {
      if (e.name.find("rolling") != std::string::npos)
        out.push_back(e);
    }
    return out;
  };
  EXPECT_TRUE(rolling_entries(stability_report(in)).empty()); // off: not reported
  in.particle.rolling = in.wall.rolling = true;
  const StabilityReport r = stability_report(in);
  const auto e = rolling_entries(r);
  ASSERT_EQ(e.size(), 2U);
  EXPECT_NEAR(e[0].value, std::sqrt(1.25 * 80.0 / in.min_mass) * 1e-7, 1e-12);
  EXPECT_NEAR(e[1].value, std::sqrt(2.5 * 80.0 / in.min_mass) * 1e-7, 1e-12);
  EXPECT_TRUE(e[0].implicit && e[1].implicit); // no Verlet limit
  EXPECT_TRUE(r.stable());
}

// A 100 um sphere at rest on the plane y = 0 tilted by tan(theta) = 0.05, below mu_r = 0.1: the
// rolling spring holds the torque of the friction force, |M_r| = m g sin(theta) h with h the
// distance from the centre to the plane.
Simulation resting_sphere() {
  constexpr double r = 50e-6, rho = 3500.0, g = 9.81;
  const double theta = std::atan(0.05);
  const double m = rho * 4.0 / 3.0 * 3.141592653589793 * r * r * r;
  ParticleStore p;
  p.add({0.0, r - m * g * std::cos(theta) / 100.0, 0.0}, r, rho);
  SimulationParameters sp;
  sp.gravity = {g * std::sin(theta), -g * std::cos(theta), 0.0};
  sp.wall.rolling_friction = 0.1;
  sp.skin = 0.05 * r;
  Simulation sim(std::move(p), sp);
  FacetMesh plane;
  plane.add_polygon(std::array<Vec3, 4>{Vec3{-1e-3, 0.0, -1e-3}, Vec3{-1e-3, 0.0, 1e-3},
                                        Vec3{1e-3, 0.0, 1e-3}, Vec3{1e-3, 0.0, -1e-3}});
  Wall w;
  w.name = "plane";
  w.mesh = plane;
  sim.add_wall(std::move(w));
  return sim;
}

/// The history of the one touching wall contact: its flags and spring, and the rest (the torque).
struct WallContact {
  ContactState state;
  ContactSweepState sweep;
};
WallContact only_wall_contact(const Simulation& sim) {
  for (std::size_t s = 0; s < sim.wall_history().size(); ++s) {
    if (sim.wall_history()[s].touching())
      return {sim.wall_history()[s], sim.wall_sweep(s)};
  }
  throw Error("no wall contact");
}

TEST(RollingHistory, TheRestingTorqueIsTheFrictionTorqueAndSurvivesCheckpointsAndRecords) {
  Simulation sim = resting_sphere();
  sim.run(20000); // 2 ms: the springs have rung down to 1e-3 of the load (measured)
  const WallContact contact = only_wall_contact(sim);
  const ContactSweepState& h = contact.sweep;
  const double m = sim.particles().mass()[0], g = 9.81, theta = std::atan(0.05);
  const double arm = sim.particles().position()[0].y;
  EXPECT_NEAR(norm(h.rolling_torque), m * g * std::sin(theta) * arm,
              1e-2 * m * g * std::sin(theta) * arm);
  EXPECT_GT(h.rolling_torque.z, 0.0); // it holds the sphere back: spin down the slope is -z

  // The packed record (MPI migration, portable checkpoints) carries it bit for bit.
  BinaryWriter w;
  pack_contact_state(w, contact.state, contact.sweep);
  EXPECT_EQ(w.bytes().size(), packed_contact_state_bytes);
  BinaryReader rd(w.bytes(), "record");
  ContactState state_back;
  ContactSweepState sweep_back;
  unpack_contact_state(rd, state_back, sweep_back);
  EXPECT_EQ(sweep_back.rolling_torque, h.rolling_torque);

  // The exact state and the portable state both put it back, and the runs go on identically.
  BinaryWriter exact;
  save_simulation_state(exact, sim);
  Simulation loaded = resting_sphere();
  BinaryReader in(exact.bytes(), "state");
  load_simulation_state(in, loaded);
  Simulation restored = resting_sphere();
  BinaryWriter portable;
  sim.export_state().save(portable);
  BinaryReader pin(portable.bytes(), "portable");
  restored.restore(PortableState::load(pin));
  EXPECT_EQ(only_wall_contact(restored).sweep.rolling_torque, h.rolling_torque);
  sim.run(500);
  loaded.run(500);
  restored.run(500);
  EXPECT_EQ(only_wall_contact(loaded).sweep.rolling_torque,
            only_wall_contact(sim).sweep.rolling_torque);
  EXPECT_EQ(only_wall_contact(restored).sweep.rolling_torque,
            only_wall_contact(sim).sweep.rolling_torque);
  EXPECT_EQ(loaded.particles().angular_velocity()[0], sim.particles().angular_velocity()[0]);
}

TEST(RollingHistory, ACheckpointOfTheFormatBeforeTheRollingTorqueIsRefusedClearly) {
  // Framing of a version 1 file: magic, version, payload size, checksum.
  const auto path = std::filesystem::temp_directory_path() /
                    ("granudrum-old-checkpoint-" + std::to_string(getpid()) + ".bin");
  {
    BinaryWriter head;
    head.put<std::uint32_t>(1);
    head.put<std::uint64_t>(0);
    head.put<std::uint64_t>(0);
    std::ofstream out(path, std::ios::binary);
    out << "GRANUDRUM-CHECKPOINT\n" << head.bytes();
  }
  try {
    read_checkpoint_payload(path);
    ADD_FAILURE() << "a version 1 checkpoint was read";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("format version 1"), std::string::npos) << what;
    EXPECT_NE(what.find("reads version 5"), std::string::npos) << what;
    EXPECT_NE(what.find("start the run again from its bed"), std::string::npos) << what;
  }
  std::filesystem::remove(path);
}

} // namespace
} // namespace granudrum
