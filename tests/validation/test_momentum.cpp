// Conservation of linear and angular momentum (docs/study.md §1 and 2) by a free cluster of
// colliding polydisperse spheres with friction and damping, no gravity and no walls. Every pair
// force acts with equal and opposite force on the two spheres and, the contact point lying on the
// line of centres, with a torque balance that leaves sum (r x m v + I omega) unchanged; the
// half kicks, the drift and the pairwise dissipative impulses each preserve both sums exactly,
// so what remains is round-off.
#include "granudrum/core/constants.hpp"
#include "granudrum/core/rng.hpp"
#include "granudrum/sim/simulation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace granudrum {
namespace {

struct Momenta {
  Vec3 linear;          // sum m v (kg m/s)
  Vec3 angular;         // sum r x m v + I omega about `origin` (kg m^2/s)
  double linear_scale;  // sum |m v|: the size of the terms that cancel
  double angular_scale; // sum |r x m v| + |I omega|
};

Momenta momenta(const ParticleStore& p, const Vec3& origin) {
  Momenta out{};
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec3 mv = p.velocity()[i] * p.mass()[i];
    const Vec3 r = p.position()[i] - origin;
    // I omega with I = 2/5 m R^2 (the rotation is free for every sphere here).
    const Vec3 spin = p.angular_velocity()[i] * (0.4 * p.mass()[i] * p.radius()[i] * p.radius()[i]);
    out.linear += mv;
    out.angular += cross(r, mv) + spin;
    out.linear_scale += norm(mv);
    out.angular_scale += norm(cross(r, mv)) + norm(spin);
  }
  return out;
}

struct Cluster {
  double r_min, r_max, speed, dt;
  DissipationScheme scheme;
  double k_n, k_t, gamma_n, gamma_t, mu;
  int sweep_substeps = 1;
  int threads = 1;
};

// 150 spheres placed at random without overlap in a ball (solid fraction 0.3), sent toward
// the centre with random velocities and spins on top of a common drift and rotation.
ParticleStore make_cluster(const Cluster& c, std::uint64_t seed) {
  Rng rng(seed);
  const std::size_t n = 150;
  std::vector<double> radii(n);
  double volume = 0.0;
  for (double& r : radii) {
    // Volume-uniform radii (docs/study.md §6): number density ~ r^-3 on [r_min, r_max].
    const double u = rng.uniform();
    const double a2 = 1.0 / (c.r_min * c.r_min), b2 = 1.0 / (c.r_max * c.r_max);
    r = 1.0 / std::sqrt(a2 - u * (a2 - b2));
    volume += 4.0 / 3.0 * pi * r * r * r;
  }
  std::sort(radii.begin(), radii.end(), std::greater<>());
  const double ball = std::cbrt(volume / 0.3 * 3.0 / (4.0 * pi));
  const Vec3 centre{0.0, 0.0, 0.0};
  std::vector<Vec3> placed;
  for (double r : radii) {
    for (int attempt = 0;; ++attempt) {
      if (attempt > 100000)
        throw std::runtime_error("could not place the cluster");
      const Vec3 u{rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
      if (norm(u) > 1.0)
        continue;
      const Vec3 x = centre + u * (ball - r);
      bool free = true;
      for (std::size_t k = 0; k < placed.size() && free; ++k) {
        free = norm(x - placed[k]) > r + radii[k];
      }
      if (free) {
        placed.push_back(x);
        break;
      }
    }
  }
  ParticleStore p;
  for (std::size_t k = 0; k < n; ++k)
    p.add(placed[k], radii[k], 3500.0);
  const Vec3 drift{0.3 * c.speed, -0.1 * c.speed, 0.2 * c.speed};
  const Vec3 turn{0.0, 0.0, 0.5 * c.speed / ball};
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec3 rel = p.position()[i] - centre;
    p.velocity()[i] = drift + cross(turn, rel) - rel * (c.speed / ball) +
                      Vec3{rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)} * c.speed;
    p.angular_velocity()[i] = Vec3{rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)} *
                              (c.speed / p.radius()[i]);
  }
  return p;
}

