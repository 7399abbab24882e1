// Rolling resistance (EPSD2, models/rolling_resistance.hpp) against rigid-body mechanics with a
// constant resisting torque mu_r R f_n: a sphere on an incline stays at rest below
// tan(theta) = mu_r and rolls above it with a = g (sin - mu_r cos) / (1 + I/(m R^2)); a sphere
// rolling on a plane stops at t = I_c omega_0 / (mu_r R f_n); and the study's 10 um spheres at
// dt = 1e-7 s with mu_r = 0.1 rest stably in contact with a wall and with each other.
#include "granudrum/sim/simulation.hpp"
#include "support/dem_scenes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace granudrum {
namespace {

using testing::box_mesh;
using testing::floor_mesh;
using testing::make_wall;
using testing::sphere_mass;

constexpr double g = 9.81, rho = 3500.0, kn = 100.0, kt = 80.0, mu = 0.5, mu_r = 0.1;

struct Setup {
  double radius;
  double dt;
};

// Resolved: a 100 um sphere (omega_n dt = 0.023 on the wall). Study: the smallest sphere of the
// study at its step (omega_n dt = 0.74, the tangential and rolling springs beyond the Verlet
// limit, over-damped contact), where only the implicit sweep is stable.
constexpr Setup resolved{50e-6, 1e-7};
constexpr Setup study{5e-6, 1e-7};

ContactLaw study_law(double rolling_friction) {
  ContactLaw law;
  law.normal.k_n = kn;
  law.tangential.k_t = kt;
  law.tangential.mu = mu;
  law.gamma_n = 5e-5;
  law.gamma_t = 5e-5;
  law.rolling_friction = rolling_friction;
  return law;
}

// A sphere at its equilibrium overlap on the plane y = 0, gravity tilted by theta so that the
// plane descends along +x (as in test_friction.cpp).
Simulation sphere_on_plane(const Setup& s, double theta, double rolling_friction) {
  const double m = sphere_mass(s.radius, rho);
  ParticleStore p;
  p.add({0.0, s.radius - m * g * std::cos(theta) / kn, 0.0}, s.radius, rho);
  SimulationParameters sp;
  sp.dt = s.dt;
  sp.gravity = {g * std::sin(theta), -g * std::cos(theta), 0.0};
  sp.wall = study_law(rolling_friction);
  sp.skin = 0.05 * s.radius;
  Simulation sim(std::move(p), sp);
  sim.add_wall(make_wall(floor_mesh(5e-3), "plane"));
  return sim;
}

std::uint64_t steps_for(double t, double dt) {
  return static_cast<std::uint64_t>(std::llround(t / dt));
}

// Rolling without slip down the incline with the resisting torque M = mu_r R m g cos(theta)
// (R_r = R on a wall): m a = m g sin - F and I a / R = F R - M give
// a = g (sin(theta) - mu_r cos(theta)) / (1 + I/(m R^2)) = 5/7 g (sin - mu_r cos). It needs the
// friction F = 2/5 m a + mu_r m g cos, far below mu m g cos at mu = 0.5.
double rolling_acceleration(double theta) {
  return 5.0 / 7.0 * g * (std::sin(theta) - mu_r * std::cos(theta));
}

struct Motion {
  double acceleration;      // along +x, from v(t1) and v(t2)
  double displacement;      // along x, 0 -> t2
  double late_displacement; // along x, t1 -> t2
  double speed;             // |v| at t2
  bool finite;
};

Motion run_incline(const Setup& s, double tan_theta, double t1, double t2) {
  Simulation sim = sphere_on_plane(s, std::atan(tan_theta), mu_r);
  const double x0 = sim.particles().position()[0].x;
  sim.run(steps_for(t1, s.dt));
  const double v1 = sim.particles().velocity()[0].x;
  const double x1 = sim.particles().position()[0].x;
  sim.run(steps_for(t2 - t1, s.dt));
  const Vec3 v2 = sim.particles().velocity()[0];
  Motion out;
  out.acceleration = (v2.x - v1) / (t2 - t1);
  out.displacement = sim.particles().position()[0].x - x0;
  out.late_displacement = sim.particles().position()[0].x - x1;
  out.speed = norm(v2);
  out.finite = is_finite(v2) && is_finite(sim.particles().position()[0]);
  return out;
}

// At rest: the springs hold the load with the tangential creep m g sin / k_t and the rolling
// angle m g sin R / k_r = m g sin / (k_t R), a displacement of the centre of about twice the
// creep. The load is switched on at t = 0, so the springs overshoot (up to twice the load) and,
// above tan(theta) = mu_r / 2, roll a little during the first oscillations: the total is
// bounded by some creeps (2 measured at 0.5 mu_r, 10-17 at 0.9 mu_r; bound 50), where rolling
// without resistance covers 5/7 g sin t^2 / 2, over 1e8 creeps, in the same time. Once the
// ringing is gone (t1 = 1 ms) it must not move: 0.1 creep over the next 4 ms (0.013 measured),
// and a speed 1e-4 of free rolling's (what is left is the a dt/2 of the stored velocities,
// 1e-5 of it; docs/models.md).
void expect_rests(const Setup& s, double tan_theta, const Motion& got, double t2) {
  const double m = sphere_mass(s.radius, rho);
  const double sn = std::sin(std::atan(tan_theta));
  const double creep = m * g * sn / kt;
  EXPECT_TRUE(got.finite);
  EXPECT_LT(std::abs(got.displacement), 50.0 * creep);
  EXPECT_LT(std::abs(got.late_displacement), 0.1 * creep);
  EXPECT_LT(got.speed, 1e-4 * g * sn * t2);
}

TEST(RollingIncline, SphereRestsBelowTheRollingAngle) {
  // tan(theta) = 0.5 and 0.9 mu_r: the spring's torque m g sin R stays below the cap.
  for (double tan_theta : {0.5 * mu_r, 0.9 * mu_r}) {
    SCOPED_TRACE(::testing::Message() << "tan(theta) = " << tan_theta);
    expect_rests(resolved, tan_theta, run_incline(resolved, tan_theta, 1e-3, 5e-3), 5e-3);
  }
}

TEST(RollingIncline, SphereRollsAboveTheRollingAngleWithTheClosedFormAcceleration) {
  // 1 %: the cap mu_r R f_n is exact while rolling; the ringing of the springs is the only
  // perturbation (1e-3 of the velocity change over the window).
  for (double tan_theta : {1.1 * mu_r, 2.0 * mu_r, 5.0 * mu_r}) {
    SCOPED_TRACE(::testing::Message() << "tan(theta) = " << tan_theta);
    const Motion got = run_incline(resolved, tan_theta, 1e-3, 8e-3);
    const double a = rolling_acceleration(std::atan(tan_theta));
    EXPECT_TRUE(got.finite);
    EXPECT_NEAR(got.acceleration, a, 0.01 * a);
  }
}

TEST(RollingIncline, StudySphereAtTheStudysStepGivesTheSameVerdicts) {
  // 10 um sphere, dt = 1e-7 s: omega dt of the rolling spring on the wall, sqrt(5/2 k_t/m) dt,
  // is 1.0, coupled to the tangential spring's 1.2: the backward-Euler sweep keeps both.
  // Tolerance 2 %: the balances are quasi-static, left in place by the exact step.
  expect_rests(study, 0.9 * mu_r, run_incline(study, 0.9 * mu_r, 1e-3, 5e-3), 5e-3);
  const Motion got = run_incline(study, 2.0 * mu_r, 1e-3, 8e-3);
  const double a = rolling_acceleration(std::atan(2.0 * mu_r));
  EXPECT_TRUE(got.finite);
  EXPECT_NEAR(got.acceleration, a, 0.02 * a);
}

// A sphere rolling without slip on the horizontal plane (v = -omega_z R) with the resisting
// torque M = mu_r R m g: angular momentum about the contact point, I_c omega with
// I_c = I + m R^2 = 7/5 m R^2, falls at the rate M, so it stops at
// t_stop = I_c omega_0 / (mu_r R m g) = 7 v_0 / (5 mu_r g), after s = v_0 t_stop / 2.
struct Stop {
  double t_stop;   // first time the centre's velocity along +x is not positive
  double distance; // travelled by then
  double late_speed;
  double late_drift; // displacement from t_stop to 2 t_stop
};

Stop roll_to_a_stop(const Setup& s, double v0) {
  Simulation sim = sphere_on_plane(s, 0.0, mu_r);
  sim.particles().velocity()[0] = {v0, 0.0, 0.0};
  sim.particles().angular_velocity()[0] = {0.0, 0.0, -v0 / s.radius};
  const double x0 = sim.particles().position()[0].x;
  const double t_closed = 7.0 * v0 / (5.0 * mu_r * g);
  Stop out{};
  const std::uint64_t limit = steps_for(2.0 * t_closed, s.dt);
  std::uint64_t k = 0;
  while (k < limit && sim.particles().velocity()[0].x > 0.0) {
    sim.step();
    ++k;
  }
  out.t_stop = sim.time();
  out.distance = sim.particles().position()[0].x - x0;
  const double x_stop = sim.particles().position()[0].x;
  sim.run(steps_for(out.t_stop, s.dt));
  out.late_speed = norm(sim.particles().velocity()[0]);
  out.late_drift = sim.particles().position()[0].x - x_stop;
  return out;
}

void expect_stops(const Setup& s, double v0, double tol) {
  const Stop got = roll_to_a_stop(s, v0);
  const double t_stop = 7.0 * v0 / (5.0 * mu_r * g);
  EXPECT_NEAR(got.t_stop, t_stop, tol * t_stop);
  EXPECT_NEAR(got.distance, 0.5 * v0 * t_stop, tol * 0.5 * v0 * t_stop);
  // Stopped for good: the springs unload by some creeps (mu_r m g / k_t each; 1.7 and 9.6
  // measured), no more, and the speed left is the stored velocities' offset.
  const double creep = mu_r * sphere_mass(s.radius, rho) * g / kt;
  EXPECT_LT(std::abs(got.late_drift), 10.0 * creep);
  EXPECT_LT(got.late_speed, 1e-3 * v0);
}

TEST(RollingStop, RollingSphereStopsInTheTimeOfTheConstantTorque) {
  expect_stops(resolved, 2e-3, 0.01); // t_stop = 2.85 ms
}

TEST(RollingStop, StudySphereStopsInTheTimeOfTheConstantTorque) {
  expect_stops(study, 2e-3, 0.02);
}

TEST(RollingStop, WithoutRollingResistanceTheSphereKeepsRolling) {
  // The control: the same set-up at mu_r = 0 rolls on at v_0 (the test above can fail).
  Simulation sim = sphere_on_plane(resolved, 0.0, 0.0);
  const double v0 = 2e-3;
  sim.particles().velocity()[0] = {v0, 0.0, 0.0};
  sim.particles().angular_velocity()[0] = {0.0, 0.0, -v0 / resolved.radius};
  sim.run(steps_for(7.0 * v0 / (5.0 * mu_r * g), resolved.dt));
  EXPECT_NEAR(sim.particles().velocity()[0].x, v0, 1e-3 * v0);
}

// ---- stability at the study's step ------------------------------------------------------------

// The study's 10 um spheres (k_n = 100, k_t = 80 N/m, gamma = 5e-5 N s/m, mu = 0.5,
// mu_r = 0.1 for pairs and the floor, dt = 1e-7 s) at rest: a column of three on the floor and
// a 2 x 2 x 2 cube beside it (three contacts a sphere, whose co-rotation modes beat the Verlet
// limit of the tangential springs, docs/models.md). Every sphere is kicked by 1e-6 m/s; the
// contacts may only take that energy out. A spring mode beyond the step's limit would grow
// from the kick (or from round-off) without bound.
TEST(RollingStability, StudyStackAndClusterAtRestOnlyLoseTheirKick) {
  const double r = 5e-6;
  const double m = sphere_mass(r, rho);
  const double w = m * g / kn; // overlap under one sphere's weight
  ParticleStore p;
  // The column at its static overlaps: 3w on the floor, 2w and w between the spheres.
  const double y0 = r - 3.0 * w, y1 = y0 + 2.0 * r - 2.0 * w, y2 = y1 + 2.0 * r - w;
  for (double y : {y0, y1, y2})
    p.add({0.0, y, 0.0}, r, rho);
  // The cube in a box that squeezes it slightly (overlaps of about sq = 1e-12 m, a force of 5 m g),
  // so that its side contacts hold under the kicks.
  const double sq = 1e-12, cx = 20.0 * r;
  for (int iy = 0; iy < 2; ++iy) {
    for (int iz = 0; iz < 2; ++iz) {
      for (int ix = 0; ix < 2; ++ix)
        p.add({cx + (ix ? 1.0 : -1.0) * (r - sq), r - 4.0 * w + iy * (2.0 * r - 2.0 * w),
               (iz ? 1.0 : -1.0) * (r - sq)},
              r, rho);
    }
  }
  for (std::size_t k = 0; k < p.size(); ++k) { // kicks of 1e-6 m/s in scattered directions
    const double a = 2.3 * static_cast<double>(k), b = 1.1 * static_cast<double>(k) + 0.4;
    p.velocity()[k] =
        Vec3{std::cos(a) * std::sin(b), std::cos(b), std::sin(a) * std::sin(b)} * 1e-6;
  }
  SimulationParameters sp;
  sp.dt = 1e-7;
  sp.particle = study_law(mu_r);
  sp.wall = study_law(mu_r);
  sp.skin = 0.2 * r;
  Simulation sim(std::move(p), sp);
  sim.add_wall(make_wall(floor_mesh(4.0 * r), "floor"));
  sim.add_wall(make_wall(box_mesh({cx - 2.0 * r + 2.0 * sq, 0.0, -2.0 * r + 2.0 * sq},
                                  {cx + 2.0 * r - 2.0 * sq, 4.0 * r - 4.0 * w, 2.0 * r - 2.0 * sq}),
                         "box"));
  const auto kinetic = [&sim] {
    const Energies e = sim.energies();
    return e.translational + e.rotational;
  };
  const double kick = kinetic();
  sim.run(steps_for(2.5e-3, sp.dt));
  const double rested = kinetic();
  double peak = rested;
  for (int k = 0; k < 50; ++k) {
    sim.run(steps_for(0.05e-3, sp.dt));
    peak = std::max(peak, kinetic());
  }
  // The kick is gone: what is left (2.5 % of it, measured) is the offset a dt/2 of the stored
  // velocities of resting contacts (docs/models.md), a fixed point of the step: it must stay.
  EXPECT_EQ(sim.pair_contacts(), 14U); // 2 in the column, 12 in the cube: none opened
  EXPECT_LT(rested, 0.05 * kick);
  EXPECT_LE(peak, rested * (1.0 + 1e-6));
}

} // namespace
} // namespace granudrum
