// Tangential history (docs/study.md §2): the stored displacement delta_t stays in the current
// tangent plane as the contact turns, keeps its length while nothing slips, is capped so that |k_t
// delta_t| <= mu f_n while the contact slides, follows its pair across neighbour rebuilds and
// reorderings, and is erased when the contact ends (pairs and walls).
#include "granudrum/core/rng.hpp"
#include "granudrum/sim/simulation.hpp"
#include "support/dem_scenes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <numeric>
#include <vector>

namespace granudrum {
namespace {

using testing::pair_slot;
using testing::wall_slot;

constexpr double kn = 100.0, kt = 80.0, mu = 0.5;

// ---- a sphere orbiting another in contact ---------------------------------------------------
//
// B (radius 0.5 mm) goes round A (radius 1 mm, at the origin) on a circle in the xy plane at a
// fixed overlap of 10 um, 20 times. There is no force that could keep a free sphere on such an
// orbit, so the motion is prescribed: both spheres are given a huge mass (1e6 kg) and locked
// rotation, which makes the contact forces change their motion by nothing measurable, and
// before each step B's position and velocity are set so that the drift lands it on the orbit.
// What is measured is what the engine does with the history of a contact whose normal turns
// by 2 pi per revolution: B's spin (set by the test) decides whether the contact slides or rolls.

struct Orbit {
  static constexpr double ra = 1e-3, rb = 0.5e-3, overlap = 10e-6;
  static constexpr double dt = 1e-6;
  static constexpr int steps_per_turn = 4000;
  static constexpr double distance = ra + rb - overlap;
  double omega_orbit = 2.0 * pi / (steps_per_turn * dt); // rad/s
  ParticleId a = 0, b = 1, c = 2;                        // ids given to add_with_id below
  bool networked = false;
  Simulation sim;

  // networked: a third sphere C (as B, fixed below A, out of B's way) touches A, so that the
  // pair A-B lies in a contact network and takes the splitting's sweep; otherwise it is an
  // isolated pair and takes the exact pair step (docs/models.md), whose offsets assume the
  // motion that the sweep gave, not one prescribed.
  static Simulation make(bool networked) {
    ParticleStore p;
    p.add_with_id(0, {0.0, 0.0, 0.0}, ra, 1e6);
    p.add_with_id(1, {distance, 0.0, 0.0}, rb, 1e6);
    if (networked)
      p.add_with_id(2, {0.0, 0.0, -distance}, rb, 1e6);
    for (std::size_t k = 0; k < p.size(); ++k)
      p.inv_inertia()[k] = 0.0;
    SimulationParameters sp;
    sp.dt = dt;
    sp.gravity = {};
    sp.particle.normal.k_n = kn;
    sp.particle.tangential.k_t = kt;
    sp.particle.tangential.mu = mu;
    sp.particle.gamma_n = 0.0;
    sp.particle.gamma_t = 0.0;
    sp.skin = 0.05 * rb; // B moves 2.3 um a step: a rebuild every ~10 steps
    return Simulation(std::move(p), sp);
  }
  explicit Orbit(bool in_network = false) : networked(in_network), sim(make(in_network)) {}

  Vec3 radial(double phi) const { return {std::cos(phi), std::sin(phi), 0.0}; }
  Vec3 tangent(double phi) const { return {-std::sin(phi), std::cos(phi), 0.0}; }

  // One step that ends with B at orbit angle phi, spinning at `spin` about z.
  void step_to(double phi, double spin) {
    ParticleStore& p = sim.particles();
    const std::size_t ia = p.index_of(a), ib = p.index_of(b);
    const Vec3 v = tangent(phi) * (omega_orbit * distance);
    p.position()[ia] = {};
    p.velocity()[ia] = {};
    p.position()[ib] = radial(phi) * distance - v * dt;
    p.velocity()[ib] = v;
    p.angular_velocity()[ib] = {0.0, 0.0, spin};
    if (networked) {
      const std::size_t ic = p.index_of(c);
      p.position()[ic] = {0.0, 0.0, -distance};
      p.velocity()[ic] = {};
    }
    sim.step();
  }