void expect_conserved(const Cluster& c, std::uint64_t steps) {
  SimulationParameters sp;
  sp.dt = c.dt;
  sp.gravity = {};
  sp.particle.normal.k_n = c.k_n;
  sp.particle.tangential.k_t = c.k_t;
  sp.particle.gamma_n = c.gamma_n;
  sp.particle.gamma_t = c.gamma_t;
  sp.particle.tangential.mu = c.mu;
  sp.skin = 0.2 * c.r_min;
  sp.scheme = c.scheme;
  sp.sweep_substeps = c.sweep_substeps;
  sp.threads = c.threads;
  Simulation sim(make_cluster(c, 2024), sp);
  const Vec3 origin{0.0, 0.0, 0.0}; // the centre of the cluster
  const Momenta m0 = momenta(sim.particles(), origin);
  double worst_linear = 0.0, worst_angular = 0.0;
  std::size_t contact_steps = 0, max_contacts = 0;
  for (std::uint64_t s = 0; s < steps; ++s) {
    sim.step();
    contact_steps += sim.pair_contacts();
    max_contacts = std::max(max_contacts, sim.pair_contacts());
    if (s % 100 == 0 || s + 1 == steps) {
      const Momenta m = momenta(sim.particles(), origin);
      worst_linear = std::max(worst_linear, norm(m.linear - m0.linear) / m0.linear_scale);
      worst_angular = std::max(worst_angular, norm(m.angular - m0.angular) / m0.angular_scale);
    }
  }
  // Not vacuous: thousands of frictional contact-steps happened (a study-law contact between
  // the small spheres lasts only a few steps), up to 10 and more at once.
  EXPECT_GT(contact_steps, 5000u);
  EXPECT_GT(max_contacts, 10u);
  // Round-off only. Linear momentum changes only through the kicks and impulses, whose
  // rounding errors (~1e-16 of each term) largely cancel: 1e-13. Angular momentum also sees
  // the drift x += v dt, which rounds each coordinate by up to ulp(x) / 2; for a sphere in
  // free flight that error repeats step after step (same fractional part of v dt / ulp), so
  // r x m v drifts linearly, by up to ~1e-16 of the terms per step: the bound is
  // steps * 1e-16 (2e-12 for 2e4 steps; 1-4e-13 is what one sees). A one-sided force or a
  // torque with the wrong lever arm (R instead of R - overlap / 2 costs ~1e-8 of the scale per
  // contact step here) would break these by many orders of magnitude.
  EXPECT_LT(worst_linear, 1e-13);
  EXPECT_LT(worst_angular, static_cast<double>(steps) * 1e-16);
  ::testing::Test::RecordProperty("worst_relative_linear", ::testing::PrintToString(worst_linear));
  ::testing::Test::RecordProperty("worst_relative_angular",
                                  ::testing::PrintToString(worst_angular));
  ::testing::Test::RecordProperty("contact_steps", ::testing::PrintToString(contact_steps));
  ::testing::Test::RecordProperty("max_contacts", ::testing::PrintToString(max_contacts));
}

TEST(Momentum, StudyLawOverDampedExactStepConservesBoth) {
  // The study's law on 10-50 um spheres at dt = 1e-7 s: gamma dt / m_eff up to 5.5 for the
  // smallest pairs (docs/study.md §4), where only the exact dissipative step is stable.
  expect_conserved(
      {5e-6, 25e-6, 0.2, 1e-7, DissipationScheme::Implicit, 100.0, 80.0, 5e-5, 5e-5, 0.5}, 20000);
}

TEST(Momentum, StudyLawWithSubstepsOfTheSweepOnTwoThreadsConservesBoth) {
  // The same with the sweep in 3 substeps (run.sweep_substeps) and the pairs split between two
  // threads: the extra kicks and decays are pairwise and opposite too.
  expect_conserved(
      {5e-6, 25e-6, 0.2, 1e-7, DissipationScheme::Implicit, 100.0, 80.0, 5e-5, 5e-5, 0.5, 3, 2},
      20000);
}

TEST(Momentum, ResolvedLawExplicitDashpotConservesBoth) {
  // 100-500 um spheres, well resolved (omega dt ~ 0.03): the explicit dashpot as well.
  expect_conserved(
      {50e-6, 250e-6, 0.2, 2e-7, DissipationScheme::Explicit, 100.0, 80.0, 5e-5, 5e-5, 0.5}, 20000);
}

TEST(Momentum, ResolvedLawExactStepHighFrictionConservesBoth) {
  expect_conserved(
      {50e-6, 250e-6, 0.2, 2e-7, DissipationScheme::Implicit, 100.0, 80.0, 5e-4, 5e-4, 0.9}, 20000);
}

} // namespace
} // namespace granudrum
