// Kinetic model of granule growth (docs/study.md §7) and its fit: variable-projection scan for a
// start, then projected Levenberg-Marquardt on the analytic Jacobian, reweighted once per series.
#include "granudrum/analysis/kinetic_fit.hpp"

#include "granudrum/core/error.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

namespace granudrum {

namespace {

// The model is written in x = k+ N_r / N_w with E(x) = 1 - e^-x and phi(x) = E(x) / x:
//   N_g+ = (N_w - N_g0) E(x) + k- N_r (1 - phi(x)),  N_g- = k- N_r,  N_g = N_g0 + N_g+ - N_g-.
// This is algebraically the study's form (N_w k-/k+ E = k- N_r phi) but has no 1/k+, so it and its
// derivatives stay finite and accurate as k+ -> 0, where the fit must be able to go.

double growth(double x) {
  return -std::expm1(-x);
}

double phi(double x) {
  if (std::abs(x) < 1e-3) {
    return 1.0 - x / 2.0 + x * x / 6.0 - x * x * x / 24.0;
  }
  return growth(x) / x;
}

double one_minus_phi(double x) {
  // 1 - phi ~ x/2 cancels catastrophically for small x; the series keeps full precision.
  if (std::abs(x) < 1e-3) {
    return x * (1.0 / 2.0 - x * (1.0 / 6.0 - x * (1.0 / 24.0 - x * (1.0 / 120.0 - x / 720.0))));
  }
  return 1.0 - phi(x);
}

double phi_prime(double x) {
  if (std::abs(x) < 1e-2) {
    return -1.0 / 2.0 + x * (1.0 / 3.0 - x * (1.0 / 8.0 - x * (1.0 / 30.0 - x / 144.0)));
  }
  return (std::exp(-x) - phi(x)) / x;
}

// Six significant digits whatever the magnitude (std::to_string prints 6e-10 as 0.000000).
std::string number(double value) {
  std::array<char, 32> buffer{};
  std::snprintf(buffer.data(), buffer.size(), "%.6g", value);
  return buffer.data();
}

constexpr std::size_t n_series = 3; // 0: N_g, 1: N_g+, 2: N_g-
using Series = std::array<double, n_series>;

struct ModelPoint {
  Series value{};
  Series d_kp{}; // derivative with respect to k+
  Series d_km{}; // derivative with respect to k-
};

ModelPoint model_point(double r, double kp, double km, double nw, double ng0) {
  const double x = kp * r / nw;
  const double e = growth(x);
  const double ph = phi(x);
  const double omp = one_minus_phi(x);
  ModelPoint m;
  m.value[1] = (nw - ng0) * e + km * r * omp;
  m.value[2] = km * r;
  m.value[0] = ng0 + m.value[1] - m.value[2];
  const double dplus_dkp = (r / nw) * ((nw - ng0) * std::exp(-x) - km * r * phi_prime(x));
  m.d_kp = {dplus_dkp, dplus_dkp, 0.0};
  m.d_km = {-r * ph, r * omp, r};
  return m;
}

Series observed(const KineticData& d, std::size_t i) {
  return {d.granule_size[i], d.accreted[i], d.eroded[i]};
}

// Normal equations of the weighted problem at (k+, k-), in (k+, k-) coordinates.
struct Normal {
  double a00 = 0.0, a01 = 0.0, a11 = 0.0; // J^T W J
  double g0 = 0.0, g1 = 0.0;              // J^T W (y - f)
  double cost = 0.0;                      // sum of W (y - f)^2
  Series rss{};                           // unweighted residual sum of squares per series
};

Normal normal_equations(const KineticData& d, const Series& w, double kp, double km) {
  Normal n;
  for (std::size_t i = 0; i < d.rotations.size(); ++i) {
    const ModelPoint m = model_point(d.rotations[i], kp, km, d.n_wet, d.n_granule0);
    const Series y = observed(d, i);
    for (std::size_t s = 0; s < n_series; ++s) {
      const double res = y[s] - m.value[s];
      n.rss[s] += res * res;
      n.cost += w[s] * res * res;
      n.a00 += w[s] * m.d_kp[s] * m.d_kp[s];
      n.a01 += w[s] * m.d_kp[s] * m.d_km[s];
      n.a11 += w[s] * m.d_km[s] * m.d_km[s];
      n.g0 += w[s] * m.d_kp[s] * res;
      n.g1 += w[s] * m.d_km[s] * res;
    }
  }
  return n;
}

// For fixed k+ the model is linear in k-: f = a + k- b. The best k- >= 0 in closed form makes a
// 1-D scan over k+ a global search of the 2-D problem (variable projection).
double profile_k_minus(const KineticData& d, const Series& w, double kp) {
  double num = 0.0, den = 0.0;
  for (std::size_t i = 0; i < d.rotations.size(); ++i) {
    const ModelPoint base = model_point(d.rotations[i], kp, 0.0, d.n_wet, d.n_granule0);
    const Series y = observed(d, i);
    for (std::size_t s = 0; s < n_series; ++s) {
      num += w[s] * base.d_km[s] * (y[s] - base.value[s]);
      den += w[s] * base.d_km[s] * base.d_km[s];
    }
  }
  return den > 0.0 ? std::max(0.0, num / den) : 0.0;
}

struct Bounds {
  double u_lo, u_hi; // bounds on u = ln k+
};

struct LmResult {
  double kp = 0.0, km = 0.0;
  bool converged = false;
};

// Levenberg-Marquardt in (u = ln k+, k-): the log keeps k+ > 0 and makes steps relative, which
// matters because k+ spans decades between runs. k- >= 0 and the bounds on u are enforced by
// projection, with a bound dropped from the step when the gradient pushes against it.
LmResult levenberg_marquardt(const KineticData& d, const Series& w, double kp, double km,
                             const Bounds& b) {
  constexpr int max_iterations = 500;
  double u = std::clamp(std::log(kp), b.u_lo, b.u_hi);
  km = std::max(0.0, km);
  Normal n = normal_equations(d, w, std::exp(u), km);
  double lambda = 1e-3;
  for (int it = 0; it < max_iterations; ++it) {
    const double k = std::exp(u);
    const double a00 = n.a00 * k * k, a01 = n.a01 * k, a11 = n.a11;
    const double g0 = n.g0 * k, g1 = n.g1;
    const bool km_pinned = km <= 0.0 && g1 <= 0.0;
    const bool u_pinned = (u <= b.u_lo && g0 <= 0.0) || (u >= b.u_hi && g0 >= 0.0);
    if (km_pinned && u_pinned) {
      return {k, km, true};
    }
    const double floor = 1e-12 * (a00 + a11) + std::numeric_limits<double>::min();
    const double d00 = a00 + lambda * std::max(a00, floor);
    const double d11 = a11 + lambda * std::max(a11, floor);
    double du = 0.0, dkm = 0.0;
    if (km_pinned) {
      du = g0 / d00;
    } else if (u_pinned) {
      dkm = g1 / d11;
    } else {
      const double det = d00 * d11 - a01 * a01;
      du = (d11 * g0 - a01 * g1) / det;
      dkm = (d00 * g1 - a01 * g0) / det;
    }
    const double u_new = std::clamp(u + du, b.u_lo, b.u_hi);
    const double km_new = std::max(0.0, km + dkm);
    const Normal trial = normal_equations(d, w, std::exp(u_new), km_new);
    if (std::isfinite(trial.cost) && trial.cost < n.cost) {
      const bool small = std::abs(u_new - u) <= 1e-12 &&
                         std::abs(km_new - km) <= 1e-12 * (km_new + std::exp(u_new));
      u = u_new;
      km = km_new;
      n = trial;
      lambda = std::max(lambda / 3.0, 1e-12);
      if (small) {
        return {std::exp(u), km, true};
      }
    } else {
      lambda *= 4.0;
      // No descent even along a gradient-sized step: a minimum to round-off.
      if (lambda > 1e12) {
        return {std::exp(u), km, true};
      }
    }
  }
  return {std::exp(u), km, false};
}

// Weights: each series is measured in its own unit, its range over the data, so that N_g-
// (often a few tens of particles against hundreds for N_g and N_g+) still counts. The fallback
// for a constant series is its magnitude, then the largest range of the others, then 1.
Series series_scales(const KineticData& d) {
  const std::array<const std::vector<double>*, n_series> v{&d.granule_size, &d.accreted, &d.eroded};
  Series scale{};
  Series magnitude{};
  for (std::size_t s = 0; s < n_series; ++s) {
    const auto [lo, hi] = std::minmax_element(v[s]->begin(), v[s]->end());
    scale[s] = *hi - *lo;
    magnitude[s] = std::max(std::abs(*hi), std::abs(*lo));
  }
  const double largest = *std::max_element(scale.begin(), scale.end());
  for (std::size_t s = 0; s < n_series; ++s) {
    if (scale[s] <= 0.0) {
      scale[s] = magnitude[s] > 0.0 ? magnitude[s] : (largest > 0.0 ? largest : 1.0);
    }
  }
  return scale;
}

double r_squared(const KineticData& d, std::size_t s, double kp, double km, double scale) {
  const std::array<const std::vector<double>*, n_series> v{&d.granule_size, &d.accreted, &d.eroded};
  const std::vector<double>& y = *v[s];
  double mean = 0.0;
  for (double value : y) {
    mean += value;
  }
  mean /= static_cast<double>(y.size());
  double ss_res = 0.0, ss_tot = 0.0;
  for (std::size_t i = 0; i < y.size(); ++i) {
    const double f = model_point(d.rotations[i], kp, km, d.n_wet, d.n_granule0).value[s];
    ss_res += (y[i] - f) * (y[i] - f);
    ss_tot += (y[i] - mean) * (y[i] - mean);
  }
  // R^2 of a constant series is 0/0; it is reported as 1 when the model reproduces it and 0
  // otherwise, so that it never comes out NaN.
  const double tiny = static_cast<double>(y.size()) * scale * scale;
  if (ss_tot <= 1e-24 * tiny) {
    return ss_res <= 1e-18 * tiny ? 1.0 : 0.0;
  }
  return 1.0 - ss_res / ss_tot;
}

void check_input(const KineticData& d) {
  const std::size_t n = d.rotations.size();
  if (d.granule_size.size() != n || d.accreted.size() != n || d.eroded.size() != n) {
    throw Error("kinetic fit: the series differ in length (rotations " + std::to_string(n) +
                ", granule_size " + std::to_string(d.granule_size.size()) + ", accreted " +
                std::to_string(d.accreted.size()) + ", eroded " + std::to_string(d.eroded.size()) +
                "); give one value of each per sample");
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(d.rotations[i]) || !std::isfinite(d.granule_size[i]) ||
        !std::isfinite(d.accreted[i]) || !std::isfinite(d.eroded[i])) {
      throw Error("kinetic fit: sample " + std::to_string(i) +
                  " holds a non-finite value; remove or repair it");
    }
    if (d.rotations[i] < 0.0) {
      throw Error("kinetic fit: sample " + std::to_string(i) +
                  " has a negative number of rotations; count rotations from the start");
    }
  }
  if (!std::isfinite(d.n_wet) || d.n_wet <= 0.0) {
    throw Error("kinetic fit: n_wet (N_w) must be a positive number of wet particles");
  }
  if (!std::isfinite(d.n_granule0) || d.n_granule0 < 0.0 || d.n_granule0 > d.n_wet) {
    throw Error("kinetic fit: n_granule0 (N_g0) must lie between 0 and n_wet (N_w), since the "
                "initial granule is made of wet particles");
  }
}

} // namespace

