// Liquid bridges in the engine (docs/study.md §3): the capillary equilibrium of a wet pair, the
// force-gap curve and its rupture when a pair is pulled apart, the absence of any liquid action
// between a wet and a dry particle or a wet particle and a wall, the conservation of the liquid in
// a sheared wet packing (both sharing modes), and the static threshold of a hanging chain. Every
// reference is a closed form written here from docs/study.md §3 or the law's paper.
#include "granudrum/core/rng.hpp"
#include "granudrum/sim/simulation.hpp"
#include "support/dem_scenes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace granudrum {
namespace {

std::string sci(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3e", v);
  return buf;
}

using testing::box_mesh;
using testing::floor_mesh;
using testing::make_wall;
using testing::sphere_mass;

constexpr double rho = 3500.0;
constexpr double r10 = 5e-6;     // the study's 10 um particles
constexpr double theta = 0.0698; // 4 degrees
constexpr double w_study = 0.09; // liquid content
constexpr double k_n = 100.0;    // N/m, the study's normal stiffness

double sphere_volume(double r) {
  return 4.0 / 3.0 * pi * r * r * r;
}

void make_wet(ParticleStore& p, std::size_t k, double w) {
  p.wet()[k] = 1;
  p.liquid_volume()[k] = w * sphere_volume(p.radius()[k]); // V_l = w V_g
}

SimulationParameters wet_parameters(const CapillaryModel& law,
                                    LiquidMode mode = LiquidMode::Global) {
  SimulationParameters sp;
  sp.dt = 1e-7;
  sp.gravity = {};
  sp.skin = 0.2 * r10;
  sp.particle.normal.k_n = k_n;
  sp.liquid.enabled = true;
  sp.liquid.capillary = law;
  sp.liquid.mode = mode;
  return sp;
}

RichefeuCapillary richefeu(double surface_tension = 0.072) {
  return RichefeuCapillary{surface_tension, theta, 0.9};
}
WillettCapillary willett(double surface_tension = 0.072) {
  return WillettCapillary{surface_tension, theta};
}

// The contact value |f_c(0)| of each law: kappa R = 2 pi gamma_s cos(theta) sqrt(R_i R_j)
// (Richefeu) and 2 pi gamma_s cos(theta) R* with R* = 2 R_i R_j/(R_i + R_j) (Willett).
double contact_pull(const CapillaryModel& law, double ri, double rj) {
  if (const auto* r = std::get_if<RichefeuCapillary>(&law)) {
    return 2.0 * pi * r->surface_tension * std::cos(r->contact_angle) * std::sqrt(ri * rj);
  }
  const auto& w = std::get<WillettCapillary>(law);
  return 2.0 * pi * w.surface_tension * std::cos(w.contact_angle) * 2.0 * ri * rj / (ri + rj);
}

// ---- (a) capillary equilibrium ---------------------------------------------------------
// Two wet spheres approach slowly (bridges form only at contact, docs/study.md §3, so they are sent
// toward each other from a small gap) and come to rest bridged, where the elastic force
// balances the contact pull: k_n overlap = |f_c(0)|. The contact is over-damped (gamma_n and
// lubrication), so the pair creeps into that state within ~10 steps; after 4000 steps the
// residual of the transient is below 1e-100, and what is left is round-off of the positions
// (1e-21 m on an overlap of 2e-8 m). Tolerance 1e-6 relative (the brief asked 1%): both terms
// are exact statics of the scheme, so any error in R, kappa or the law would show at once.
struct EquilibriumCase {
  const char* name;
  CapillaryModel law;
  double ratio;
};

class CapillaryEquilibrium : public ::testing::TestWithParam<EquilibriumCase> {};

TEST_P(CapillaryEquilibrium, SettlesWhereSpringBalancesContactPull) {
  const EquilibriumCase& c = GetParam();
  const double ri = r10, rj = c.ratio * r10;
  ParticleStore p;
  const ParticleId a = p.add({0.0, 0.0, 0.0}, ri, rho);
  const ParticleId b = p.add({ri + rj + 0.01 * ri, 0.0, 0.0}, rj, rho);
  make_wet(p, 0, w_study);
  make_wet(p, 1, w_study);
  const double u0 = 1e-3; // approach speed (m/s)
  p.velocity()[0] = {0.5 * u0, 0.0, 0.0};
  p.velocity()[1] = {-0.5 * u0, 0.0, 0.0};
  Simulation sim(std::move(p), wet_parameters(c.law));
  const auto at = [&sim](ParticleId id) { return sim.particles().index_of(id); };
  const auto separation = [&] {
    return sim.particles().position()[at(b)].x - sim.particles().position()[at(a)].x;
  };
  // Before contact: no bridge, no force, the velocities do not change at all.
  int before = 0;
  while (separation() > ri + rj + u0 * sim.parameters().dt) {
    sim.step();
    ++before;
    ASSERT_EQ(sim.bridges_formed(), 0u);
    ASSERT_EQ(sim.particles().velocity()[at(b)].x, -0.5 * u0);
    ASSERT_EQ(sim.particles().velocity()[at(a)].x, 0.5 * u0);
  }
  EXPECT_GT(before, 100);
  sim.run(4000);
  EXPECT_EQ(sim.bridges_formed(), 1u);
  EXPECT_EQ(sim.bridges_ruptured(), 0u);
  EXPECT_EQ(sim.liquid_balance().bridges, 1u);
  const double overlap = ri + rj - separation();
  const double expected = contact_pull(c.law, ri, rj) / k_n;
  EXPECT_NEAR(overlap, expected, 1e-6 * expected) << "k_n overlap = |f_c(0)|";
  // At rest: the net force on each sphere vanishes (spring and capillary cancel).
  EXPECT_NEAR(sim.particles().force()[at(b)].x, 0.0, 1e-6 * contact_pull(c.law, ri, rj));
}

INSTANTIATE_TEST_SUITE_P(Laws, CapillaryEquilibrium,
                         ::testing::Values(EquilibriumCase{"Richefeu_ratio1", richefeu(), 1.0},
                                           EquilibriumCase{"Richefeu_ratio2", richefeu(), 2.0},
                                           EquilibriumCase{"Richefeu_ratio5", richefeu(), 5.0},
                                           EquilibriumCase{"Willett_ratio2", willett(), 2.0}),
                         [](const auto& param_info) { return std::string(param_info.param.name); });

// ---- (b) pull-off at constant speed -----------------------------------------------------
// Sphere a is held at rest and sphere b pulled away along x at constant speed V from contact.
// The velocities are imposed before each step so that the drift is exactly V dt: the first
// half-kick adds f dt/(2 m), so the velocity set is V - f dt/(2 m) (f: the force of the last
// evaluation). The force read after each step is the conservative force at the new positions
// (the exact scheme keeps dissipation out of it), here the capillary force alone once the
// gap is open. V dt = d_rupt/2000.
//   * the force at each gap equals the law's closed form (tolerance 1e-12 of the contact pull:
//     round-off of the same expression evaluated at the same gap);
//   * the bridge breaks at d_rupt(V_b): the last bridged gap is <= d_rupt and the first broken
//     one is > d_rupt, one step's displacement V dt further; V_b is V_l,a + V_l,b (one bridge);
//   * the work done against the capillary force from contact to the last bridged gap G equals
//     the closed-form integral: Richefeu kappa R lambda (1 - exp(-G/lambda)); Willett
//     (|F0|/k) (2/sqrt(D)) [atan((5 s + 1.05)/sqrt(D))]_0^{kG}, k = sqrt(R*/V_b), D = 10 - 1.05^2.
//     Tolerance 1e-4 relative (the brief asked 1%): the trapezoid rule on 2000 intervals errs
//     by (V dt/lambda)^2/12 < 1e-7, and the first interval starts at the contact value.
struct PullCase {
  const char* name;
  CapillaryModel law;
  double ratio;
  LiquidMode mode;
};

class PullOff : public ::testing::TestWithParam<PullCase> {};

double closed_form_work(const CapillaryModel& law, double ri, double rj, double v_b, double G) {
  if (std::holds_alternative<RichefeuCapillary>(law)) {
    const double ratio = std::max(ri / rj, rj / ri);
    const double r_prime = 2.0 * ri * rj / (ri + rj);
    const double lambda = 0.9 / std::sqrt(ratio) * std::sqrt(v_b / r_prime);
    return contact_pull(law, ri, rj) * lambda * (1.0 - std::exp(-G / lambda));
  }
  const double r_star = 2.0 * ri * rj / (ri + rj);
  const double k = std::sqrt(r_star / v_b);
  const double D = 10.0 - 1.05 * 1.05;
  const double sq = std::sqrt(D);
  return contact_pull(law, ri, rj) / k * (2.0 / sq) *
         (std::atan((5.0 * k * G + 1.05) / sq) - std::atan(1.05 / sq));
}

double closed_form_force(const CapillaryModel& law, double ri, double rj, double v_b, double g) {
  if (std::holds_alternative<RichefeuCapillary>(law)) {
    const double ratio = std::max(ri / rj, rj / ri);
    const double lambda = 0.9 / std::sqrt(ratio) * std::sqrt(v_b * (ri + rj) / (2.0 * ri * rj));
    return contact_pull(law, ri, rj) * std::exp(-g / lambda);
  }
  const double s_plus = 0.5 * g * std::sqrt(2.0 * ri * rj / (ri + rj) / v_b);
  return contact_pull(law, ri, rj) / (1.0 + 2.1 * s_plus + 10.0 * s_plus * s_plus);
}

double closed_form_rupture(const CapillaryModel& law, double ri, double rj, double v_b) {
  if (std::holds_alternative<RichefeuCapillary>(law))
    return (1.0 + 0.5 * theta) * std::cbrt(v_b);
  const double r_star = 2.0 * ri * rj / (ri + rj);
  return (1.0 + 0.5 * theta) * (std::cbrt(v_b) + 0.1 * std::pow(v_b, 2.0 / 3.0) / r_star);
}

TEST_P(PullOff, ForceCurveRuptureDistanceAndWork) {
  const PullCase& c = GetParam();
  const double ri = r10, rj = c.ratio * r10;
  ParticleStore p;
  const ParticleId a = p.add({0.0, 0.0, 0.0}, ri, rho);
  const ParticleId b = p.add({ri + rj - 1e-12, 0.0, 0.0}, rj, rho);
  make_wet(p, 0, w_study);
  make_wet(p, 1, w_study);
  const double v_b = w_study * (sphere_volume(ri) + sphere_volume(rj)); // one bridge, both modes
  SimulationParameters sp = wet_parameters(c.law, c.mode);
  Simulation sim(std::move(p), sp);
  sim.prepare();
  ASSERT_EQ(sim.bridges_formed(), 1u);
  const double dt = sp.dt;
  const double d_rupt = closed_form_rupture(c.law, ri, rj, v_b);
  const double speed = d_rupt / (2000.0 * dt);
  const double pull = contact_pull(c.law, ri, rj);
  const auto at = [&sim](ParticleId id) { return sim.particles().index_of(id); };
  const auto impose = [&](ParticleId id, double vx) {
    ParticleStore& ps = sim.particles();
    const std::size_t i = at(id);
    ps.velocity()[i] = Vec3{vx, 0.0, 0.0} - ps.force()[i] * (0.5 * dt * ps.inv_mass()[i]);
    ps.angular_velocity()[i] = {};
  };

  double work = 0.0, prev_gap = 0.0, prev_force = pull; // contact value at gap 0 (continuity)
  double last_bridged = -1.0, first_broken = -1.0, worst_force = 0.0;
  for (int s = 0; s < 4000 && first_broken < 0.0; ++s) {
    impose(a, 0.0);
    impose(b, speed);
    sim.step();
    const ParticleStore& ps = sim.particles();
    const double gap = ps.position()[at(b)].x - ps.position()[at(a)].x - ri - rj;
    const double f = -ps.force()[at(b)].x; // attraction: the force on b points to -x
    const bool bridged = sim.liquid_balance().bridges == 1;
    if (gap <= 0.0)
      continue;
    if (!bridged) {
      first_broken = gap;
      EXPECT_EQ(f, 0.0) << "no force once the bridge has broken";
      break;
    }
    const auto slot = testing::pair_slot(sim, a, b);
    ASSERT_TRUE(slot.has_value());
    EXPECT_NEAR(sim.pair_history()[*slot].bridge_volume, v_b, 1e-14 * v_b) << "V_b = V_l,a + V_l,b";
    worst_force = std::max(worst_force, std::abs(f - closed_form_force(c.law, ri, rj, v_b, gap)));
    work += 0.5 * (f + prev_force) * (gap - prev_gap);
    prev_gap = gap;
    prev_force = f;
    last_bridged = gap;
  }
  ASSERT_GT(first_broken, 0.0) << "the bridge never broke";
  EXPECT_EQ(sim.bridges_ruptured(), 1u);
  EXPECT_LE(worst_force, 1e-12 * pull) << "force-gap curve";
  EXPECT_LE(last_bridged, d_rupt);
  EXPECT_GT(first_broken, d_rupt);
  EXPECT_NEAR(first_broken - last_bridged, speed * dt, 1e-6 * speed * dt)
      << "within one step's displacement";
  const double reference = closed_form_work(c.law, ri, rj, v_b, last_bridged);
  EXPECT_NEAR(work, reference, 1e-4 * reference);
  RecordProperty("work_relative_error", sci(work / reference - 1.0));
}

INSTANTIATE_TEST_SUITE_P(
    Laws, PullOff,
    ::testing::Values(PullCase{"Richefeu_ratio1_global", richefeu(), 1.0, LiquidMode::Global},
                      PullCase{"Richefeu_ratio2_global", richefeu(), 2.0, LiquidMode::Global},
                      PullCase{"Richefeu_ratio5_local", richefeu(), 5.0, LiquidMode::Local},
                      PullCase{"Willett_ratio1_global", willett(), 1.0, LiquidMode::Global},
                      PullCase{"Willett_ratio2_local", willett(), 2.0, LiquidMode::Local}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

// ---- (c) no liquid action between a wet and a dry particle, nor with a wall -------------
// docs/study.md §3: no bridge forms between a wet and a dry particle, nor with a wall; hence
// neither capillary nor lubrication force. The same oblique, spinning collision is run with the
// pair wet-dry, dry-dry and with the liquid model off; positions, velocities, spins and forces must
// agree bit for bit at every step (the liquid model must not even change the round-off). The
// wet-wet run is the control that the set-up does feel a bridge.
struct Frame {
  std::vector<Vec3> x, v, w, f;
  bool operator==(const Frame&) const = default;
};

struct Trajectory {
  std::vector<Frame> frames;
  std::uint64_t bridges_formed = 0;
  std::size_t max_contacts = 0;
};

Frame frame_by_id(const ParticleStore& p) {
  Frame fr;
  for (ParticleId id = 0; id < p.size(); ++id) {
    const std::size_t i = p.index_of(id);
    fr.x.push_back(p.position()[i]);
    fr.v.push_back(p.velocity()[i]);
    fr.w.push_back(p.angular_velocity()[i]);
    fr.f.push_back(p.force()[i]);
  }
  return fr;
}

Trajectory collide(bool wet_a, bool wet_b, bool liquid_on) {
  ParticleStore p;
  p.add({0.0, 0.0, 0.0}, r10, rho);
  p.add({2.7 * r10, 0.4 * r10, 0.1 * r10}, 1.5 * r10, rho); // gap 0.23 R
  if (wet_a)
    make_wet(p, 0, w_study);
  if (wet_b)
    make_wet(p, 1, w_study);
  p.velocity()[0] = {0.02, 0.0, 0.0};
  p.velocity()[1] = {-0.03, 0.002, 0.0};
  p.angular_velocity()[0] = {0.0, 0.0, 2e3};
  p.angular_velocity()[1] = {1e3, 0.0, -1e3};
  SimulationParameters sp = wet_parameters(richefeu());
  sp.liquid.enabled = liquid_on;
  sp.liquid.lubrication.viscosity = 0.01;
  Simulation sim(std::move(p), sp);
  Trajectory t;
  for (int s = 0; s < 600; ++s) {
    sim.step();
    t.frames.push_back(frame_by_id(sim.particles()));
    t.max_contacts = std::max(t.max_contacts, sim.pair_contacts());
  }
  t.bridges_formed = sim.bridges_formed();
  return t;
}

TEST(NoLiquidAction, WetDryPairFeelsExactlyTheDryForces) {
  const Trajectory wet_dry = collide(true, false, true);
  const Trajectory dry_wet = collide(false, true, true);
  const Trajectory dry_dry = collide(false, false, true);
  const Trajectory no_liquid = collide(true, false, false);
  ASSERT_EQ(dry_dry.max_contacts, 1u) << "the spheres must collide";
  EXPECT_EQ(wet_dry.bridges_formed, 0u);
  EXPECT_EQ(dry_wet.bridges_formed, 0u);
  for (std::size_t s = 0; s < dry_dry.frames.size(); ++s) {
    ASSERT_TRUE(wet_dry.frames[s] == dry_dry.frames[s])
        << "wet-dry differs from dry-dry at step " << s;
    ASSERT_TRUE(dry_wet.frames[s] == dry_dry.frames[s])
        << "dry-wet differs from dry-dry at step " << s;
    ASSERT_TRUE(no_liquid.frames[s] == dry_dry.frames[s]) << "liquid off differs at step " << s;
  }
  // Control: two wet spheres form a bridge and move differently.
  const Trajectory wet_wet = collide(true, true, true);
  EXPECT_EQ(wet_wet.bridges_formed, 1u);
  EXPECT_FALSE(wet_wet.frames.back() == dry_dry.frames.back());
}

std::vector<Frame> drop_on_floor(bool wet, bool liquid_on, std::uint64_t* bridges) {
  ParticleStore p;
  p.add({0.0, 1.02 * r10, 0.0}, r10, rho);
  p.add({6.0 * r10, 1.02 * r10, 0.0}, r10, rho); // a second sphere, landing elsewhere
  if (wet) {
    make_wet(p, 0, w_study);
    make_wet(p, 1, w_study);
  }
  p.velocity()[0] = {0.01, -0.05, 0.0};
  p.velocity()[1] = {0.0, -0.02, 0.01};
  p.angular_velocity()[0] = {0.0, 0.0, -3e3};
  SimulationParameters sp = wet_parameters(richefeu());
  sp.gravity = {0.0, -9.81, 0.0};
  sp.liquid.enabled = liquid_on;
  sp.liquid.lubrication.viscosity = 0.01;
  Simulation sim(std::move(p), sp);
  sim.add_wall(make_wall(floor_mesh(20.0 * r10), "floor"));
  std::vector<Frame> frames;
  std::vector<bool> landed(2, false); // by id: the spheres bounce (e = 0.05), not at once
  for (int s = 0; s < 3000; ++s) {
    sim.step();
    frames.push_back(frame_by_id(sim.particles()));
    for (std::size_t k = 0; k < 2; ++k) {
      const std::size_t i = sim.particles().index_of(static_cast<ParticleId>(k));
      landed[k] = landed[k] || sim.particles().position()[i].y < r10;
    }
  }
  EXPECT_TRUE(landed[0] && landed[1]) << "both spheres must reach the floor";
  *bridges = sim.bridges_formed();
  return frames;
}

TEST(NoLiquidAction, WetSphereOnAWallFeelsExactlyTheDryForces) {
  std::uint64_t b_wet = 99, b_dry = 99, b_off = 99;
  const auto wet = drop_on_floor(true, true, &b_wet);
  const auto dry = drop_on_floor(false, true, &b_dry);
  const auto off = drop_on_floor(true, false, &b_off);
  EXPECT_EQ(b_wet, 0u);
  EXPECT_EQ(b_dry, 0u);
  for (std::size_t s = 0; s < dry.size(); ++s) {
    ASSERT_TRUE(wet[s] == dry[s]) << "wet sphere on the floor differs from dry at step " << s;
    ASSERT_TRUE(off[s] == dry[s]) << "liquid off differs at step " << s;
  }
}

// ---- (d) liquid conservation in a sheared wet packing -----------------------------------
// 180 wet and 20 dry spheres (radii 0.4-0.6 mm) in a closed box of facet walls that turns
// about a horizontal axis under gravity, so the packing avalanches and bridges keep forming
// and breaking (about 1400 formations and 900 ruptures per run). The surface tension is lowered
// (gamma_s = 0.01 N/m: contact pull ~2 weights) so that the flow breaks bridges, and the
// liquid content is w = 0.05 (d_rupt ~ 0.7 R) to keep the wet neighbour range, and the run
// time, moderate. At every one of the 1e5 steps:
//   * the liquid in bridges plus that on unbridged wet particles equals the initial total,
//     to round-off: relative 1e-12 (a few hundred terms of similar size, eps = 1.1e-16);
//   * every bridged pair (found by scanning the whole neighbour list, not the engine's wet
//     slots) joins two wet particles, and every wet pair in contact holds a bridge;
//   * the bridge volumes are the study's: global V_b = (liquid of the bridged particles) /
//     (number of bridges); local V_b = V_li/n_i + V_lj/n_j <= V_li + V_lj (relative 1e-12);
//   * bridges formed - bridges ruptured = bridges now.
struct ConservationStats {
  std::uint64_t formed = 0, ruptured = 0;
  std::size_t max_bridges = 0;
  double worst_total = 0.0, worst_volume = 0.0;
  std::size_t violations =
      0; // bridges with a dry particle, wet contacts without a bridge, V_b > V_li + V_lj
};

ConservationStats shear_wet_packing(LiquidMode mode, std::uint64_t steps) {
  const double r_lo = 0.4e-3, r_hi = 0.6e-3, W = 10e-3;
  Rng rng(2024);
  ParticleStore p;
  const double spacing = 1.3e-3;
  const std::size_t per_row = static_cast<std::size_t>((W - 2.0 * r_hi) / spacing) + 1;
  for (std::size_t k = 0; k < 200; ++k) {
    const double ix = static_cast<double>(k % per_row),
                 iz = static_cast<double>((k / per_row) % per_row);
    const double iy = static_cast<double>(k / (per_row * per_row));
    const Vec3 at{r_hi + 0.05e-3 + ix * spacing, r_hi + 0.05e-3 + iy * spacing,
                  r_hi + 0.05e-3 + iz * spacing};
    const Vec3 jitter{rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)};
    p.add(at + jitter * 0.02e-3, rng.uniform(r_lo, r_hi), rho);
    p.velocity()[k] =
        Vec3{rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)} * 0.05;
  }
  for (std::size_t k = 0; k < 200; ++k) {
    if (k % 10 != 5)
      make_wet(p, k, 0.05); // 180 wet, 20 dry
  }
  double total0 = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k)
    total0 += p.wet()[k] ? p.liquid_volume()[k] : 0.0;

