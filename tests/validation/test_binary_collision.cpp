// Binary normal collision with the linear spring-dashpot: restitution and contact duration
// against the closed form, under- and over-damped, and the stability of the dissipative step
// where an explicit dashpot diverges (docs/study.md §2 and 4).
#include "granudrum/sim/simulation.hpp"
#include "support/analytic.hpp"

#include <gtest/gtest.h>

namespace granudrum {
namespace {

struct CollisionResult {
  double restitution;
  double overlap_duration;
  double max_overlap;
};

// Two equal spheres of diameter d approach head-on with relative speed v0 in free space.
CollisionResult collide(double diameter, double k_n, double gamma_n, double v0, double dt,
                        DissipationScheme scheme) {
  ParticleStore p;
  const double r = 0.5 * diameter;
  const double gap0 = 0.02 * diameter;
  p.add({0.0, 0.0, 0.0}, r, 3500.0);
  p.add({2.0 * r + gap0, 0.0, 0.0}, r, 3500.0);
  p.velocity()[0] = {0.5 * v0, 0.0, 0.0};
  p.velocity()[1] = {-0.5 * v0, 0.0, 0.0};
  SimulationParameters sp;
  sp.dt = dt;
  sp.gravity = {};
  sp.particle.normal.k_n = k_n;
  sp.particle.gamma_n = gamma_n;
  sp.particle.gamma_t = gamma_n;
  sp.skin = 0.2 * diameter;
  sp.scheme = scheme;
  Simulation sim(std::move(p), sp);
  double contact_time = 0.0, max_overlap = 0.0;
  bool touched = false;
  double prev_overlap = 0.0;
  for (int s = 0; s < 10'000'000; ++s) {
    sim.step();
    const auto x = sim.particles().position();
    const double overlap = diameter - (x[1].x - x[0].x);
    if (overlap > 0.0) {
      // Linear interpolation of the crossing at the start of the contact.
      contact_time +=
          !touched ? sim.parameters().dt * overlap / (overlap - prev_overlap) : sim.parameters().dt;
      touched = true;
      max_overlap = std::max(max_overlap, overlap);
    } else if (touched) {
      contact_time -= sim.parameters().dt * (1.0 - prev_overlap / (prev_overlap - overlap));
      contact_time += sim.parameters().dt;
      break;
    }
    prev_overlap = overlap;
  }
  const auto v = sim.particles().velocity();
  return {(v[1].x - v[0].x) / v0, contact_time, max_overlap};
}

constexpr double d10 = 10e-6;
double mass10() {
  return 3500.0 * 4.0 / 3.0 * pi * std::pow(0.5 * d10, 3);
}

TEST(BinaryCollision, UnderDampedMatchesClosedForm) {
  const double m_eff = 0.5 * mass10();
  const double k = 100.0, gamma = 2e-6; // damping ratio about 0.1
  const auto ref = testing::linear_dashpot_collision(m_eff, k, gamma, 0.1);
  const double dt = ref.overlap_duration / 2000.0;
  const auto got = collide(d10, k, gamma, 0.1, dt, DissipationScheme::Implicit);
  EXPECT_NEAR(got.restitution, ref.restitution, 0.01 * ref.restitution);
  EXPECT_NEAR(got.overlap_duration, ref.overlap_duration, 0.01 * ref.overlap_duration);
}

TEST(BinaryCollision, OverDampedStudyPairMatchesClosedForm) {
  // The study's 10 um pair: k_n = 100 N/m, gamma_n = 5e-5 N s/m, damping ratio 2.6.
  const double m_eff = 0.5 * mass10();
  const double k = 100.0, gamma = 5e-5;
  EXPECT_NEAR(gamma / (2.0 * std::sqrt(k * m_eff)), 2.61, 0.01);
  const auto ref = testing::linear_dashpot_collision(m_eff, k, gamma, 0.1);
  const double dt = ref.force_zero_time / 2000.0;
  const auto got = collide(d10, k, gamma, 0.1, dt, DissipationScheme::Implicit);
  EXPECT_NEAR(got.restitution, ref.restitution, 0.01 * ref.restitution);
  EXPECT_NEAR(got.overlap_duration, ref.overlap_duration, 0.01 * ref.overlap_duration);
}

TEST(BinaryCollision, StudyTimeStepStableWhereExplicitDashpotDiverges) {
  const double m_eff = 0.5 * mass10();
  const double k = 100.0, gamma = 5e-5, dt = 1e-7;
  EXPECT_NEAR(gamma * dt / m_eff, 5.46, 0.01); // gamma dt / m_eff of docs/study.md §4
  const auto ref = testing::linear_dashpot_collision(m_eff, k, gamma, 0.1);
  const auto exact = collide(d10, k, gamma, 0.1, dt, DissipationScheme::Implicit);
  const auto explicit_ = collide(d10, k, gamma, 0.1, dt, DissipationScheme::Explicit);
  // The explicit dashpot reverses and amplifies the approach velocity: energy is created.
  EXPECT_GT(explicit_.restitution, 1.5);
  // The exact step dissipates, as the over-damped contact must, with e close to the reference
  // even though the whole contact lasts about one step.
  EXPECT_GE(exact.restitution, 0.0);
  EXPECT_LT(exact.restitution, 0.1);
  EXPECT_LT(std::abs(exact.restitution - ref.restitution), 0.05);
  RecordProperty("restitution_exact_dt1e-7", std::to_string(exact.restitution));
  RecordProperty("restitution_reference", std::to_string(ref.restitution));
}

} // namespace
} // namespace granudrum
