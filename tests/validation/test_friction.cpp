// Coulomb friction with the tangential spring-dashpot (docs/study.md §2) against rigid-body
// mechanics: a sphere launched sliding on a plane ends rolling at 5/7 of its speed; on an incline a
// sphere with locked rotation sticks below the friction angle and slides above it, while a free
// sphere rolls with a = 5/7 g sin(theta) or slides with a = g (sin - mu cos); and the study's
// over-damped 10 um contact at dt = 1e-7 s reaches the same verdicts.
#include "granudrum/sim/simulation.hpp"
#include "support/dem_scenes.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace granudrum {
namespace {

using testing::floor_mesh;
using testing::make_wall;
using testing::sphere_mass;

constexpr double g = 9.81, rho = 3500.0, kn = 100.0;

struct Setup {
  double radius;
  double dt;
  double mu;
};

// The well-resolved case: a 100 um sphere with the study's k_n = 100, k_t = 80 N/m and
// gamma_n = gamma_t = 5e-5 N s/m. On a wall omega_n dt = 0.023 and omega_t dt = 0.04 (free
// sphere); damping ratios 0.06 (normal) and 0.12 (tangential; 0.065 with locked rotation), so
// the contact rings down in 20-80 us (1 / (zeta omega)), short against the 0.5-5 ms of the
// motions measured.
constexpr Setup resolved{50e-6, 1e-7, 0.5};
// The study's smallest sphere at the study's step: omega_n dt = 0.74, omega_t dt = 1.2,
// gamma_n dt / m = 2.7 and gamma_t dt / m_t = 9.5: over-damped, stable only with the exact step.
constexpr Setup study{5e-6, 1e-7, 0.5};

// A sphere resting (at its equilibrium overlap) on the plane y = 0, with gravity tilted by
// theta so that the plane is an incline descending along +x.
Simulation sphere_on_plane(const Setup& s, double theta, bool locked_rotation) {
  const double m = sphere_mass(s.radius, rho);
  ParticleStore p;
  p.add({0.0, s.radius - m * g * std::cos(theta) / kn, 0.0}, s.radius, rho);
  if (locked_rotation)
    p.inv_inertia()[0] = 0.0;
  SimulationParameters sp;
  sp.dt = s.dt;
  sp.gravity = {g * std::sin(theta), -g * std::cos(theta), 0.0};
  sp.wall.normal.k_n = kn;
  sp.wall.tangential.k_t = 80.0;
  sp.wall.gamma_n = 5e-5;
  sp.wall.gamma_t = 5e-5;
  sp.wall.tangential.mu = s.mu;
  sp.skin = 0.05 * s.radius;
  Simulation sim(std::move(p), sp);
  sim.add_wall(make_wall(floor_mesh(5e-3), "plane"));
  return sim;
}

std::uint64_t steps_for(double t, double dt) {
  return static_cast<std::uint64_t>(std::llround(t / dt));
}

// Slip speed of the contact point: v + omega x c with c = (0, -h, 0), h = R - overlap the
// distance from the centre to the plane (the contact point lies on the wall, docs/study.md §2).
double slip_speed(const Simulation& sim) {
  const Vec3 x = sim.particles().position()[0];
  const Vec3 v = sim.particles().velocity()[0];
  const Vec3 w = sim.particles().angular_velocity()[0];
  return norm(v + cross(w, Vec3{0.0, -x.y, 0.0}));
}

// ---- (a) launched sliding without spin on a horizontal plane --------------------------------

void launched_sphere_ends_rolling(const Setup& s, double v0) {
  Simulation sim = sphere_on_plane(s, 0.0, false);
  sim.particles().velocity()[0] = {v0, 0.0, 0.0};
  // Kinetic friction mu m g decelerates the centre (a = -mu g) and spins the sphere up
  // (I dw/dt = mu m g R), until v = w R at t_s = 2 v0 / (7 mu g). Angular momentum about the
  // contact point, m v R + I w, is conserved throughout, so then v = v0 / (1 + 2/5) = 5/7 v0.
  const double t_s = 2.0 * v0 / (7.0 * s.mu * g);
  sim.run(steps_for(0.5 * t_s, s.dt));
  const double v_mid = sim.particles().velocity()[0].x;
  // 1 %: the Coulomb cap mu f_n is exact while sliding; normal ringing (amplitude ~1e-3 of
  // m g here) is the only perturbation.
  EXPECT_NEAR(v_mid, v0 - s.mu * g * 0.5 * t_s, 0.01 * (v0 - v_mid));
  sim.run(steps_for(1.5 * t_s, s.dt));
  const double v_roll = sim.particles().velocity()[0].x;
  EXPECT_NEAR(v_roll, 5.0 / 7.0 * v0, 0.01 * 5.0 / 7.0 * v0); // 1 %, as the brief asks
  // Rolling without slip: v = omega h. 1e-3 v covers the residual tangential ringing.
  EXPECT_LT(slip_speed(sim), 1e-3 * v_roll);
  const Vec3 w = sim.particles().angular_velocity()[0];
  EXPECT_NEAR(-w.z * (sim.particles().position()[0].y), v_roll, 1e-3 * v_roll);
  // ... and keeps rolling at that speed (no rolling resistance in the model, docs/study.md §1).
  sim.run(steps_for(2.0 * t_s, s.dt));
  EXPECT_NEAR(sim.particles().velocity()[0].x, v_roll, 1e-3 * v_roll);
  EXPECT_LT(slip_speed(sim), 1e-3 * v_roll);
}

TEST(FrictionPlane, LaunchedSphereEndsRollingAtFiveSevenths) {
  launched_sphere_ends_rolling(resolved, 0.01);
}

TEST(FrictionPlane, LaunchedSphereEndsRollingAtFiveSeventhsLowFriction) {
  launched_sphere_ends_rolling({resolved.radius, resolved.dt, 0.2}, 0.01);
}

TEST(FrictionPlane, StudyOverDampedContactEndsRollingAtFiveSevenths) {
  // The same law at the study's 10 um sphere and dt: the rolling speed does not depend on the
  // contact law at all, so the over-damped exact step must give it too.
  launched_sphere_ends_rolling(study, 0.01);
}

// ---- (b) incline ----------------------------------------------------------------------------

// A free sphere never sticks on an incline: without rolling resistance (off in the study's
// model) the friction needed to roll without slip, 2/7 m g sin(theta), is always available
// below tan(theta) = 7/2 mu, so it rolls; it slides above. Locking the rotation (inv_inertia
// = 0) turns it into a block, which does stick below tan(theta) = mu. Both are tested.

struct InclineMotion {
  double acceleration;      // along the slope (+x), fitted from v(t1), v(t2)
  double spin_rate;         // d omega_z / dt over the same window
  double displacement;      // along x since the start, at t2
  double late_displacement; // along x between t1 and t2
  double speed;             // |v| at t2
  double slip;              // slip speed of the contact point at t2
  bool finite;
};

InclineMotion run_incline(const Setup& s, double theta_deg, bool locked, double t1, double t2) {
  Simulation sim = sphere_on_plane(s, theta_deg * pi / 180.0, locked);
  const double x0 = sim.particles().position()[0].x;
  sim.run(steps_for(t1, s.dt));
  const double v1 = sim.particles().velocity()[0].x;
  const double x1 = sim.particles().position()[0].x;
  const double w1 = sim.particles().angular_velocity()[0].z;
  sim.run(steps_for(t2 - t1, s.dt));
  const Vec3 v2 = sim.particles().velocity()[0];
  const double w2 = sim.particles().angular_velocity()[0].z;
  InclineMotion out;
  out.acceleration = (v2.x - v1) / (t2 - t1);
  out.spin_rate = (w2 - w1) / (t2 - t1);
  out.displacement = sim.particles().position()[0].x - x0;
  out.late_displacement = sim.particles().position()[0].x - x1;
  out.speed = norm(v2);
  out.slip = slip_speed(sim);
  out.finite = is_finite(v2) && is_finite(sim.particles().position()[0]);
  return out;
}

// Sticking, in closed form: the spring holds the tangential load m g sin(theta) with a creep
// of m g sin(theta) / k_t, and nothing moves. The load is switched on at t = 0, so the spring
// overshoots (to ~1.8 times the load at the locked sphere's damping ratio 0.065) and slips a
// little during the first oscillations above theta = atan(mu / 2): the total displacement is
// bounded by some creeps (20 here, where sliding just above the friction angle covers over
// 1e3 creeps in the same time). Once the ringing is gone (t1 = 1 ms, 14 decay times) the sphere
// must not move at all: 1e-2 creep over the next millisecond, and a speed 1e-4 of what free
// sliding would reach.
void expect_sticks(const Setup& s, double theta_deg, const InclineMotion& got, double t2) {
  const double m = sphere_mass(s.radius, rho);
  const double st = std::sin(theta_deg * pi / 180.0);
  const double creep = m * g * st / 80.0;
  EXPECT_TRUE(got.finite);
  EXPECT_LT(std::abs(got.displacement), 20.0 * creep);
  EXPECT_LT(std::abs(got.late_displacement), 1e-2 * creep);
  EXPECT_LT(got.speed, 1e-4 * g * st * t2);
}

void expect_slides(const Setup& s, double theta_deg, const InclineMotion& got, double tol) {
  const double th = theta_deg * pi / 180.0;
  const double a = g * (std::sin(th) - s.mu * std::cos(th));
  EXPECT_TRUE(got.finite);
  EXPECT_NEAR(got.acceleration, a, tol * a);
}

// Windows: t1 after the contact has rung down, t2 long enough that a 1 % error in the
// acceleration is far above the ringing left in the velocity.
constexpr double t1 = 0.2e-3, t2 = 2e-3;
constexpr double t1_stick = 1e-3;

TEST(FrictionIncline, LockedSphereSticksBelowTheFrictionAngle) {
  // atan(0.5) = 26.57 degrees
  for (double theta : {10.0, 20.0, 26.0}) {
    SCOPED_TRACE(::testing::Message() << "theta = " << theta);
    expect_sticks(resolved, theta, run_incline(resolved, theta, true, t1_stick, t2), t2);
  }
}

TEST(FrictionIncline, LockedSphereSlidesAboveTheFrictionAngle) {
  for (double theta : {28.0, 35.0, 60.0}) {
    SCOPED_TRACE(::testing::Message() << "theta = " << theta);
    expect_slides(resolved, theta, run_incline(resolved, theta, true, t1, t2), 0.01); // 1 %
  }
}

TEST(FrictionIncline, FreeSphereRollsBelowSevenHalvesMu) {
  // tan(theta) < 7/2 mu = 1.75, i.e. theta < 60.26 degrees: a = 5/7 g sin(theta), no slip.
  for (double theta : {10.0, 30.0, 55.0}) {
    SCOPED_TRACE(::testing::Message() << "theta = " << theta);
    const InclineMotion got = run_incline(resolved, theta, false, t1, t2);
    const double a = 5.0 / 7.0 * g * std::sin(theta * pi / 180.0);
    EXPECT_NEAR(got.acceleration, a, 0.01 * a); // 1 %
    EXPECT_NEAR(-got.spin_rate * resolved.radius, a, 0.01 * a);
    EXPECT_LT(got.slip, 1e-3 * got.speed);
  }
}

TEST(FrictionIncline, FreeSphereSlidesAboveSevenHalvesMu) {
  for (double theta : {63.0, 75.0}) {
    SCOPED_TRACE(::testing::Message() << "theta = " << theta);
    const InclineMotion got = run_incline(resolved, theta, false, t1, t2);
    expect_slides(resolved, theta, got, 0.01);
    // Kinetic friction also spins it up at 5 mu g cos(theta) / (2 R).
    const double alpha =
        5.0 * resolved.mu * g * std::cos(theta * pi / 180.0) / (2.0 * resolved.radius);
    EXPECT_NEAR(-got.spin_rate, alpha, 0.01 * alpha);
    EXPECT_GT(got.slip, 0.1 * got.speed);
  }
}

TEST(FrictionIncline, StudyOverDampedContactGivesTheSameVerdicts) {
  // 10 um sphere, gamma = 5e-5 N s/m, dt = 1e-7 s. Tolerance 2 %: at omega_t dt = 1.2 the
  // spring is not resolved, but sticking, rolling and sliding are quasi-static balances
  // (spring = load, cap = mu f_n), which the exact dissipative step leaves in place.
  const double t_end = 2e-3;
  expect_sticks(study, 20.0, run_incline(study, 20.0, true, t1_stick, t_end), t_end);
  expect_slides(study, 35.0, run_incline(study, 35.0, true, t1, t_end), 0.02);
  {
    const InclineMotion got = run_incline(study, 30.0, false, t1, t_end);
    const double a = 5.0 / 7.0 * g * std::sin(30.0 * pi / 180.0);
    EXPECT_TRUE(got.finite);
    EXPECT_NEAR(got.acceleration, a, 0.02 * a);
    EXPECT_LT(got.slip, 1e-2 * got.speed);
  }
  expect_slides(study, 65.0, run_incline(study, 65.0, false, t1, t_end), 0.02);
}

} // namespace
} // namespace granudrum