  SimulationParameters sp;
  const double m_min = sphere_mass(r_lo, rho);
  sp.dt = 0.15 / std::sqrt(2.0 * k_n / m_min); // omega dt = 0.15 for the stiffest spring
  sp.gravity = {0.0, -9.81, 0.0};
  sp.skin = 0.1e-3;
  sp.liquid.enabled = true;
  sp.liquid.capillary = richefeu(0.01);
  sp.liquid.lubrication.asperity = 5e-4 * 2.0 * r_lo;
  sp.liquid.mode = mode;
  Simulation sim(std::move(p), sp);
  const Vec3 centre{0.5 * W, 0.5 * W, 0.5 * W};
  sim.add_wall(make_wall(box_mesh({0.0, 0.0, 0.0}, {W, W, W}), "box",
                         RigidRotation(centre, {0.0, 0.0, 1.0}, 4.0)));

  ConservationStats st;
  std::vector<std::uint32_t> n_bridges;
  for (std::uint64_t s = 0; s < steps; ++s) {
    sim.step();
    const ParticleStore& ps = sim.particles();
    const LiquidBalance bal = sim.liquid_balance();
    st.worst_total = std::max(st.worst_total, std::abs(bal.total() - total0) / total0);
    st.max_bridges = std::max(st.max_bridges, bal.bridges);
    if (sim.bridges_formed() - sim.bridges_ruptured() != bal.bridges)
      ++st.violations;

    // Independent scan of the neighbour list.
    const auto offsets = sim.neighbor_list().offsets();
    const auto nbr = sim.neighbor_list().neighbors();
    const auto hist = sim.pair_history();
    const auto x = ps.position();
    const auto r = ps.radius();
    const auto wet = ps.wet();
    const auto vl = ps.liquid_volume();
    n_bridges.assign(ps.size(), 0);
    std::size_t bridges = 0;
    for (std::size_t i = 0; i + 1 < offsets.size(); ++i) {
      for (std::uint32_t k = offsets[i]; k < offsets[i + 1]; ++k) {
        const std::uint32_t j = nbr[k];
        const bool touching = norm(x[i] - x[j]) < r[i] + r[j];
        if (hist[k].bridged()) {
          ++n_bridges[i];
          ++n_bridges[j];
          ++bridges;
          if (!wet[i] || !wet[j])
            ++st.violations;
        } else if (touching && wet[i] && wet[j]) {
          ++st.violations; // a wet contact without a bridge
        }
      }
    }
    if (bridges != bal.bridges)
      ++st.violations;
    double pool = 0.0;
    for (std::size_t i = 0; i < ps.size(); ++i)
      pool += n_bridges[i] > 0 ? vl[i] : 0.0;
    for (std::size_t i = 0; i + 1 < offsets.size(); ++i) {
      for (std::uint32_t k = offsets[i]; k < offsets[i + 1]; ++k) {
        if (!hist[k].bridged())
          continue;
        const std::uint32_t j = nbr[k];
        const double expected = mode == LiquidMode::Global
                                    ? pool / static_cast<double>(bridges)
                                    : vl[i] / n_bridges[i] + vl[j] / n_bridges[j];
        st.worst_volume =
            std::max(st.worst_volume, std::abs(hist[k].bridge_volume - expected) / expected);
        if (mode == LiquidMode::Local && hist[k].bridge_volume > (vl[i] + vl[j]) * (1.0 + 1e-12))
          ++st.violations;
      }
    }
  }
  st.formed = sim.bridges_formed();
  st.ruptured = sim.bridges_ruptured();
  return st;
}

