// The exact normal motion of one contact pair over (part of) a time step: the linear
// spring-dashpot with the clamp f_n >= 0 of docs/study.md §2 under a constant load, with the
// moments the contact is pressed, clamped and opened located inside the step. The dissipative step
// uses it so that a collision is exact whatever gamma dt / m_eff and omega dt (docs/models.md).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace granudrum {

/// The state transition matrix of the damped oscillator x'' + 2 beta x' + omega_0^2 x = 0 over
/// a time t: (x, u)(t) = Phi (x, u)(0). Written with the two roots (over-damped), their sum and
/// product (near critical damping) or sine and cosine (under-damped), without overflow for any
/// damping.
struct OscillatorPropagator {
  double p11 = 1.0, p12 = 0.0, p21 = 0.0, p22 = 1.0;
  double det = 1.0; ///< det Phi = e^{-2 beta t}

  static OscillatorPropagator over(double beta, double omega0_sq, double t) {
    OscillatorPropagator p;
    const double disc = beta * beta - omega0_sq;
    double c = 0.0, s = 0.0; // e^{-beta t} cosh(q t) and e^{-beta t} sinh(q t)/q (or cos, sin)
    // One exponential where e^{-beta t} is needed anyway (det = its square): the exact pair step
    // computes a propagator at every value of its root search.
    if (disc > 0.0) {
      const double q = std::sqrt(disc);
      const double y = q * t;
      if (y < 1e-4) { // near critical: the series of cosh and sinh(y)/y
        const double eb = std::exp(-beta * t);
        p.det = eb * eb;
        c = eb * (1.0 + 0.5 * y * y);
        s = eb * t * (1.0 + y * y / 6.0);
      } else {
        p.det = std::exp(-2.0 * beta * t);
        const double e1 = std::exp((q - beta) * t); // the slow root
        const double e2 = p.det / e1;               // e^{(-beta - q) t}
        c = 0.5 * (e1 + e2);
        s = (e1 - e2) / (2.0 * q);
      }
    } else {
      const double w = std::sqrt(-disc);
      const double y = w * t;
      const double eb = std::exp(-beta * t);
      p.det = eb * eb;
      c = eb * std::cos(y);
      s = y < 1e-4 ? eb * t * (1.0 - y * y / 6.0) : eb * std::sin(y) / w;
    }
    p.p11 = c + beta * s;
    p.p12 = s;
    p.p21 = -omega0_sq * s;
    p.p22 = c - beta * s;
    return p;
  }
};

/// How the pair's normal motion stands: apart (gap open), pressed (the contact force
/// k x + gamma_c x' is positive: spring and dashpot act) or clamped (overlapping, but the
/// dashpot would pull: the contact exerts nothing, docs/study.md §2).
enum class NormalRegime : std::uint8_t { apart, pressed, clamped };

/// One pair's normal coordinate: the overlap x (m, > 0 in contact) and its rate u = dx/dt
/// (m/s, > 0 approaching). In contact m x'' = m a - k x - (gamma_c + gamma_l) x' while
/// k x + gamma_c x' > 0; otherwise m x'' = m a - gamma_l x' (clamped) or m x'' = m a (apart).
/// gamma_c is the contact dashpot, gamma_l the lubrication (it acts whether the contact
/// pushes or not, and is held at its contact value inside the step).
struct NormalFlow {
  double m = 1.0;       ///< m_eff (kg)
  double k = 0.0;       ///< k_n (N/m)
  double gamma_c = 0.0; ///< contact dashpot gamma_n (N s/m)
  double gamma_l = 0.0; ///< lubrication coefficient (N s/m)
  double a = 0.0;       ///< load along x: the relative acceleration of everything else (m/s^2)

  struct Outcome {
    double x = 0.0, u = 0.0;
    double contact_time = 0.0; ///< time spent pressed (s)
    /// The contact force's impulse over the interval (N s): the integral of k x + gamma_c u
    /// while pressed, from the momentum balance m du = (m a - f) dt - gamma_l dx.
    double contact_impulse = 0.0;
    bool event = false; ///< the regime changed inside the interval
    NormalRegime regime = NormalRegime::apart;
  };

