// References for the validation and accuracy tests: the closed-form linear spring-dashpot
// collision with the force clamped non-negative (Schwager & Poschel, Granular Matter 9 (2007)
// 465), and the oblique frictional contact as its exact ODE integrated with a tiny step.
#pragma once

#include "granudrum/core/constants.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

namespace granudrum::testing {

/// Bisection root of f on [a, b] (f(a) and f(b) of opposite signs).
inline double bisect(const std::function<double(double)>& f, double a, double b) {
  double fa = f(a);
  for (int k = 0; k < 200; ++k) {
    const double m = 0.5 * (a + b);
    const double fm = f(m);
    if ((fm > 0) == (fa > 0)) {
      a = m;
      fa = fm;
    } else {
      b = m;
    }
  }
  return 0.5 * (a + b);
}

struct CollisionReference {
  double restitution;      ///< e = |u(t*)| / v0
  double force_zero_time;  ///< t*: the contact force k x + gamma x' reaches zero (s)
  double overlap_duration; ///< time until the overlap closes after free separation (s)
};

/// Head-on collision of a pair of effective mass m (kg) with spring k (N/m) and dashpot gamma
/// (N s/m), approaching at v0: m x'' = -k x - gamma x' with x(0) = 0, x'(0) = v0, while the
/// force k x + gamma x' is positive; afterwards the pair separates freely.
inline CollisionReference linear_dashpot_collision(double m, double k, double gamma, double v0) {
  const double w0 = std::sqrt(k / m);
  const double beta = gamma / (2.0 * m);
  std::function<double(double)> x, xd;
  if (beta < w0) { // under-damped
    const double w = std::sqrt(w0 * w0 - beta * beta);
    x = [=](double t) { return v0 / w * std::exp(-beta * t) * std::sin(w * t); };
    xd = [=](double t) {
      return v0 / w * std::exp(-beta * t) * (w * std::cos(w * t) - beta * std::sin(w * t));
    };
  } else { // over-damped
    const double q = std::sqrt(beta * beta - w0 * w0);
    const double s1 = -beta + q, s2 = -beta - q;
    x = [=](double t) { return v0 / (s1 - s2) * (std::exp(s1 * t) - std::exp(s2 * t)); };
    xd = [=](double t) { return v0 / (s1 - s2) * (s1 * std::exp(s1 * t) - s2 * std::exp(s2 * t)); };
  }
  const auto force = [&](double t) { return k * x(t) + gamma * xd(t); };
  // The force starts at gamma v0 > 0 and changes sign once before the overlap could close.
  double hi = 1.0 / w0;
  while (force(hi) > 0.0)
    hi *= 1.5;
  const double ts = bisect(force, 1e-30, hi);
  const double u = -xd(ts);
  return {u / v0, ts, ts + x(ts) / u};
}

/// The two masses of a contact: m_eff = 1/(1/m_i + 1/m_j) of the normal motion and
/// m_t = 1/(1/m_i + 1/m_j + R_i^2/I_i + R_j^2/I_j) of the contact point's tangential motion
/// (spin included; I = 2/5 m R^2 for a solid sphere). A wall is the partner of infinite mass.
struct ContactMasses {
  double normal;     ///< m_eff (kg)
  double tangential; ///< m_t (kg)
};

/// The masses of the contact of spheres of radii r_i and r_j (m) of one density (kg/m^3); r_j = 0
/// stands for a wall.
inline ContactMasses sphere_contact_masses(double r_i, double r_j, double density) {
  const auto inv_mass = [density](double r) {
    return 1.0 / (density * 4.0 / 3.0 * pi * r * r * r);
  };
  // R^2 / I = R^2 / (2/5 m R^2) = 5/2 / m.
  const double inv_m = inv_mass(r_i) + (r_j > 0.0 ? inv_mass(r_j) : 0.0);
  const double inv_rot = 2.5 * inv_mass(r_i) + (r_j > 0.0 ? 2.5 * inv_mass(r_j) : 0.0);
  return {1.0 / inv_m, 1.0 / (inv_m + inv_rot)};
}

/// An oblique contact in the frame of its normal n and tangent t at first contact.
struct ObliqueContact {
  ContactMasses mass;
  double k_n = 0.0, gamma_n = 0.0; ///< normal spring (N/m) and dashpot (N s/m)
  double k_t = 0.0, gamma_t = 0.0; ///< tangential spring (N/m) and dashpot (N s/m)
  double mu = 0.0;                 ///< Coulomb coefficient
  double v_n = 0.0;                ///< approach speed at first contact (m/s, > 0)
  double w_t = 0.0;                ///< contact point's tangential speed at first contact (m/s)
};

struct ObliqueReference {
  double normal_restitution;     ///< e_n = -u_out / v_n, u the approach rate
  double tangential_restitution; ///< e_t = -w_out / w_t, w the contact point's tangential speed
  double overlap_duration;       ///< from zero overlap in to zero overlap out (s)
};

/// The exact ODE of the contact, integrated by RK4 with step h (s) from zero overlap until the
/// overlap closes again (the crossing interpolated linearly within the last step). Overlap x,
/// approach rate u = x', tangential spring delta and contact-point velocity w along t:
///   m_eff u' = -f_n,  f_n = max(0, k_n x + gamma_n u)          (the clamp: never pulls)
///   m_t w' = f_t,     f_t = -k_t delta - gamma_t w capped to |f_t| <= mu f_n,   delta' = w
/// and where the cap holds (sliding) the spring is rescaled to carry the capped force,
/// delta = -f_t / k_t (Cundall & Strack, Geotechnique 29 (1979) 47; the cap on spring and
/// dashpot together, as in the engine), after each step. That rescaling is a jump of the spring
/// by the dashpot's share, so the scheme is first order in h there; the tests halve h to show
/// that its error stays far below the tolerances built on it. The normal does not turn: over a
/// contact the pair turns it by ~v_t t_c / (R_i + R_j) < 1e-3 rad here.
inline ObliqueReference integrate_oblique_contact(const ObliqueContact& c, double h) {
  struct State {
    double x, u, delta, w;
  };
  const auto normal_force = [&c](const State& s) {
    return std::max(0.0, c.k_n * s.x + c.gamma_n * s.u);
  };
  const auto tangential_force = [&c](const State& s, double fn) {
    return std::clamp(-c.k_t * s.delta - c.gamma_t * s.w, -c.mu * fn, c.mu * fn);
  };
  const auto rate = [&](const State& s) {
    const double fn = normal_force(s);
    return State{s.u, -fn / c.mass.normal, s.w, tangential_force(s, fn) / c.mass.tangential};
  };
  const auto axpy = [](const State& s, double a, const State& d) {
    return State{s.x + a * d.x, s.u + a * d.u, s.delta + a * d.delta, s.w + a * d.w};
  };
  State s{0.0, c.v_n, 0.0, c.w_t};
  double t = 0.0;
  const auto max_steps = static_cast<long>(1e9);
  for (long n = 0; n < max_steps; ++n) {
    const State k1 = rate(s);
    const State k2 = rate(axpy(s, 0.5 * h, k1));
    const State k3 = rate(axpy(s, 0.5 * h, k2));
    const State k4 = rate(axpy(s, h, k3));
    State next = s;
    next.x += h / 6.0 * (k1.x + 2.0 * k2.x + 2.0 * k3.x + k4.x);
    next.u += h / 6.0 * (k1.u + 2.0 * k2.u + 2.0 * k3.u + k4.u);
    next.delta += h / 6.0 * (k1.delta + 2.0 * k2.delta + 2.0 * k3.delta + k4.delta);
    next.w += h / 6.0 * (k1.w + 2.0 * k2.w + 2.0 * k3.w + k4.w);
    // Sliding: the spring is rescaled onto the cap.
    const double fn = normal_force(next);
    if (std::abs(-c.k_t * next.delta - c.gamma_t * next.w) > c.mu * fn)
      next.delta = -tangential_force(next, fn) / c.k_t;
    if (next.x <= 0.0 && n > 0) {
      // Free flight after the crossing: u and w are those of the end of the contact.
      const double tau = h * s.x / (s.x - next.x);
      return {-next.u / c.v_n, c.w_t != 0.0 ? -next.w / c.w_t : 0.0, t + tau};
    }
    s = next;
    t += h;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  return {nan, nan, nan};
}

} // namespace granudrum::testing
