// The study's binary impacts through the real engine (granudrum::Simulation) for the collision
// accuracy tests: two free spheres or a sphere and a flat facet wall, head-on or oblique, the
// first contact placed at a chosen phase of a step; and the references each case is held to.
#pragma once

#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "granudrum/sim/simulation.hpp"
#include "support/analytic.hpp"
#include "support/dem_scenes.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace granudrum::testing {

// The study's contact law (docs/study.md §2) and impact.
inline constexpr double study_density = 3500.0; // kg/m^3
inline constexpr double study_k_n = 100.0;      // N/m
inline constexpr double study_k_t = 80.0;       // N/m
inline constexpr double study_mu = 0.5;
inline constexpr double study_dt = 1e-7;        // s
inline constexpr double impact_speed = 0.01;    // m/s, |relative velocity| at first contact
inline constexpr double oblique_angle = pi / 4; // between the approach velocity and the normal

/// One contact of the study: two classes of sphere, or a class and a flat wall, and a dashpot.
struct StudyContact {
  double d_i = 0.0;   ///< diameter of sphere i (m)
  double d_j = 0.0;   ///< diameter of sphere j (m); 0 for a flat wall
  double gamma = 0.0; ///< gamma_n = gamma_t (N s/m)
  bool wall() const { return d_j == 0.0; }
  ContactMasses masses() const {
    return sphere_contact_masses(0.5 * d_i, 0.5 * d_j, study_density);
  }
};

/// Every pair of the study's classes (10, 30, 50 um) and each class against a wall, at both
/// dashpots of the study.
inline std::vector<StudyContact> study_contacts() {
  std::vector<StudyContact> out;
  const double d[] = {10e-6, 30e-6, 50e-6};
  for (double gamma : {5e-5, 5e-6}) {
    for (int i = 0; i < 3; ++i) {
      for (int j = i; j < 3; ++j)
        out.push_back({d[i], d[j], gamma});
    }
    for (int i = 0; i < 3; ++i)
      out.push_back({d[i], 0.0, gamma});
  }
  return out;
}

/// A GoogleTest name for the case: Pair10x30um_Gamma5em5, Wall50um_Gamma5em6.
inline std::string contact_name(const StudyContact& c) {
  const auto um = [](double d) { return std::to_string(static_cast<int>(std::lround(d * 1e6))); };
  const std::string gamma = c.gamma > 1e-5 ? "Gamma5em5" : "Gamma5em6";
  return (c.wall() ? "Wall" + um(c.d_i) : "Pair" + um(c.d_i) + "x" + um(c.d_j)) + "um_" + gamma;
}

/// The closed form of the head-on impact (Schwager & Poschel 2007).
inline CollisionReference head_on_reference(const StudyContact& c) {
  return linear_dashpot_collision(c.masses().normal, study_k_n, c.gamma, impact_speed);
}

/// The contact's ODE, for the impact at `angle` (rad) from the normal, no spin before.
inline ObliqueContact oblique_contact(const StudyContact& c, double angle, double mu = study_mu) {
  return {c.masses(),
          study_k_n,
          c.gamma,
          study_k_t,
          c.gamma,
          mu,
          impact_speed * std::cos(angle),
          impact_speed * std::sin(angle)};
}

/// What one engine impact gave.
struct ImpactMeasure {
  bool separated = false;            ///< the contact began and ended within the step budget
  double normal_restitution = 0.0;   ///< separation rate after / approach rate before
  double tangential_restitution = 0; ///< -w_t after / w_t before (contact point, spin included)
  double overlap_duration = 0.0;     ///< zero overlap in to zero overlap out, interpolated (s)
};