class LiquidConservation : public ::testing::TestWithParam<LiquidMode> {};

TEST_P(LiquidConservation, TotalIsConstantAndBridgeVolumesFollowTheMode) {
  const ConservationStats st = shear_wet_packing(GetParam(), 100'000);
  EXPECT_LE(st.worst_total, 1e-12) << "liquid in bridges + on unbridged particles = initial total";
  EXPECT_LE(st.worst_volume, 1e-12) << "V_b as docs/study.md §3 defines it";
  EXPECT_EQ(st.violations, 0u);
  EXPECT_GT(st.formed, 100u) << "bridges must form during the test";
  EXPECT_GT(st.ruptured, 50u) << "bridges must break during the test";
  EXPECT_GT(st.max_bridges, 100u);
  RecordProperty("bridges_formed", std::to_string(st.formed));
  RecordProperty("bridges_ruptured", std::to_string(st.ruptured));
  RecordProperty("worst_total_relative", sci(st.worst_total));
  RecordProperty("worst_volume_relative", sci(st.worst_volume));
}

INSTANTIATE_TEST_SUITE_P(Modes, LiquidConservation,
                         ::testing::Values(LiquidMode::Global, LiquidMode::Local),
                         [](const auto& param_info) {
                           return std::string(param_info.param == LiquidMode::Global ? "Global"
                                                                                     : "Local");
                         });

// ---- (e) a hanging chain: static threshold ----------------------------------------------
// n = 4 wet spheres (10 um) hang in a vertical line below a wet anchor sphere of the same size
// held in place (its velocity is set before each step so that it does not drift). The bridge
// below sphere k-1 carries the weight of the n - k + 1 spheres under it; in contact the pull is
// the constant kappa R, so the chain hangs statically iff kappa R >= n m g at the top bridge, with
// overlaps k_n delta_k = kappa R - (n - k + 1) m g. Threshold gamma* = n m g / (2 pi R cos theta).
// The chain starts in that static state (undamped: gamma_n = gamma_t = eta = 0, so that the held
// anchor, whose velocity the dissipative sweep would otherwise see, cannot matter):
//   * at 1.1 gamma* nothing moves beyond round-off over 30000 steps and no bridge breaks;
//   * at 0.9 gamma* the top bridge cannot hold (its overlap would have to be negative; it
//     starts barely touching): it breaks, the other three hold, and the freed chain falls with
//     its centre of mass accelerating at exactly g.
struct ChainResult {
  std::uint64_t ruptured = 0;
  double worst_overlap_error = 0.0; // max |delta_k - closed form| / delta_k over the run
  double com_acceleration = 0.0;    // of the chain after the top bridge broke (m/s^2)
  std::size_t bridges_at_end = 0;
};

ChainResult hang_chain(double gamma_factor, int steps) {
  const int n = 4;
  const double g = 9.81;
  const double m = sphere_mass(r10, rho);
  const double gamma_star = n * m * g / (2.0 * pi * r10 * std::cos(theta));
  const double kappa_r = 2.0 * pi * gamma_factor * gamma_star * std::cos(theta) * r10;
  ParticleStore p;
  // The anchor is much heavier so that the chain does not pull it (it is held in any case).
  p.add({0.0, 0.0, 0.0}, r10, 1e6 * rho);
  std::vector<double> delta(n + 1, 0.0);
  double y = 0.0;
  for (int k = 1; k <= n; ++k) {
    const double load = (n - k + 1) * m * g;
    delta[k] =
        std::max((kappa_r - load) / k_n, 1e-3 * kappa_r / k_n); // barely touching if it cannot hold
    y -= 2.0 * r10 - delta[k];
    p.add({0.0, y, 0.0}, r10, rho);
  }
  for (std::size_t k = 0; k < p.size(); ++k)
    make_wet(p, k, w_study);
  SimulationParameters sp = wet_parameters(richefeu(gamma_factor * gamma_star));
  sp.gravity = {0.0, -g, 0.0};
  sp.particle.gamma_n = 0.0;
  sp.particle.gamma_t = 0.0;
  sp.liquid.lubrication.viscosity = 0.0;
  Simulation sim(std::move(p), sp);
  sim.prepare();
  EXPECT_EQ(sim.bridges_formed(), static_cast<std::uint64_t>(n));
  const double dt = sp.dt;
  ChainResult out;
  const auto at = [&sim](ParticleId id) { return sim.particles().index_of(id); };
  const auto chain_com_velocity = [&] {
    double v = 0.0;
    for (ParticleId id = 1; id <= static_cast<ParticleId>(n); ++id)
      v += sim.particles().velocity()[at(id)].y;
    return v / n;
  };
  double t_break = -1.0, v_break = 0.0;
  for (int s = 0; s < steps; ++s) {
    {
      ParticleStore& ps = sim.particles();
      const std::size_t i = at(0);
      ps.velocity()[i] = ps.force()[i] * (-0.5 * dt * ps.inv_mass()[i]); // zero after the half-kick
    }
    sim.step();
    const ParticleStore& ps = sim.particles();
    for (int k = 1; k <= n && gamma_factor > 1.0; ++k) {
      const double d = 2.0 * r10 - (ps.position()[at(static_cast<ParticleId>(k - 1))].y -
                                    ps.position()[at(static_cast<ParticleId>(k))].y);
      out.worst_overlap_error =
          std::max(out.worst_overlap_error, std::abs(d - delta[k]) / delta[k]);
    }
    if (t_break < 0.0 && sim.bridges_ruptured() > 0) {
      t_break = sim.time();
      v_break = chain_com_velocity();
    }
  }
  out.ruptured = sim.bridges_ruptured();
  out.bridges_at_end = sim.liquid_balance().bridges;
  if (t_break > 0.0 && sim.time() > t_break)
    out.com_acceleration = (chain_com_velocity() - v_break) / (sim.time() - t_break);
  return out;
}

TEST(HangingChain, HoldsAboveTheThresholdAndBreaksBelow) {
  const ChainResult hold = hang_chain(1.1, 30'000);
  EXPECT_EQ(hold.ruptured, 0u);
  EXPECT_EQ(hold.bridges_at_end, 4u);
  // The overlaps stay at the closed form. Round-off: each drift rounds the positions (|y| ~
  // 2e-5 m) to ~2e-21 m, a random walk of ~sqrt(30000) 2e-21 = 3.5e-19 m over the run, 5e-6 of
  // the smallest overlap (7e-14 m); the tolerance 1e-4 leaves a factor 20. A force imbalance dF
  // would set the undamped chain oscillating with amplitude dF / k_n: this catches any error
  // of the pull above 1e-5 kappa R.
  EXPECT_LT(hold.worst_overlap_error, 1e-4);
  RecordProperty("hold_worst_overlap_error", sci(hold.worst_overlap_error));

  const ChainResult fall = hang_chain(0.9, 60'000);
  EXPECT_EQ(fall.ruptured, 1u) << "only the top bridge breaks";
  EXPECT_EQ(fall.bridges_at_end, 3u);
  // After the break only gravity acts on the chain as a whole: its centre of mass accelerates at g.
  EXPECT_NEAR(fall.com_acceleration, -9.81, 1e-6 * 9.81);
}

} // namespace
} // namespace granudrum
