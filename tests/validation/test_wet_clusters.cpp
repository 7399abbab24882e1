// Wet clusters at the study's parameters (docs/study.md §4, 9): 10 um spheres held by liquid
// bridges, k_n = 100, k_t = 80 N/m, gamma = 5e-5 N s/m, dt = 1e-7 s. The capillary pull (kappa R =
// 2.3e-6 N, 1e5 times the weight) keeps the contacts from sliding, so the tangential springs of
// a cluster act together: the co-rotation mode of a tetrahedron (every sphere spinning the same
// way) has omega^2 = 5 z k_t / m with z = 3 contacts per sphere, omega dt = 2.56 > 2, beyond
// velocity-Verlet although each pair alone has omega_t dt = 1.75. The implicit tangential step
// must hold such clusters; each must come to rest with its bridges, its liquid and its
// momentum as they were (before this scheme, the study's wet drum blew up within 645 steps).
#include "granudrum/core/rng.hpp"
#include "granudrum/integrate/dissipative_step.hpp"
#include "granudrum/sim/simulation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace granudrum {
namespace {

constexpr double r10 = 5e-6, rho = 3500.0, dt = 1e-7;

SimulationParameters study_wet(double friction) {
  SimulationParameters sp; // the study's contact law and dt are the defaults
  sp.gravity = {};
  sp.skin = 0.2 * r10;
  sp.particle.tangential.mu = friction;
  sp.liquid.enabled = true;
  sp.liquid.lubrication.viscosity = 1e-3;
  sp.liquid.lubrication.asperity = 5e-9;
  return sp;
}

struct ClusterRun {
  double max_slip_end = 0.0; // after the run: largest relative velocity at a contact point (m/s)
  double max_overlap = 0.0;  // over the run, of the radius
  std::uint64_t formed = 0, ruptured = 0;
  Vec3 momentum_start{}, momentum_end{};
  double liquid_start = 0.0, liquid_end = 0.0;
};

ClusterRun run_cluster(const std::vector<Vec3>& centres, double friction, const Vec3& drift,
                       int steps) {
  ParticleStore p;
  for (const Vec3& c : centres)
    p.add(c, r10, rho);
  const double v_l = 0.09 * 4.0 / 3.0 * pi * r10 * r10 * r10;
  for (std::size_t i = 0; i < p.size(); ++i) {
    p.wet()[i] = 1;
    p.liquid_volume()[i] = v_l;
    p.velocity()[i] = drift; // a common drift: momentum to conserve, no angular momentum
  }
  Simulation sim(std::move(p), study_wet(friction));
  sim.prepare();
  ClusterRun out;
  const auto momentum = [&] {
    Vec3 sum{};
    for (std::size_t i = 0; i < sim.particles().size(); ++i)
      sum += sim.particles().velocity()[i] * sim.particles().mass()[i];
    return sum;
  };
  out.momentum_start = momentum();
  out.liquid_start = sim.liquid_balance().total();
  for (int s = 0; s < steps; ++s) {
    sim.step();
    const auto x = sim.particles().position();
    for (std::size_t i = 0; i < x.size(); ++i) {
      for (std::size_t j = i + 1; j < x.size(); ++j)
        out.max_overlap = std::max(out.max_overlap, (2.0 * r10 - norm(x[i] - x[j])) / r10);
    }
  }
  out.momentum_end = momentum();
  out.liquid_end = sim.liquid_balance().total();
  // At rest every contact point is still relative to its partner. A cluster may still turn as
  // a rigid body and a sphere spin about a contact normal: the model has no rolling or
  // twisting resistance (docs/study.md §1), and the angular momentum of such motions is conserved.
  const auto x = sim.particles().position();
  const auto v = sim.particles().velocity();
  const auto w = sim.particles().angular_velocity();
  for (std::size_t i = 0; i < x.size(); ++i) {
    for (std::size_t j = i + 1; j < x.size(); ++j) {
      const Vec3 d = x[i] - x[j];
      const double dist = norm(d);
      if (dist >= 2.0 * r10)
        continue;
      const Vec3 n = d / dist;
      const double b = 0.5 * dist; // equal spheres: the contact point is midway
      const Vec3 slip = v[i] + cross(w[i], n * (-b)) - v[j] - cross(w[j], n * b);
      out.max_slip_end = std::max(out.max_slip_end, norm(slip));
    }
  }
  out.formed = sim.bridges_formed();
  out.ruptured = sim.bridges_ruptured();
  return out;
}

void expect_at_rest(const ClusterRun& r, std::size_t bridges) {
  // The capillary pull alone would reach kappa R dt / m = 0.12 m/s in one step; at rest the
  // contact points do not move against each other.
  EXPECT_LT(r.max_slip_end, 1e-9);
  // Equilibrium overlaps are kappa R / k_n = 0.005 R (and a few times that where a sphere has
  // several bridges pulling it in); a blow-up shows as overlaps of 0.25 R and more.
  EXPECT_LT(r.max_overlap, 0.05);
  EXPECT_EQ(r.formed, bridges);
  EXPECT_EQ(r.ruptured, 0u);
  EXPECT_LT(norm(r.momentum_end - r.momentum_start),
            1e-10 * norm(r.momentum_start)); // round-off over the run
  EXPECT_NEAR(r.liquid_end, r.liquid_start, 1e-14 * r.liquid_start);
}

std::vector<Vec3> tetrahedron() {
  const double a = 2.0 * r10 * 0.999; // touching: all six bridges form at once
  return {{0.0, 0.0, 0.0},
          {a, 0.0, 0.0},
          {0.5 * a, 0.5 * std::sqrt(3.0) * a, 0.0},
          {0.5 * a, std::sqrt(3.0) / 6.0 * a, std::sqrt(2.0 / 3.0) * a}};
}

TEST(WetCluster, TetrahedronComesToRestAtTheStudyStep) {
  for (const double friction : {0.5, 100.0}) { // 100: no contact ever slides
    SCOPED_TRACE(friction);
    expect_at_rest(run_cluster(tetrahedron(), friction, {3e-3, -1e-3, 2e-3}, 20000), 6);
  }
}

TEST(WetCluster, RandomAggregateComesToRestAtTheStudyStep) {
  // 40 spheres stuck one by one onto a random sphere of the aggregate (touching it, apart from
  // the others): a loose branched cluster whose bridges pull it into a compact one.
  Rng rng(5);
  std::vector<Vec3> c{{0.0, 0.0, 0.0}};
  while (c.size() < 40) {
    const Vec3& base =
        c[static_cast<std::size_t>(rng.uniform() * static_cast<double>(c.size())) % c.size()];
    const Vec3 d{rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5};
    if (norm(d) < 0.05 || norm(d) > 0.5)
      continue;
    const Vec3 x = base + d * (2.0 * r10 * 0.999 / norm(d));
    bool free = true;
    for (const Vec3& q : c)
      free = free && (&q == &base || norm(x - q) >= 2.0 * r10 * 0.999);
    if (free)
      c.push_back(x);
  }
  const ClusterRun r = run_cluster(c, 100.0, {3e-3, -1e-3, 2e-3}, 20000);
  EXPECT_LT(r.max_slip_end, 1e-9);
  EXPECT_LT(r.max_overlap, 0.05);
  EXPECT_GE(r.formed, 39u); // the tree's bridges, and more as it compacts
  EXPECT_EQ(r.ruptured, 0u);
  EXPECT_NEAR(r.liquid_end, r.liquid_start, 1e-14 * r.liquid_start);
}

TEST(DissipativeSweep, NeverRaisesTheKineticEnergyBetweenTheHalfKicks) {
  // The sweep acts on the velocities between the two half-kicks of the same force, where the
  // leapfrog invariant is the kinetic energy plus a function of the positions alone: each
  // pairwise update must lower that kinetic energy (translation and spin), whatever the
  // damping, the mass ratio and the number of pairs sharing a particle.
  Rng rng(3);
  const std::size_t n = 12;
  for (int trial = 0; trial < 500; ++trial) {
    std::vector<Vec3> v(n), w(n);
    std::vector<double> inv_m(n), inv_i(n);
    const auto g = [&] { return rng.uniform() - 0.5; };
    for (std::size_t i = 0; i < n; ++i) {
      v[i] = {g(), g(), g()};
      w[i] = Vec3{g(), g(), g()} * 1e5;
      const double r = 5e-6 * (1.0 + 4.0 * rng.uniform());
      const double m = rho * 4.0 / 3.0 * pi * r * r * r;
      inv_m[i] = 1.0 / m;
      inv_i[i] = 1.0 / (0.4 * m * r * r);
    }
    std::vector<DissipativePair> pairs;
    for (int k = 0; k < 40; ++k) {
      DissipativePair p;
      const auto pick = [&] {
        return static_cast<std::uint32_t>(
            static_cast<std::size_t>(rng.uniform() * static_cast<double>(n)) % n);
      };
      p.i = pick();
      p.j = pick();
      if (p.i == p.j)
        p.j = DissipativePair::wall_partner;
      const Vec3 d{g(), g(), g()};
      p.normal = d / norm(d);
      p.branch_i = p.branch_j = 5e-6;
      p.elastic_normal = 1e-6 * rng.uniform();
      p.gamma_n = 5e-5 * 10.0 * rng.uniform();
      p.gamma_t = 5e-5 * 10.0 * rng.uniform();
      p.gamma_lub = rng.uniform() < 0.5 ? 1e-3 * rng.uniform() : 0.0;
      p.mu = rng.uniform() < 0.5 ? 0.5 : 100.0;
      pairs.push_back(p);
    }
    const auto kinetic = [&] {
      double e = 0.0;
      for (std::size_t i = 0; i < n; ++i)
        e += 0.5 * (norm2(v[i]) / inv_m[i] + norm2(w[i]) / inv_i[i]);
      return e;
    };
    const double before = kinetic();
    const std::vector<Vec3> no_force(n);
    const std::vector<std::uint32_t> counts(n, 1);
    apply_dissipation(pairs, DissipativeState{v, w, inv_m, inv_i, no_force, counts}, dt);
    ASSERT_LE(kinetic(), before * (1.0 + 1e-13)) << "trial " << trial;
  }
}

} // namespace
} // namespace granudrum
