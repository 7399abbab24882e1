// Energy conservation without dissipation (docs/study.md §1 and 2): with gamma_n = gamma_t = 0 and
// mu = 0 the only forces are linear normal springs (particle-particle and particle-facet) and
// gravity, and velocity-Verlet must keep the total energy (kinetic + rotational +
// gravitational + elastic, Simulation::energies()) of a packing of polydisperse spheres in a
// box of flat facet walls constant up to its own bounded discretisation error.
//
// Why the error is bounded and how large: for a linear spring velocity-Verlet exactly conserves
// a 'shadow' energy that differs from the true one by (omega dt)^2 / 4 of the spring's elastic
// energy, so while contacts persist the measured energy oscillates about a constant, it does
// not drift. A contact that opens or closes within a step (the force has a kink there) adds an
// error of the same relative order and of either sign; those add up like a random walk, not
// secularly (measured here: the error at 4e5 steps is about twice that at 1e5, both signs
// occur). At omega dt = 0.1 for the stiffest pair (two of the smallest spheres) the scale is
// 2.5e-3 of the energy held in the springs, which is a fraction of the energy in play. A
// secular error (a force that does work it should not, an elastic energy that misses a
// contact, a one-step lag in the force) grows linearly and breaks the bounds below.
#include "granudrum/core/rng.hpp"
#include "granudrum/sim/simulation.hpp"
#include "support/dem_scenes.hpp"

#include <gtest/gtest.h>

#include <limits>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace granudrum {
namespace {

using testing::box_mesh;
using testing::make_wall;
using testing::sphere_mass;

constexpr double r_min = 0.5e-3, r_max = 1.0e-3, rho = 3500.0, g = 9.81, kn = 100.0;
constexpr double W = 10e-3, H = 30e-3; // box [0, W] x [0, H] x [0, W]

// dt with omega dt = `omega_dt` for the stiffest spring: two of the smallest spheres
// (m_eff = m_min / 2) on k_n. The wall spring (m_eff = m_min) is softer.
double step_for(double omega_dt) {
  return omega_dt / std::sqrt(kn / (0.5 * sphere_mass(r_min, rho)));
}

SimulationParameters conservative(double dt, const Vec3& gravity) {
  SimulationParameters sp;
  // Soft springs and no damping: deep overlaps are part of this conservative test, so the
  // engine's blow-up guard (a runaway-overlap check for real DEM runs) is off.
  sp.max_overlap_fraction = std::numeric_limits<double>::infinity();
  sp.dt = dt;
  sp.gravity = gravity;
  sp.particle.normal.k_n = kn;
  sp.particle.gamma_n = 0.0;
  sp.particle.gamma_t = 0.0;
  sp.particle.tangential.mu = 0.0;
  sp.wall = sp.particle;
  sp.skin = 0.1 * r_min;
  return sp;
}

struct Drift {
  double worst;          // max |E(t) - E(0)| / scale over the samples
  double final_error;    // (E(end) - E(0)) / scale
  double max_elastic;    // largest elastic energy / scale seen
  std::size_t max_pairs; // largest number of particle contacts at once
};

Drift track(Simulation& sim, std::uint64_t steps, double scale) {
  sim.prepare();
  const double e0 = sim.energies().total();
  Drift d{};
  for (std::uint64_t s = 1; s <= steps; ++s) {
    sim.step();
    if (s % 50 == 0 || s == steps) {
      const Energies e = sim.energies();
      d.worst = std::max(d.worst, std::abs(e.total() - e0) / scale);
      d.final_error = (e.total() - e0) / scale;
      d.max_elastic = std::max(d.max_elastic, e.elastic / scale);
      d.max_pairs = std::max(d.max_pairs, sim.pair_contacts());
    }
  }
  return d;
}

// 200 spheres, radii uniform on [r_min, r_max], on a jittered lattice from 2 mm above the floor
// up to ~27 mm, at rest.
ParticleStore dropped_bed() {
  Rng rng(5);
  ParticleStore p;
  const double a = 2.1 * r_max;
  int n = 0;
  for (int j = 0; n < 200; ++j) {
    for (int i = 0; i < 4 && n < 200; ++i) {
      for (int k = 0; k < 4 && n < 200; ++k, ++n) {
        const Vec3 x =
            Vec3{1.4e-3 + 1.1 * a * i, 2e-3 + a * j, 1.4e-3 + 1.1 * a * k} +
            Vec3{rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)} * (0.04 * r_max);
        p.add(x, rng.uniform(r_min, r_max), rho);
      }
    }
  }
  return p;
}