  /// One stretch of an interval in one regime: its duration (s), the regime and the state at its
  /// start and end. advance() records them for a caller that follows something else along the
  /// normal motion (the tangential contact of the exact pair step).
  struct Piece {
    double duration = 0.0;
    NormalRegime regime = NormalRegime::apart;
    double x0 = 0.0, u0 = 0.0, x1 = 0.0, u1 = 0.0;
  };
  static constexpr int max_pieces = 5;
  struct Pieces {
    Piece piece[max_pieces];
    int count = 0;
  };

  NormalRegime regime_of(double x, double u) const {
    if (x <= 0.0)
      return NormalRegime::apart;
    return k * x + gamma_c * u > 0.0 ? NormalRegime::pressed : NormalRegime::clamped;
  }

  /// The exact motion from (x0, u0) over h (s), given the propagator of the pressed regime over
  /// h (the caller may have it already). A regime change is found by safeguarded Newton on
  /// the regime's exit function, one change in each direction at most per segment.
  Outcome advance(double x0, double u0, double h, const OscillatorPropagator& over_h,
                  Pieces* pieces = nullptr) const {
    Outcome out;
    const auto record = [pieces](double duration, NormalRegime r, double xa, double ua, double xb,
                                 double ub) {
      if (pieces != nullptr && duration > 0.0 && pieces->count < max_pieces)
        pieces->piece[pieces->count++] = {duration, r, xa, ua, xb, ub};
    };
    double x = x0, u = u0, t = 0.0;
    NormalRegime regime = regime_of(x, u);
    for (int segment = 0; segment < 4 && t < h; ++segment) {
      const double rest = h - t;
      double tx = 0.0, tu = 0.0;
      state_after(regime, x, u, rest, segment == 0 ? &over_h : nullptr, tx, tu);
      const double exit_end = exit_value(regime, x, tx, tu);
      double used = rest;
      if (!(exit_end > 0.0)) { // the regime ends inside: locate the moment
        used = exit_time(regime, x, u, rest, exit_end);
        state_after(regime, x, u, used, nullptr, tx, tu);
      }
      if (regime == NormalRegime::pressed) {
        out.contact_time += used;
        out.contact_impulse += pressed_impulse(x, u, tx, tu, used);
      }
      record(used, regime, x, u, tx, tu);
      x = tx;
      u = tu;
      t += used;
      if (used == rest && exit_end > 0.0)
        break;
      out.event = true;
      regime = next_regime(regime, x, u);
    }
    if (t < h) { // more changes than a step can hold (chattering at a regime's edge): finish in
                 // the current regime
      double tx = 0.0, tu = 0.0;
      state_after(regime, x, u, h - t, nullptr, tx, tu);
      if (regime == NormalRegime::pressed) {
        out.contact_time += h - t;
        out.contact_impulse += pressed_impulse(x, u, tx, tu, h - t);
      }
      record(h - t, regime, x, u, tx, tu);
      x = tx;
      u = tu;
    }
    out.x = x;
    out.u = u;
    out.regime = regime_of(x, u);
    return out;
  }

  /// The contact force's impulse over s (s) spent pressed from (x, u) to (xs, us).
  double pressed_impulse(double x, double u, double xs, double us, double s) const {
    return std::max(0.0, m * (a * s - (us - u)) - gamma_l * (xs - x));
  }

  /// The state after s (s) from (x, u) in `regime`, without looking for its end.
  void state_in(NormalRegime regime, double x, double u, double s, double& xs, double& us) const {
    state_after(regime, x, u, s, nullptr, xs, us);
  }

private:
  // Free motion under the load and the lubrication: x(s) = x + u phi1(s) + a phi2(s), with
  // phi1 = (1 - e^{-lambda s})/lambda, phi2 = (s - phi1)/lambda, lambda = gamma/m.
  static void free_motion(double lambda, double a, double x, double u, double s, double& xs,
                          double& us) {
    const double y = lambda * s;
    double phi1 = s, phi2 = 0.5 * s * s, decay = 1.0;
    if (y > 1e-5) {
      decay = std::exp(-y);
      phi1 = -std::expm1(-y) / lambda;
      phi2 = (s - phi1) / lambda;
    } else if (y > 0.0) {
      phi1 = s * (1.0 - 0.5 * y);
      phi2 = s * s * (0.5 - y / 6.0);
      decay = 1.0 - y;
    }
    xs = x + u * phi1 + a * phi2;
    us = u * decay + a * phi1;
  }

