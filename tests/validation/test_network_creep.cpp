// Over-damped relaxation of a contact network at the study's step: two 10 um spheres stacked on
// a floor (so every contact shares a body with another: the splitting, not the exact pair step)
// pressed by a strong body force from a tenth of their static overlaps to rest. The linear
// spring-dashpot ODE of the stack (docs/study.md §2) is integrated by RK4 at 1e-11 s as the
// reference.
#include "granudrum/core/error.hpp"
#include "granudrum/sim/simulation.hpp"
#include "support/dem_scenes.hpp"

#include <gtest/gtest.h>

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <string>
#include <vector>

namespace granudrum {
namespace {

using testing::floor_mesh;
using testing::make_wall;
using testing::sphere_mass;

constexpr double r10 = 5e-6, rho = 3500.0;

struct Stack {
  std::vector<double> wall_overlap, pair_overlap; // at t_n, n = 0 .. steps (m)
};

// The stack's overlaps at the end of each step of the simulation.
Stack simulate(double dt, double g, int steps, double wall_start, double pair_start,
               int substeps = 1) {
  SimulationParameters sp; // the study's contact law: k_n = 100, gamma_n = 5e-5, mu = 0.5
  sp.dt = dt;
  sp.sweep_substeps = substeps;
  sp.gravity = {0.0, -g, 0.0};
  sp.skin = 0.2 * r10;
  ParticleStore p;
  p.add({0.0, r10 - wall_start, 0.0}, r10, rho);
  p.add({0.0, 3.0 * r10 - wall_start - pair_start, 0.0}, r10, rho);
  Simulation sim(std::move(p), sp);
  sim.add_wall(make_wall(floor_mesh(10.0 * r10), "floor"));
  sim.prepare();
  Stack out;
  const auto record = [&] {
    const ParticleStore& q = sim.particles();
    const double ya = q.position()[q.index_of(0)].y, yb = q.position()[q.index_of(1)].y;
    out.wall_overlap.push_back(r10 - ya);
    out.pair_overlap.push_back(2.0 * r10 - (yb - ya));
  };
  record();
  for (int n = 0; n < steps; ++n) {
    sim.step();
    record();
  }
  return out;
}

// The ODE of the stack: A on the floor (k_n, gamma_n of the wall law), B on A, both pressed
// by m g; y = (lift of A, lift of B, their rates) from the touching start, overlaps >= 0.
Stack reference(double dt, double g, int steps, double wall_start, double pair_start,
                double& min_force) {
  const ContactLaw law{};
  const double m = sphere_mass(r10, rho), k = law.normal.k_n, c = law.gamma_n;
  using State = std::array<double, 4>;
  const auto rate = [&](const State& y) {
    const double dw = -y[0], dp = y[0] - y[1];               // overlaps
    const double vw = -y[2], vp = y[2] - y[3];               // their rates
    const double fw = k * dw + c * vw, fp = k * dp + c * vp; // contact forces, pressing > 0
    min_force = std::min({min_force, fw, fp});
    return State{y[2], y[3], (fw - fp) / m - g, fp / m - g};
  };
  State y{-wall_start, -wall_start - pair_start, 0.0, 0.0};
  Stack out;
  const int sub = 10000;
  const double h = dt / sub;
  min_force = 0.0;
  for (int n = 0; n <= steps; ++n) {
    out.wall_overlap.push_back(-y[0]);
    out.pair_overlap.push_back(y[0] - y[1]);
    for (int s = 0; s < sub && n < steps; ++s) {
      const auto add = [](const State& a, const State& b, double f) {
        return State{a[0] + f * b[0], a[1] + f * b[1], a[2] + f * b[2], a[3] + f * b[3]};
      };
      const State k1 = rate(y), k2 = rate(add(y, k1, h / 2)), k3 = rate(add(y, k2, h / 2)),
                  k4 = rate(add(y, k3, h));
      for (int i = 0; i < 4; ++i)
        y[i] += h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    }
  }
  return out;
}

TEST(NetworkCreep, StackPressedToRestConvergesToTheOverDampedODE) {
  // Over 40 steps of the study's 1e-7 s (4 us, eight of the pair's gamma_n / k_n), to rest. A pair
  // in a network keeps the splitting, with its normal decay in two halves swept in opposite
  // orders (docs/models.md): the test measures how far it is from the ODE at each step, and
  // checks statics, the absence of overshoot and second-order convergence.
  const double g = 2e5; // m g = 3.7e-7 N: a compression of 7e-4 of the radius per sphere's weight
  const double m = sphere_mass(r10, rho), k = ContactLaw{}.normal.k_n;
  const double pair_static = m * g / k, wall_static = 2.0 * m * g / k;
  std::vector<double> pair_errors;
  for (double dt : {1.5e-7, 1e-7, 5e-8, 2.5e-8, 1e-8, 5e-9}) {
    const int n = static_cast<int>(std::lround(40 * 1e-7 / dt));
    // Both contacts already pressed (a tenth of their static overlaps): a network from the start.
    const double wall_start = 0.1 * wall_static, pair_start = 0.1 * pair_static;
    const Stack sim = simulate(dt, g, n, wall_start, pair_start);
    double min_force = 0.0;
    const Stack ref = reference(dt, g, n, wall_start, pair_start, min_force);
    EXPECT_GE(min_force, -1e-12) << "the reference left the pressed regime";
    double worst_pair = 0.0, worst_wall = 0.0, largest_pair = 0.0;
    for (int i = 0; i <= n; ++i) {
      worst_pair = std::max(worst_pair, std::abs(sim.pair_overlap[i] - ref.pair_overlap[i]));
      worst_wall = std::max(worst_wall, std::abs(sim.wall_overlap[i] - ref.wall_overlap[i]));
      largest_pair = std::max(largest_pair, sim.pair_overlap[i]);
    }
    pair_errors.push_back(worst_pair / pair_static);
    RecordProperty(fmt::format("worst_pair_error_of_static_dt_{:g}", dt),
                   fmt::format("{:.3g}", worst_pair / pair_static));
    RecordProperty(fmt::format("worst_wall_error_of_static_dt_{:g}", dt),
                   fmt::format("{:.3g}", worst_wall / wall_static));
    RecordProperty(fmt::format("largest_pair_overlap_of_static_dt_{:g}", dt),
                   fmt::format("{:.3g}", largest_pair / pair_static));
    // Statics exact: both contacts end at rest at m g / k_n and 2 m g / k_n.
    EXPECT_NEAR(sim.pair_overlap[n] / pair_static, 1.0, 0.02) << "dt " << dt;
    EXPECT_NEAR(sim.wall_overlap[n] / wall_static, 1.0, 0.02) << "dt " << dt;
    // The over-damped ODE never overshoots. One sweep in one order did, by 57 % at 1e-7 s: the
    // pair it took first lost the relative velocity that the pair after it gave back.
    EXPECT_LT(largest_pair / pair_static, 1.2) << "dt " << dt;
    if (dt == 1e-7) { // measured 0.34 (one sweep in one order: 0.88)
      EXPECT_LT(worst_pair / pair_static, 0.45);
    }
  }
  // Convergence at second order: from 2.5e-8 to 1e-8 s the error falls by more than 4 (2.5^2 =
  // 6.25; measured 5.6, where one sweep in one order gave 2.7, first order), and it falls at
  // every smaller step.
  for (std::size_t i = 1; i < pair_errors.size(); ++i)
    EXPECT_LT(pair_errors[i], pair_errors[i - 1]) << "step " << i;
  EXPECT_GT(pair_errors[3] / pair_errors[4], 4.0);
  EXPECT_LT(pair_errors.back(), 0.01);
}

// The same stack with the sweep's window cut into substeps (run.sweep_substeps) with the forces
// frozen: the creep error of the kick-damp-kick window (the half-kick after the decay moves a
// saturated pair by a dt^2/2 per step instead of the over-damped a dt^2/z) falls with the count,
// to what the frozen forces leave (docs/models.md, "networks").
TEST(NetworkCreep, SubstepsOfTheSweepConvergeTheStackAtTheStudysStep) {
  const double g = 2e5;
  const double m = sphere_mass(r10, rho), k = ContactLaw{}.normal.k_n;
  const double pair_static = m * g / k, wall_static = 2.0 * m * g / k;
  const auto worst_error = [&](double dt, int substeps, double& largest) {
    const int n = static_cast<int>(std::lround(40 * 1e-7 / dt));
    const double wall_start = 0.1 * wall_static, pair_start = 0.1 * pair_static;
    const Stack sim = simulate(dt, g, n, wall_start, pair_start, substeps);
    double min_force = 0.0;
    const Stack ref = reference(dt, g, n, wall_start, pair_start, min_force);
    double worst = 0.0;
    largest = 0.0;
    for (int i = 0; i <= n; ++i) {
      worst = std::max(worst, std::abs(sim.pair_overlap[i] - ref.pair_overlap[i]));
      largest = std::max(largest, sim.pair_overlap[i]);
    }
    // Statics exact with substeps too.
    EXPECT_NEAR(sim.pair_overlap[n] / pair_static, 1.0, 0.02) << substeps << " substeps";
    EXPECT_NEAR(sim.wall_overlap[n] / wall_static, 1.0, 0.02) << substeps << " substeps";
    return worst / pair_static;
  };
  std::vector<double> errors;
  for (int substeps : {1, 3, 5}) {
    for (double dt : {1.5e-7, 1e-7}) {
      double largest = 0.0;
      const double e = worst_error(dt, substeps, largest);
      RecordProperty(fmt::format("worst_pair_error_of_static_dt_{:g}_substeps_{}", dt, substeps),
                     fmt::format("{:.3g}", e));
      RecordProperty(
          fmt::format("largest_pair_overlap_of_static_dt_{:g}_substeps_{}", dt, substeps),
          fmt::format("{:.3g}", largest / pair_static));
      EXPECT_LT(largest / pair_static, 1.2) << dt << " s, " << substeps << " substeps";
      if (dt == 1e-7)
        errors.push_back(e);
    }
  }
  // At the study's step: 0.34 without substeps (the test above); measured 0.091 with 3 and 0.055
  // with 5 substeps, where the frozen forces' own error (0.054 with 8) is reached.
  EXPECT_LT(errors[1], 0.5 * errors[0]);
  EXPECT_LT(errors[1], 0.15);
  EXPECT_LT(errors[2], errors[1]);
}

// A count the step cannot honour is refused, not run as another one.
TEST(NetworkCreep, SubstepsNeedAnOddCountAndTheImplicitSweep) {
  const auto refused = [](int substeps, DissipationScheme scheme, const std::string& words) {
    SimulationParameters sp;
    sp.sweep_substeps = substeps;
    sp.scheme = scheme;
    ParticleStore p;
    p.add({0.0, r10, 0.0}, r10, rho);
    try {
      Simulation sim(std::move(p), sp);
      ADD_FAILURE() << substeps << " substeps were accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  refused(2, DissipationScheme::Implicit, "run.sweep_substeps = 2 must be an odd count");
  refused(0, DissipationScheme::Implicit, "run.sweep_substeps = 0 must be an odd count");
  refused(3, DissipationScheme::Explicit, "needs the implicit dissipative sweep");
}

} // namespace
} // namespace granudrum