// The energy in play when the bed is dropped from rest: its potential energy above the height
// at which every sphere would rest on the floor, sum m g (y - R). About 40 % of it is kinetic
// at any time once the bed is flying about; up to ~15 % sits in the springs.
double drop_scale(const ParticleStore& p) {
  double e = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i)
    e += p.mass()[i] * g * (p.position()[i].y - p.radius()[i]);
  return e;
}

Drift run_dropped(double omega_dt, std::uint64_t steps) {
  ParticleStore p = dropped_bed();
  const double scale = drop_scale(p);
  Simulation sim(std::move(p), conservative(step_for(omega_dt), {0.0, -g, 0.0}));
  sim.add_wall(make_wall(box_mesh({0.0, 0.0, 0.0}, {W, H, W}), "box"));
  return track(sim, steps, scale);
}

TEST(Energy, DroppedBedKeepsItsEnergyOver1e5Steps) {
  // omega dt = 0.1, 1e5 steps (0.96 s: the bed falls, piles up and keeps bouncing, with 20-40
  // particle contacts and ~15 wall contacts at any time). Bound: 1e-3 of the energy in play,
  // from (omega dt)^2 / 4 = 2.5e-3 of the <= 15 % held in springs, with a factor ~3 for the
  // contact onsets (measured: 3.5e-4).
  const Drift d = run_dropped(0.1, 100'000);
  EXPECT_LT(d.worst, 1e-3);
  EXPECT_GT(d.max_elastic, 0.05); // not vacuous: the springs carried energy
  EXPECT_GT(d.max_pairs, 20u);
  ::testing::Test::RecordProperty("worst_relative_energy_error", ::testing::PrintToString(d.worst));
}

TEST(Energy, DroppedBedErrorShrinksWithTheSquareOfTheStep) {
  // The same bed for the same simulated time at omega dt = 0.05: a second-order error must be
  // within a quarter of the bound above (the trajectory differs, being chaotic, but the error's
  // size follows (omega dt)^2).
  const Drift d = run_dropped(0.05, 200'000);
  EXPECT_LT(d.worst, 0.25e-3);
  ::testing::Test::RecordProperty("worst_relative_energy_error", ::testing::PrintToString(d.worst));
}

TEST(Energy, CompressedDensePackingKeepsItsEnergy) {
  // A dense packing without gravity: 250 spheres placed at random without overlap in the box
  // [0, 10 mm]^3 up to a solid fraction of 0.35, then all radii grown by 12 % (solid fraction
  // 0.49, overlaps up to 11 % of R_i + R_j, hundreds of contacts at once): the packing
  // expands against the walls and rattles, every sphere in contact most of the time. Scale:
  // the initial (elastic) energy, of which about a third stays in the springs: the oscillating
  // part is up to 2.5e-3 / 3 ~ 8e-4, and contacts keep opening and closing; bound 2e-3 (measured:
  // 6.4e-4 at 1e5 steps).
  Rng rng(11);
  const double side = 10e-3, grow = 1.12;
  std::vector<double> radii(250);
  double volume = 0.0;
  for (double& r : radii)
    r = rng.uniform(r_min, r_max) / grow;
  std::sort(radii.begin(), radii.end(), [](double x, double y) { return x > y; });
  ParticleStore p;
  std::vector<Vec3> placed;
  for (double r : radii) {
    const double R = grow * r;
    for (int attempt = 0; attempt < 200000; ++attempt) {
      const Vec3 x{rng.uniform(R, side - R), rng.uniform(R, side - R), rng.uniform(R, side - R)};
      bool free = true;
      for (std::size_t k = 0; k < placed.size() && free; ++k)
        free = norm(x - placed[k]) > r + radii[k];
      if (free) {
        placed.push_back(x);
        p.add(x, R, rho);
        volume += 4.0 / 3.0 * pi * R * R * R;
        break;
      }
    }
  }
  ASSERT_EQ(p.size(), radii.size());
  ASSERT_GT(volume / (side * side * side), 0.45);
  // The radii are again on [r_min, r_max]: omega dt = 0.1 for the smallest pair, as above.
  Simulation sim(std::move(p), conservative(step_for(0.1), {}));
  sim.add_wall(make_wall(box_mesh({0.0, 0.0, 0.0}, {side, side, side}), "box"));
  sim.prepare();
  const double scale = sim.energies().total();
  ASSERT_GT(scale, 0.0);
  const Drift d = track(sim, 100'000, scale);
  EXPECT_LT(d.worst, 2e-3);
  EXPECT_GT(d.max_pairs, 200u);
  ::testing::Test::RecordProperty("worst_relative_energy_error", ::testing::PrintToString(d.worst));
}

} // namespace
} // namespace granudrum