  void state_after(NormalRegime regime, double x, double u, double s,
                   const OscillatorPropagator* known, double& xs, double& us) const {
    if (regime == NormalRegime::pressed) {
      const double gamma = gamma_c + gamma_l;
      const OscillatorPropagator p =
          known ? *known : OscillatorPropagator::over(0.5 * gamma / m, k / m, s);
      const double rest = m * a / k; // where the load and the spring balance
      const double xi = x - rest;
      xs = rest + p.p11 * xi + p.p12 * u;
      us = p.p21 * xi + p.p22 * u;
      return;
    }
    const double lambda = regime == NormalRegime::clamped ? gamma_l / m : 0.0;
    free_motion(lambda, a, x, u, s, xs, us);
  }

  // > 0 while the regime holds.
  double exit_value(NormalRegime regime, double x_start, double xs, double us) const {
    switch (regime) {
    case NormalRegime::pressed:
      return k * xs + gamma_c * us; // the contact force
    case NormalRegime::clamped: {
      // Still overlapping (relative to where it started, for a scale-free test) and the
      // dashpot still pulling (with a margin of 1e-9 of the force scale, so that a clamp that
      // has just begun, at zero force, does not end at once).
      const double open = xs / x_start;
      const double pull = -(k * xs + gamma_c * us) / (k * x_start) + 1e-9;
      return std::min(open, pull);
    }
    case NormalRegime::apart:
      return -xs; // the gap still open
    }
    return 1.0;
  }

  NormalRegime next_regime(NormalRegime regime, double x, double u) const {
    if (regime == NormalRegime::apart)
      return NormalRegime::pressed; // touched: the approach makes the force positive
    if (regime == NormalRegime::pressed)
      return x > 0.0 ? NormalRegime::clamped : NormalRegime::apart;
    return x > 0.0 ? (k * x + gamma_c * u > 0.0 ? NormalRegime::pressed : NormalRegime::clamped)
                   : NormalRegime::apart;
  }

  // The rate of change of exit_value along the motion, at the state (xs, us) of `regime`.
  double exit_rate(NormalRegime regime, double x_start, double xs, double us) const {
    switch (regime) {
    case NormalRegime::pressed: {
      const double accel = a - (k * xs + (gamma_c + gamma_l) * us) / m;
      return k * us + gamma_c * accel;
    }
    case NormalRegime::clamped: {
      const double open = xs / x_start;
      const double pull = -(k * xs + gamma_c * us) / (k * x_start) + 1e-9;
      if (open <= pull)
        return us / x_start;
      const double accel = a - gamma_l * us / m;
      return -(k * us + gamma_c * accel) / (k * x_start);
    }
    case NormalRegime::apart:
      return -us;
    }
    return 0.0;
  }

  // The first moment in (0, rest] where the regime's exit value reaches zero, bracketed by the
  // start (value > 0) and `rest` (value <= 0): Newton's method on the exit value with its exact
  // rate (exit_rate), safeguarded by bisection whenever a step leaves the bracket. Each value
  // costs a propagator (exponentials and a sine), and Newton needs about a third of the values
  // regula falsi did. Once a step falls below the tolerance it is lengthened by half the tolerance,
  // so that the next value lands past the root and closes the bracket.
  double exit_time(NormalRegime regime, double x, double u, double rest, double value_end) const {
    const auto value = [&](double s, double& rate) {
      double xs = 0.0, us = 0.0;
      state_after(regime, x, u, s, nullptr, xs, us);
      rate = exit_rate(regime, x, xs, us);
      return exit_value(regime, x, xs, us);
    };
    double lo = 0.0, hi = rest;
    double rate = 0.0;
    const double f_lo = value(std::max(1e-300, 1e-12 * rest), rate);
    if (!(f_lo > 0.0))
      return 0.0; // it ends at once
    const double tolerance = 1e-13 * rest;
    double s = (lo * value_end - hi * f_lo) / (value_end - f_lo); // the secant's first guess
    for (int iteration = 0; iteration < 60 && hi - lo > tolerance; ++iteration) {
      if (!(s > lo && s < hi))
        s = 0.5 * (lo + hi);
      const double f = value(s, rate);
      if (f > 0.0)
        lo = s;
      else
        hi = s;
      double step = -f / rate;
      if (std::abs(step) < 0.5 * tolerance) // converged: step past the root to close the bracket
        step += f > 0.0 ? 0.5 * tolerance : -0.5 * tolerance;
      s += step; // a step that leaves the bracket (or is not finite) bisects above
    }
    return hi; // the regime has ended there
  }
};

} // namespace granudrum