  // B's spin for rolling without slip: the contact point lies at b_j = r_b - overlap / 2 from
  // B's centre (docs/study.md §2 geometry), so v_B = omega_B b_j.
  double rolling_spin() const { return omega_orbit * distance / (rb - 0.5 * overlap); }

  const ContactState& history() const {
    static const ContactState none{};
    const auto slot = pair_slot(sim, a, b);
    EXPECT_TRUE(slot.has_value()) << "the orbiting pair left the neighbour list";
    return slot ? sim.pair_history()[*slot] : none;
  }
  /// The contact force and the exact step's offsets of the pair (the rest of its history).
  const ContactSweepState& sweep() const {
    static const ContactSweepState none{};
    const auto slot = pair_slot(sim, a, b);
    return slot ? sim.pair_sweep(*slot) : none;
  }
  // Overlap and unit normal (from B to A: A owns the pair, being larger) of the last force
  // evaluation, which happened at the current positions.
  double current_overlap() const {
    const auto x = sim.particles().position();
    return ra + rb - norm(x[sim.particles().index_of(a)] - x[sim.particles().index_of(b)]);
  }
  Vec3 current_normal() const {
    const auto x = sim.particles().position();
    const Vec3 d = x[sim.particles().index_of(a)] - x[sim.particles().index_of(b)];
    return d / norm(d);
  }
};

TEST(TangentialHistory, SlidingOrbitKeepsTheSpringAtTheCoulombCap) {
  Orbit o(true);
  const int turns = 20, steps = turns * Orbit::steps_per_turn;
  double max_ratio = 0.0, min_ratio_after_start = 1e300, max_normal_part = 0.0, min_alignment = 1.0;
  for (int s = 1; s <= steps; ++s) {
    const double phi = o.omega_orbit * s * Orbit::dt;
    o.step_to(phi, 0.0); // no spin: the contact slides at the orbit speed
    const ContactState& h = o.history();
    ASSERT_TRUE(h.touching());
    const double cap = mu * kn * o.current_overlap(); // mu f_n (N)
    const double ft = kt * norm(h.tangential_spring);
    max_ratio = std::max(max_ratio, ft / cap);
    if (s > 10)
      min_ratio_after_start = std::min(min_ratio_after_start, ft / cap);
    max_normal_part =
        std::max(max_normal_part, std::abs(dot(h.tangential_spring, o.current_normal())) /
                                      norm(h.tangential_spring));
    // A sees B's surface move along +t under it, so A's spring points along -t (it is the
    // displacement of A's contact point relative to B's).
    if (s > 10)
      min_alignment = std::min(min_alignment, -dot(h.tangential_spring, o.tangent(phi)) /
                                                  norm(h.tangential_spring));
  }
  // The cap holds to round-off at every step of 20 turns and ~8000 rebuilds, and the spring
  // sits at the cap (it slides all the time): it neither grows nor decays.
  EXPECT_LE(max_ratio, 1.0 + 1e-12);
  EXPECT_GE(min_ratio_after_start, 1.0 - 1e-12);
  // In the tangent plane (round-off), and turned with the contact: it points along the sliding
  // direction of the moment (a spring left unturned would lag by up to 90 degrees).
  EXPECT_LT(max_normal_part, 1e-12);
  EXPECT_GT(min_alignment, 1.0 - 1e-6);
  EXPECT_GT(o.sim.neighbor_list().builds(), 1000u);
}

TEST(TangentialHistory, RollingOrbitKeepsTheSpringLengthAndTurnsIt) {
  Orbit o;
  // One sliding step loads the spring to |v| dt = 2.35 um, 38 % of the cap mu f_n / k_t =
  // 6.25 um, along -t (the implicit spring sees the next step's growth too, 75 % of the cap,
  // so it does not slide); then B rolls without slip for 20 turns.
  o.step_to(o.omega_orbit * Orbit::dt, 0.0);
  const double len0 = norm(o.history().tangential_spring);
  ASSERT_GT(kt * len0, 0.3 * mu * kn * Orbit::overlap);
  ASSERT_LT(kt * len0, 0.5 * mu * kn * Orbit::overlap);
  const int turns = 20, steps = turns * Orbit::steps_per_turn;
  double max_len_error = 0.0, max_normal_part = 0.0, min_alignment = 1.0, max_force_error = 0.0;
  Rng rng(7);
  for (int s = 2; s <= steps; ++s) {
    const double phi = o.omega_orbit * s * Orbit::dt;
    o.step_to(phi, o.rolling_spin());
    if (s % 1000 == 0) {
      // Reorder the store (the history must follow the pair by id) and force a rebuild.
      std::vector<std::size_t> order{1, 0};
      if (rng.uniform() < 0.5)
        std::swap(order[0], order[1]);
      o.sim.particles().permute(order);
      o.sim.invalidate_lists();
    }
    const ContactState& h = o.history();
    ASSERT_TRUE(h.touching());
    const Vec3 d = h.tangential_spring;
    max_len_error = std::max(max_len_error, std::abs(norm(d) - len0) / len0);
    max_normal_part = std::max(max_normal_part, std::abs(dot(d, o.current_normal())) / norm(d));
    min_alignment = std::min(min_alignment, -dot(d, o.tangent(phi)) / norm(d));
    // The contact force on the owner A has the tangential part -k_t delta_t (no slip, so the
    // dissipative step adds nothing to the spring).
    const Vec3 n = o.current_normal();
    const Vec3 force = o.sweep().contact_force;
    const Vec3 ft = force - n * dot(force, n);
    max_force_error = std::max(max_force_error, norm(ft + d * kt) / (kt * len0));
  }
  // Rolling: the contact point does not slip, so the spring must keep its length (1e-9: the
  // slip left by the prescribed kinematics is ~1e-15 m a step) and turn with the normal,
  // staying along -t, through 20 turns, ~8000 rebuilds and 80 reorderings.
  EXPECT_LT(max_len_error, 1e-9);
  EXPECT_LT(max_normal_part, 1e-12);
  EXPECT_GT(min_alignment, 1.0 - 1e-9);
  EXPECT_LT(max_force_error, 1e-9);
}

// ---- contacts that end -------------------------------------------------------------------

TEST(TangentialHistory, OffCentreCollisionErasesItsHistoryWhenItEnds) {
  // Two free 1 mm spheres, study's law scaled to be well resolved (omega_n dt = 0.01), hit
  // with an impact parameter of 0.6 (R_a + R_b): the contact slides and sticks, and the
  // spring must obey the cap at every step; once the spheres part, while the pair is still in
  // the neighbour list, its history must be empty and marked as not touching.
  const double r = 0.5e-3, rho = 3500.0, dt = 1e-6;
  ParticleStore p;
  const ParticleId a = p.add({0.0, 0.0, 0.0}, r, rho);
  const ParticleId b = p.add({2.1 * r * 0.8, 2.0 * r * 0.6, 0.0}, r * 0.9, rho);
  p.velocity()[0] = {0.5, 0.0, 0.1};
  p.velocity()[1] = {-0.5, 0.0, -0.1};
  p.angular_velocity()[1] = {0.0, 0.0, 300.0};
  SimulationParameters sp;
  sp.dt = dt;
  sp.gravity = {};
  sp.particle.normal.k_n = kn;
  sp.particle.tangential.k_t = kt;
  sp.particle.tangential.mu = mu;
  sp.skin = 0.5 * r;
  Simulation sim(std::move(p), sp);
  bool touched = false, parted = false;
  int contact_steps = 0;
  double max_ratio = 0.0;
  for (int s = 0; s < 20000 && !parted; ++s) {
    sim.step();
    const auto slot = pair_slot(sim, a, b);
    if (!slot)
      continue;
    const ContactState& h = sim.pair_history()[*slot];
    const Vec3 force = sim.pair_sweep(*slot).contact_force;
    const auto x = sim.particles().position();
    const double overlap =
        r + 0.9 * r - norm(x[sim.particles().index_of(a)] - x[sim.particles().index_of(b)]);
    if (overlap > 0.0) {
      touched = true;
      ++contact_steps;
      ASSERT_TRUE(h.touching());
      // Coulomb on the contact force the step applied: |f_t| <= mu f_n (spring + dashpot).
      const Vec3 n = (x[sim.particles().index_of(a)] - x[sim.particles().index_of(b)]) /
                     norm(x[sim.particles().index_of(a)] - x[sim.particles().index_of(b)]);
      const double fn = dot(force, n);
      const double ft = norm(force - n * fn);
      if (fn > 0.0)
        max_ratio = std::max(max_ratio, ft / (mu * fn));
    } else if (touched) {
      parted = true;
      EXPECT_FALSE(h.touching());
      EXPECT_FALSE(h.active());
      EXPECT_EQ(norm(h.tangential_spring), 0.0);
    }
  }
  ASSERT_TRUE(parted) << "the spheres never collided and parted";
  EXPECT_GT(contact_steps, 50); // resolved: the contact lasts ~pi sqrt(m_eff / k_n) = 280 steps
  // 1e-10: the exact pair step sums the capped impulses of the segments of a step (up to 96)
  // and turns its offsets into the current tangent plane.
  EXPECT_LE(max_ratio, 1.0 + 1e-10) << std::setprecision(17) << max_ratio;
  EXPECT_GT(max_ratio, 0.5); // the test did load the spring
  // Still erased many steps later, while the pair lingers in the list or after it has left.
  sim.run(200);
  if (const auto slot = pair_slot(sim, a, b)) {
    EXPECT_FALSE(sim.pair_history()[*slot].active());
  }
}

TEST(TangentialHistory, WallContactThatEndsErasesItsHistory) {
  // A sphere pressed into a floor by 5 % of its radius, sliding along it, is let go: the spring
  // pushes it off while friction loads the tangential spring; once it is clear of the floor the
  // facet slot must hold no history.
  const double r = 0.5e-3, rho = 3500.0, dt = 1e-6;
  ParticleStore p;
  const ParticleId id = p.add({0.0, 0.95 * r, 0.0}, r, rho);
  p.velocity()[0] = {0.2, 0.0, 0.05};
  SimulationParameters sp;
  sp.dt = dt;
  sp.gravity = {};
  sp.wall.normal.k_n = kn;
  sp.wall.tangential.k_t = kt;
  sp.wall.tangential.mu = mu;
  sp.skin = 0.5 * r;
  Simulation sim(std::move(p), sp);
  sim.add_wall(testing::make_wall(testing::floor_mesh(5e-3), "floor"));
  bool loaded = false, clear = false;
  for (int s = 0; s < 5000 && !clear; ++s) {
    sim.step();
    const auto slot = wall_slot(sim, id, 0, 0);
    ASSERT_TRUE(slot.has_value());
    const ContactState& h = sim.wall_history()[*slot];
    const double height = sim.particles().position()[0].y;
    if (height < r) {
      ASSERT_TRUE(h.touching());
      const double ratio = kt * norm(h.tangential_spring) / (mu * kn * (r - height));
      EXPECT_LE(ratio, 1.0 + 1e-12);
      loaded = loaded || ratio > 0.5;
    } else {
      clear = true;
      EXPECT_FALSE(h.active());
      EXPECT_EQ(norm(h.tangential_spring), 0.0);
    }
  }
  EXPECT_TRUE(loaded);
  ASSERT_TRUE(clear);
}

} // namespace
} // namespace granudrum
