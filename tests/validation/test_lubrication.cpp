// Normal lubrication of a liquid bridge (docs/study.md §3 and 4) in the engine: the free approach
// and separation of a bridged pair against the closed form, the exact dissipative step where an
// explicit one diverges, and the stability report's lubrication entry.
//
// Closed form. With the capillary force off (gamma_s = 0) and no contact, the only force on the
// pair is f_vis = -c(g) u along the normal, c(g) = 3/2 pi R_i R_j eta / (g + d0), u = dg/dt the
// separation rate and g the gap. With m_eff = m_i m_j / (m_i + m_j):
//   m_eff du/dt = -c(g) u,   and du/dt = (du/dg)(dg/dt) = u du/dg,   so   du/dg = -c(g)/m_eff,
//   u(g) = u0 - A ln((g + d0)/(g0 + d0)),   A = 3 pi R_i R_j eta / (2 m_eff).
// The same line holds for an approach (u < 0, g decreasing): the approach speed -u falls by
// A ln((g0 + d0)/(g + d0)). The pair stops where u = 0: g_stop + d0 = (g0 + d0) exp(u0/A).
//
// When the engine's velocity is to be compared. One step is K(dt/2) drift F K(dt/2) D(dt)
// (docs/models.md); a run of steps is ... D drift D drift ..., the Strang splitting
// D(dt/2) drift D(dt/2) with the half dissipative steps of consecutive steps merged. Positions
// at the end of step k are second-order approximations of g(t_k), while the velocity read after
// the step has already received the dissipation up to t_k + dt/2: it approximates u(t_k + dt/2),
// i.e. u at the gap g_k + u_k dt/2. Read at g_k it would be off by z/2 of the velocity
// (z = c dt/m_eff), a first-order offset of the read-out, not of the trajectory. The tests below
// therefore compare u_k with the closed form at the mid-step gap h_k = g_k + u_k dt/2, starting
// from h_0 = g_0 + u_0 dt/2 (the velocity set before the first step is, likewise, the velocity
// half a step later). What remains is second order in z and in x = u dt/(g + d0) (how much c
// changes across a step); with z <= 0.2 and x <= 0.2 everywhere it is ~0.5% of u0 at most.
//
// The bridge forms only at contact (docs/study.md §3), so each pair is created touching (the bridge
// forms at the first force evaluation), then moved by hand to the starting gap, which the bridge
// survives because its volume is chosen large (d_rupt well beyond every gap reached).
#include "granudrum/sim/simulation.hpp"
#include "support/dem_scenes.hpp"

#include <gtest/gtest.h>

#include <limits>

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

using testing::sphere_mass;

constexpr double rho = 3500.0;
constexpr double r10 = 5e-6; // the study's 10 um particles
constexpr double d0 = 5e-9;  // delta_n0 = 5e-4 d_min
constexpr double dt = 1e-7;  // the study's time step

SimulationParameters wet_parameters(double eta, double surface_tension) {
  SimulationParameters sp;
  sp.dt = dt;
  sp.gravity = {};
  sp.skin = 0.2 * r10;
  sp.liquid.enabled = true;
  RichefeuCapillary law;
  law.surface_tension = surface_tension;
  sp.liquid.capillary = law;
  sp.liquid.lubrication.viscosity = eta;
  sp.liquid.lubrication.asperity = d0;
  return sp;
}

// Two wet spheres on the x axis, touching (overlap 1e-12 m) so that the bridge forms; each
// carries half of the bridge volume v_b (global mode: V_b = V_l0 + V_l1 for the one bridge).
Simulation bridged_pair(double ri, double rj, double v_b, const SimulationParameters& sp) {
  ParticleStore p;
  p.add({0.0, 0.0, 0.0}, ri, rho);
  p.add({ri + rj - 1e-12, 0.0, 0.0}, rj, rho);
  for (std::size_t k = 0; k < 2; ++k) {
    p.wet()[k] = 1;
    p.liquid_volume()[k] = 0.5 * v_b;
  }
  Simulation sim(std::move(p), sp);
  sim.prepare();
  return sim;
}

struct FreeMotionCase {
  double eta;      // Pa s
  double ratio;    // R_j / R_i
  bool separating; // else approaching
};

std::string case_name(const ::testing::TestParamInfo<FreeMotionCase>& info) {
  const FreeMotionCase& c = info.param;
  return std::string(c.separating ? "Separation" : "Approach") + "_eta" +
         std::to_string(static_cast<int>(std::lround(c.eta * 1e3))) + "mPas_ratio" +
         std::to_string(static_cast<int>(c.ratio));
}

class LubricationFreeMotion : public ::testing::TestWithParam<FreeMotionCase> {};