/// The impact at `angle` (rad) from the normal with time step dt (s), its first contact at
/// `phase` (in [0, 1)) of its step: the pair starts at the gap it closes in (2 + phase) dt, in
/// free flight (no gravity), which velocity-Verlet integrates exactly.
inline ImpactMeasure engine_impact(const StudyContact& c, double angle, double dt, double phase) {
  const double r_i = 0.5 * c.d_i, r_j = 0.5 * c.d_j;
  const double v_n = impact_speed * std::cos(angle), v_t = impact_speed * std::sin(angle);
  const double t0 = (2.0 + phase) * dt;
  SimulationParameters sp;
  sp.dt = dt;
  sp.gravity = {};
  for (ContactLaw* law : {&sp.particle, &sp.wall}) {
    law->normal.k_n = study_k_n;
    law->tangential.k_t = study_k_t;
    law->tangential.mu = study_mu;
    law->gamma_n = c.gamma;
    law->gamma_t = c.gamma;
  }
  sp.skin = 0.2 * c.d_i;
  ParticleStore p;
  // Normal along x for a pair (i on the +x side), along y for the wall (the plane y = 0);
  // tangent along y for a pair, along x for the wall. At t0 the pair just touches.
  if (c.wall()) {
    p.add({-v_t * t0, r_i + v_n * t0, 0.0}, r_i, study_density);
    p.velocity()[0] = {v_t, -v_n, 0.0};
  } else {
    const Vec3 rel{r_i + r_j + v_n * t0, -v_t * t0, 0.0}; // x_i - x_j at t = 0
    const Vec3 vel{-v_n, v_t, 0.0};                       // v_i - v_j
    const double m_i = sphere_mass(r_i, study_density), m_j = sphere_mass(r_j, study_density);
    const double f_i = m_j / (m_i + m_j), f_j = m_i / (m_i + m_j); // centre-of-mass frame
    p.add(rel * f_i, r_i, study_density);
    p.add(rel * (-f_j), r_j, study_density);
    p.velocity()[0] = vel * f_i;
    p.velocity()[1] = vel * (-f_j);
  }
  const ParticleId id_i = p.id()[0], id_j = c.wall() ? id_i : p.id()[1];
  Simulation sim(std::move(p), sp);
  if (c.wall())
    sim.add_wall(make_wall(floor_mesh(50.0 * r_i), "plane"));
  // The store may re-sort its particles: i and j are found by id.
  std::size_t i = 0, j = 0;
  const auto overlap = [&] {
    i = sim.particles().index_of(id_i);
    j = sim.particles().index_of(id_j);
    const auto x = sim.particles().position();
    return c.wall() ? r_i - x[i].y : r_i + r_j - norm(x[i] - x[j]);
  };
  // Ample: the closed-form contact lasts ~1e-7 to 1e-5 s; a contact 20 times longer is a failure.
  const double budget = t0 + 20.0 * head_on_reference(c).overlap_duration;
  const auto max_steps = static_cast<std::uint64_t>(budget / dt) + 100;
  ImpactMeasure out;
  double prev = overlap(), t_in = -1.0;
  for (std::uint64_t s = 0; s < max_steps; ++s) {
    sim.step();
    const double now = overlap();
    const double t_prev = sim.time() - dt;
    if (t_in < 0.0 && now > 0.0) {
      t_in = t_prev + dt * (-prev) / (now - prev);
    } else if (t_in >= 0.0 && now <= 0.0) {
      // The step that opened the gap kicked with the last contact force and found none at its
      // end: the velocities are those of the free flight after the contact.
      const double t_out = t_prev + dt * prev / (prev - now);
      const auto x = sim.particles().position();
      const auto v = sim.particles().velocity();
      const auto w = sim.particles().angular_velocity();
      Vec3 n, t, point;
      if (c.wall()) {
        n = {0.0, 1.0, 0.0};
        t = {1.0, 0.0, 0.0};
        point = v[i] + cross(w[i], n * (-r_i));
        out.normal_restitution = dot(v[i], n) / v_n;
      } else {
        n = (x[i] - x[j]) / norm(x[i] - x[j]);
        t = {0.0, 1.0, 0.0};
        point = v[i] + cross(w[i], n * (-r_i)) - v[j] - cross(w[j], n * r_j);
        out.normal_restitution = dot(v[i] - v[j], n) / v_n;
      }
      out.tangential_restitution = v_t > 0.0 ? -dot(point - n * dot(point, n), t) / v_t : 0.0;
      out.overlap_duration = t_out - t_in;
      out.separated = true;
      return out;
    }
    prev = now;
  }
  return out;
}

/// Mean, smallest and largest of a set of measures.
struct Spread {
  double mean = 0.0;
  double min = std::numeric_limits<double>::infinity();
  double max = -std::numeric_limits<double>::infinity();
  /// Largest |value - reference| of the set.
  double worst_from(double reference) const {
    return std::max(std::abs(min - reference), std::abs(max - reference));
  }
};

inline Spread spread(const std::vector<double>& values) {
  Spread s;
  for (double v : values) {
    s.mean += v;
    s.min = std::min(s.min, v);
    s.max = std::max(s.max, v);
  }
  s.mean /= static_cast<double>(values.size());
  return s;
}

/// The tolerance on a restitution of reference `reference`: `relative` of it, or `absolute` where
/// |reference| < 0.1 (issue #15): a near-zero e (0.03 for the over-damped 10 um pair) is a
/// nearly dead contact, where a relative bound would shrink to nothing while the dynamics it
/// stands for (the bounce left) are already right to a few 1e-3 of the impact speed.
inline double restitution_tolerance(double reference, double relative, double absolute) {
  return std::abs(reference) < 0.1 ? absolute : relative * std::abs(reference);
}

/// A case's name for GoogleTest's parameterised tests.
inline std::string case_name(const ::testing::TestParamInfo<StudyContact>& p) {
  return contact_name(p.param);
}

/// A number for RecordProperty, six significant digits.
inline std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

/// The moment of first contact moved uniformly through one step, (k + 0.5) / phases: a scheme's
/// error depends on where in its step a contact begins, and the study's contacts begin anywhere.
inline double contact_phase(int k, int phases) {
  return (k + 0.5) / phases;
}

} // namespace granudrum::testing