double kinetic_granule_size(double n_r, double k_plus, double k_minus, double n_wet, double n_g0) {
  return n_g0 + kinetic_accreted(n_r, k_plus, k_minus, n_wet, n_g0) - kinetic_eroded(n_r, k_minus);
}

double kinetic_accreted(double n_r, double k_plus, double k_minus, double n_wet, double n_g0) {
  const double x = k_plus * n_r / n_wet;
  return (n_wet - n_g0) * growth(x) + k_minus * n_r * one_minus_phi(x);
}

double kinetic_eroded(double n_r, double k_minus) {
  return k_minus * n_r;
}

// Method. The three series are fitted jointly by weighted least squares
//   min sum_s w_s sum_i (y_si - f_s(N_r,i; k+, k-))^2.
// Weights: a first pass weighs each series by 1 / range^2 (see series_scales), which needs no
// knowledge of the noise. The residuals of that pass then give each series' own noise variance
// sigma_s^2, and a second pass uses w_s = 1 / sigma_s^2 (floored at 1e-6 of the range, so that an
// exactly fitted series does not take infinite weight). The second pass is the efficient,
// generalised least-squares estimate, and it makes the weighted residuals of all series alike,
// which the covariance s^2 (J^T W J)^-1 with s^2 = RSS_w / (n - 2) assumes; with range weights
// alone that covariance is wrong whenever the series are not equally noisy in range units.
// Start: k- from a fit of N_g- through the origin with k+ from the initial slope of N_g+, and a
// log-spaced scan of k+ with the best k- for each; Levenberg-Marquardt from the best of these.
// The uncertainties assume independent errors between samples; cumulative counts are
// correlated in time, so for simulation data they are a lower bound.
KineticFit fit_kinetic_model(const KineticData& data) {
  check_input(data);
  KineticFit fit;
  const std::size_t n = data.rotations.size();
  fit.points = n;
  if (n < 3) {
    fit.message = "too few points: " + std::to_string(n) + " samples, need at least 3";
    return fit;
  }
  const double nw = data.n_wet, ng0 = data.n_granule0;
  double r_max = 0.0, r_min_pos = std::numeric_limits<double>::infinity();
  for (double r : data.rotations) {
    r_max = std::max(r_max, r);
    if (r > 0.0) {
      r_min_pos = std::min(r_min_pos, r);
    }
  }
  if (r_max <= 0.0) {
    fit.message = "no sample after the start: every rotation count is 0";
    return fit;
  }

  // x = k+ N_r / N_w: below x(r_max) = 1e-10 no growth shows in the record, and above
  // x(first sample) = 60 the approach to the asymptote was over before the first sample.
  const Bounds bounds{std::log(1e-10 * nw / r_max), std::log(60.0 * nw / r_min_pos)};
  const Series scale = series_scales(data);
  Series w{};
  for (std::size_t s = 0; s < n_series; ++s) {
    w[s] = 1.0 / (scale[s] * scale[s]);
  }

  // Start: the guesses named in the brief, then the profile scan; the lowest cost wins.
  double sum_r2 = 0.0, sum_r_minus = 0.0, sum_r2_early = 0.0, sum_r_plus_early = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = data.rotations[i];
    sum_r2 += r * r;
    sum_r_minus += r * data.eroded[i];
    if (r <= 0.1 * r_max) {
      sum_r2_early += r * r;
      sum_r_plus_early += r * data.accreted[i];
    }
  }
  double best_kp = std::exp(0.5 * (bounds.u_lo + bounds.u_hi));
  double best_km = std::max(0.0, sum_r_minus / sum_r2);
  double best_cost = std::numeric_limits<double>::infinity();
  // dN_g+/dN_r at 0 is k+ (1 - N_g0/N_w).
  if (sum_r2_early > 0.0 && sum_r_plus_early > 0.0 && nw > ng0) {
    const double kp = std::clamp(sum_r_plus_early / sum_r2_early / (1.0 - ng0 / nw),
                                 std::exp(bounds.u_lo), std::exp(bounds.u_hi));
    best_cost = normal_equations(data, w, kp, best_km).cost;
    best_kp = kp;
  }
  const double u_scan_lo = std::log(1e-8 * nw / r_max);
  constexpr int scan_points = 121;
  for (int j = 0; j < scan_points; ++j) {
    const double kp = std::exp(u_scan_lo + (bounds.u_hi - u_scan_lo) * j / (scan_points - 1));
    const double km = profile_k_minus(data, w, kp);
    const double cost = normal_equations(data, w, kp, km).cost;
    if (cost < best_cost) {
      best_cost = cost;
      best_kp = kp;
      best_km = km;
    }
  }

  const LmResult first = levenberg_marquardt(data, w, best_kp, best_km, bounds);
  const Normal first_normal = normal_equations(data, w, first.kp, first.km);
  for (std::size_t s = 0; s < n_series; ++s) {
    const double variance = first_normal.rss[s] / static_cast<double>(n);
    w[s] = 1.0 / std::max(variance, 1e-12 * scale[s] * scale[s]);
  }
  const LmResult lm = levenberg_marquardt(data, w, first.kp, first.km, bounds);
  const Normal final_normal = normal_equations(data, w, lm.kp, lm.km);

  fit.k_plus = lm.kp;
  fit.k_minus = lm.km;
  fit.asymptote = nw * (1.0 - lm.km / lm.kp);
  fit.granule_survives = lm.kp > lm.km;
  fit.r2_size = r_squared(data, 0, lm.kp, lm.km, scale[0]);
  fit.r2_accreted = r_squared(data, 1, lm.kp, lm.km, scale[1]);
  fit.r2_eroded = r_squared(data, 2, lm.kp, lm.km, scale[2]);

  const double s2 = final_normal.cost / static_cast<double>(n_series * n - 2);
  const double det = final_normal.a00 * final_normal.a11 - final_normal.a01 * final_normal.a01;
  const bool invertible =
      std::isfinite(det) && det > 1e-14 * final_normal.a00 * final_normal.a11 && det > 0.0;
  if (invertible) {
    fit.k_plus_err = std::sqrt(s2 * final_normal.a11 / det);
    fit.k_minus_err = std::sqrt(s2 * final_normal.a00 / det);
  }

  const double x_max = lm.kp * r_max / nw, x_first = lm.kp * r_min_pos / nw;
  std::string problem;
  if (!lm.converged || !first.converged) {
    problem = "Levenberg-Marquardt did not converge";
  } else if (x_max < 1e-6) {
    problem = "k+ -> 0: the data show no accretion (the fit ran to k+ = " + number(lm.kp) + ")";
  } else if (x_first > 30.0) {
    problem = "k+ too large to resolve: the granule had reached its asymptote before the first "
              "sample at N_r = " +
              number(r_min_pos) + "; the k+ given is a lower limit; sample more finely";
  } else if (!invertible) {
    problem = "k+ and k- are not both determined by these data (singular normal matrix)";
  }
  const bool finite = std::isfinite(fit.k_plus) && std::isfinite(fit.k_minus) &&
                      std::isfinite(fit.k_plus_err) && std::isfinite(fit.k_minus_err) &&
                      std::isfinite(fit.asymptote) && std::isfinite(fit.r2_size) &&
                      std::isfinite(fit.r2_accreted) && std::isfinite(fit.r2_eroded);
  if (!finite) {
    // Defensive: the model is finite for all admissible parameters, but no NaN may leave here.
    const std::size_t points = fit.points;
    fit = KineticFit{};
    fit.points = points;
    problem = "the fit produced a non-finite value";
  }
  fit.converged = problem.empty();
  if (fit.converged) {
    fit.message = "converged";
    if (!fit.granule_survives) {
      fit.message += "; k- >= k+: the granule dies (asymptote <= 0)";
    }
    if (fit.k_minus <= 1e-12 * fit.k_plus) {
      fit.message += "; k- at its bound 0";
    }
  } else {
    fit.message = problem;
  }
  return fit;
}

nlohmann::json to_json(const KineticFit& fit) {
  return nlohmann::json{{"k_plus", fit.k_plus},
                        {"k_minus", fit.k_minus},
                        {"k_plus_err", fit.k_plus_err},
                        {"k_minus_err", fit.k_minus_err},
                        {"r2_size", fit.r2_size},
                        {"r2_accreted", fit.r2_accreted},
                        {"r2_eroded", fit.r2_eroded},
                        {"asymptote", fit.asymptote},
                        {"granule_survives", fit.granule_survives},
                        {"points", fit.points},
                        {"converged", fit.converged},
                        {"message", fit.message}};
}

} // namespace granudrum