TEST_P(LubricationFreeMotion, FollowsTheLogarithmicClosedForm) {
  const FreeMotionCase c = GetParam();
  const double ri = r10, rj = c.ratio * r10;
  const double mi = sphere_mass(ri, rho), mj = sphere_mass(rj, rho);
  const double m_eff = mi * mj / (mi + mj);
  const double A = 3.0 * pi * ri * rj * c.eta / (2.0 * m_eff);
  // Gap scale: z = c(g) dt/m_eff = A dt/(g + d0). The pair travels until it stops, one
  // e-fold of g + d0 (u0 = A): the separation starts at z = 0.2 and ends at 0.2/e; the
  // approach starts at 0.2/e and stops at z = 0.2. x = |u| dt/(g + d0) = z |u|/A <= z.
  const double s_near = A * dt / 0.2; // g + d0 where z = 0.2
  const double s_far = s_near * std::exp(1.0);
  const double s_start = c.separating ? s_near : s_far;
  const double u0 = c.separating ? A : -A;
  const double g0 = s_start - d0;
  // Bridge volume with d_rupt = (1 + theta/2) V_b^(1/3) = 2 s_far: never reached.
  const double v_b = std::pow(2.0 * s_far / (1.0 + 0.5 * 0.0698), 3.0);

  Simulation sim = bridged_pair(ri, rj, v_b, wet_parameters(c.eta, 0.0));
  ASSERT_EQ(sim.bridges_formed(), 1u);
  // Particles by id (0 at the origin, 1 on +x): the engine may re-sort its storage.
  const auto at = [&sim](ParticleId id) { return sim.particles().index_of(id); };
  const auto gap = [&] {
    return sim.particles().position()[at(1)].x - sim.particles().position()[at(0)].x - ri - rj;
  };
  const auto rate = [&] {
    return sim.particles().velocity()[at(1)].x - sim.particles().velocity()[at(0)].x;
  };
  sim.particles().position()[at(1)] = {ri + rj + g0, 0.0, 0.0};
  // Opposite momenta: the centre of mass stays at rest, u = v1 - v0 = u0.
  sim.particles().velocity()[at(0)] = {-u0 * mj / (mi + mj), 0.0, 0.0};
  sim.particles().velocity()[at(1)] = {u0 * mi / (mi + mj), 0.0, 0.0};
  sim.invalidate_lists();

  const double h0 = g0 + 0.5 * u0 * dt; // mid-step gap of the initial velocity
  double worst = 0.0, worst_z = 0.0;
  std::size_t steps = 0;
  for (; steps < 100'000; ++steps) {
    sim.step();
    ASSERT_EQ(sim.liquid_balance().bridges, 1u) << "the bridge must hold throughout";
    ASSERT_EQ(sim.pair_contacts(), 0u) << "no contact during the test";
    const double g = gap();
    const double u = rate();
    const double h = g + 0.5 * u * dt;
    const double u_ref = u0 - A * std::log((h + d0) / (h0 + d0));
    worst = std::max(worst, std::abs(u - u_ref) / A);
    worst_z = std::max(worst_z, A * dt / (g + d0));
    if (std::abs(u) < 1e-6 * A)
      break; // stopped
  }
  ASSERT_LT(steps, 100'000u) << "the pair did not stop";
  EXPECT_LT(worst, 0.01) << "largest |u - u(g)| / u0 along the path";
  EXPECT_LT(worst_z, 0.21);
  // Where it stops: g_stop + d0 = (h0 + d0) exp(u0/A), to 1% of the distance travelled.
  const double g_stop = (h0 + d0) * std::exp(u0 / A) - d0;
  EXPECT_NEAR(gap(), g_stop, 0.01 * std::abs(g_stop - g0));
  // No other force: the momenta still cancel.
  const auto v = sim.particles().velocity();
  EXPECT_NEAR(mi * v[at(0)].x + mj * v[at(1)].x, 0.0, 1e-12 * mi * A);
  RecordProperty("worst_velocity_error_over_u0", sci(worst));
  RecordProperty("steps", std::to_string(steps));
}

INSTANTIATE_TEST_SUITE_P(
    StudyViscosities, LubricationFreeMotion,
    ::testing::Values(FreeMotionCase{1e-3, 1.0, true}, FreeMotionCase{1e-2, 1.0, true},
                      FreeMotionCase{1e-1, 1.0, true}, FreeMotionCase{1e-3, 1.0, false},
                      FreeMotionCase{1e-2, 1.0, false}, FreeMotionCase{1e-1, 1.0, false},
                      FreeMotionCase{1e-2, 2.0, true}, FreeMotionCase{1e-2, 5.0, false}),
    case_name);

// In contact at eta = 0.1 Pa s the lubrication coefficient 3/2 pi R^2 eta/d0 gives
// c dt/m_eff = 257 for two 10 um spheres at dt = 1e-7 s (docs/study.md §4: ~30 gamma_n and more).
// The contact dashpot is made mild here (gamma_n dt/m_eff = 0.11) so that the dry explicit scheme
// is stable and what diverges is the lubrication alone. The pair sits at its capillary equilibrium
// k_n overlap = kappa R with a small approach velocity u0.
struct ContactRun {
  double max_speed = 0.0;          // largest |u| read after a step (m/s)
  std::vector<double> overlap_dev; // overlap - kappa R / k_n after each step (m)
  bool finite = true;
  std::uint64_t ruptured = 0;
};

ContactRun run_in_contact(double eta, DissipationScheme scheme, double u0, int steps) {
  SimulationParameters sp = wet_parameters(eta, 0.072);
  sp.particle.gamma_n = 1e-6;
  sp.particle.gamma_t = 1e-6;
  sp.scheme = scheme;
  // The test watches the explicit scheme diverge itself: the engine's blow-up guard would stop
  // that run at the first runaway overlap, so it is off here.
  sp.max_overlap_fraction = std::numeric_limits<double>::infinity();
  const RichefeuCapillary law = std::get<RichefeuCapillary>(sp.liquid.capillary);
  const double overlap_eq = law.kappa() * r10 / sp.particle.normal.k_n;
  const double v_l = 0.09 * 4.0 / 3.0 * pi * r10 * r10 * r10;
  ParticleStore p;
  const ParticleId a = p.add({0.0, 0.0, 0.0}, r10, rho);
  const ParticleId b = p.add({2.0 * r10 - overlap_eq, 0.0, 0.0}, r10, rho);
  for (std::size_t k = 0; k < 2; ++k) {
    p.wet()[k] = 1;
    p.liquid_volume()[k] = v_l;
  }
  p.velocity()[0] = {0.5 * u0, 0.0, 0.0};
  p.velocity()[1] = {-0.5 * u0, 0.0, 0.0};
  Simulation sim(std::move(p), sp);
  ContactRun out;
  for (int s = 0; s < steps; ++s) {
    sim.step();
    const ParticleStore& ps = sim.particles(); // storage may be re-sorted: look up by id
    const std::size_t ia = ps.index_of(a), ib = ps.index_of(b);
    const double u = ps.velocity()[ib].x - ps.velocity()[ia].x;
    const double overlap = 2.0 * r10 - (ps.position()[ib].x - ps.position()[ia].x);
    if (!std::isfinite(u) || !std::isfinite(overlap)) {
      out.finite = false;
      break;
    }
    out.max_speed = std::max(out.max_speed, std::abs(u));
    out.overlap_dev.push_back(overlap - overlap_eq);
  }
  out.ruptured = sim.bridges_ruptured();
  return out;
}

TEST(LubricationInContact, ImplicitStepStaysBoundedWhereExplicitDiverges) {
  const double m_eff = 0.5 * sphere_mass(r10, rho);
  const double c0 = 1.5 * pi * r10 * r10 * 0.1 / d0;
  EXPECT_NEAR(c0 * dt / m_eff, 257.2, 0.1);
  const double u0 = 1e-3;

  const ContactRun exact = run_in_contact(0.1, DissipationScheme::Implicit, u0, 1000);
  ASSERT_TRUE(exact.finite);
  EXPECT_LE(exact.max_speed, u0 * (1.0 + 1e-9)) << "the dissipative step never amplifies";
  EXPECT_EQ(exact.ruptured, 0u);
  // The pair, alone, follows the exact clamped spring-dashpot step (docs/models.md): its
  // overlap creeps back to the capillary equilibrium k_n overlap = kappa R as the over-damped
  // closed form m_eff x'' + (gamma_n + c0) x' + k_n x = 0 says, x(0) = 0, x'(0) = u0:
  // x(t) = u0 (e^{s1 t} - e^{s2 t}) / (s1 - s2), s1,2 the roots of m_eff s^2 + c s + k_n = 0
  // (the slow one 1/|s1| = 24 us = 240 steps), and the equilibrium is kept exactly. The pair's
  // first step is a drift: the exact step places the contact's start inside it, and the
  // positions follow the exact motion from the next step on.
  const double c = 1e-6 + c0, k = 100.0;
  const double q = std::sqrt(c * c - 4.0 * m_eff * k);
  const double s1 = (-c + q) / (2.0 * m_eff), s2 = (-c - q) / (2.0 * m_eff);
  ASSERT_EQ(exact.overlap_dev.size(), 1000u);
  double worst = 0.0;
  for (std::size_t n = 0; n < exact.overlap_dev.size(); ++n) {
    const double t = static_cast<double>(n + 1) * dt;
    const double closed = u0 * (std::exp(s1 * t) - std::exp(s2 * t)) / (s1 - s2);
    if (n > 0)
      worst = std::max(worst, std::abs(exact.overlap_dev[n] - closed) / (u0 * dt));
    EXPECT_LE(std::abs(exact.overlap_dev[n]), u0 * dt * (1.0 + 1e-6)) << "never beyond u0 dt";
  }
  EXPECT_LT(worst, 1e-6) << "the creep follows the closed form";
  RecordProperty("creep_error_over_u0_dt", sci(worst));
  const ContactRun settled = run_in_contact(0.1, DissipationScheme::Implicit, u0, 8000);
  const double overlap_eq =
      std::get<RichefeuCapillary>(wet_parameters(0.1, 0.072).liquid.capillary).kappa() * r10 /
      100.0;
  EXPECT_LT(std::abs(settled.overlap_dev.back()), 1e-9 * overlap_eq) << "statics are exact";
  RecordProperty("final_overlap_error_over_equilibrium",
                 sci(settled.overlap_dev.back() / overlap_eq));

  // Control: without lubrication the explicit scheme is stable for this pair (z = 0.11).
  const ContactRun explicit_dry = run_in_contact(0.0, DissipationScheme::Explicit, u0, 1000);
  EXPECT_TRUE(explicit_dry.finite);
  EXPECT_LT(explicit_dry.max_speed, 2.0 * u0);

  // With lubrication the explicit dashpot multiplies u by about 1 - 257 per step: it reverses
  // and grows by orders of magnitude at once.
  const ContactRun explicit_wet = run_in_contact(0.1, DissipationScheme::Explicit, u0, 50);
  EXPECT_TRUE(!explicit_wet.finite || explicit_wet.max_speed > 100.0 * u0)
      << "explicit max |u| = " << explicit_wet.max_speed;
  RecordProperty("explicit_max_speed_over_u0", sci(explicit_wet.max_speed / u0));
}

TEST(LubricationStability, ReportHasTheLubricationEntryInContact) {
  for (const double eta : {1e-3, 6e-2}) {
    ParticleStore p;
    p.add({0.0, 0.0, 0.0}, r10, rho);
    p.add({3.0 * r10, 0.0, 0.0}, 2.0 * r10, rho); // the lightest pair is two of the smallest
    for (std::size_t k = 0; k < 2; ++k) {
      p.wet()[k] = 1;
      p.liquid_volume()[k] = 0.09 * 4.0 / 3.0 * pi * std::pow(p.radius()[k], 3.0);
    }
    const SimulationParameters sp = wet_parameters(eta, 0.072);
    Simulation sim(std::move(p), sp);
    const StabilityReport report = sim.stability();
    const double m_eff = 0.5 * sphere_mass(r10, rho);
    const double expected =
        1.5 * pi * r10 * r10 * eta / d0 * dt / m_eff; // 3/2 pi R^2 eta/d0 dt/m_eff
    bool found = false;
    for (const StabilityEntry& e : report.entries) {
      if (e.name.find("lubrication") == std::string::npos)
        continue;
      found = true;
      EXPECT_FALSE(e.conservative);
      EXPECT_EQ(e.measure, "gamma dt/m_eff");
      EXPECT_NEAR(e.value, expected, 1e-12 * expected);
    }
    EXPECT_TRUE(found) << report.to_string();
    EXPECT_NE(report.to_string().find("lubrication"), std::string::npos);
    // Water: about half of gamma_n dt/m_eff = 5.46 (docs/study.md §4).
    if (eta == 1e-3) {
      EXPECT_NEAR(expected, 2.57, 0.01);
    }
  }
  // No lubrication entry for a dry run, nor for a wet run with eta = 0.
  for (const bool enabled : {false, true}) {
    ParticleStore p;
    p.add({0.0, 0.0, 0.0}, r10, rho);
    p.add({3.0 * r10, 0.0, 0.0}, r10, rho);
    p.wet()[0] = p.wet()[1] = 1;
    p.liquid_volume()[0] = p.liquid_volume()[1] = 1e-17;
    SimulationParameters sp = wet_parameters(0.0, 0.072);
    sp.liquid.enabled = enabled;
    Simulation sim(std::move(p), sp);
    for (const StabilityEntry& e : sim.stability().entries) {
      EXPECT_EQ(e.name.find("lubrication"), std::string::npos) << e.name;
    }
  }
}

} // namespace
} // namespace granudrum
