// Closed-form references for the validation tests: the linear spring-dashpot collision with
// the force clamped non-negative (Schwager & Poschel, Granular Matter 9 (2007) 465).
#pragma once

#include <cmath>
#include <functional>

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

} // namespace granudrum::testing
