// Kinetic model of granule growth (docs/study.md §7) and its fit: least squares on the changes
// between samples (variable-projection scan for a start, then Eigen's Levenberg-Marquardt on the
// analytic Jacobian with k- >= 0 by an active set, reweighted once per series) with sandwich
// standard errors.
#include "granudrum/analysis/kinetic_fit.hpp"

#include "granudrum/core/error.hpp"

#include <Eigen/Dense>
#include <unsupported/Eigen/LevenbergMarquardt>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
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

// The fit works on the changes of two series between samples: 0: N_g+, 1: N_g-. N_g itself is
// not fitted: the tracker's N_g = N_g0 + N_g+ - N_g- makes its change the difference of the two,
// and fitting it as well would count the same events twice; it enters as the state each change
// starts from.
constexpr std::size_t n_series = 2;
using Series = std::array<double, n_series>;

// One sampling interval: its length in rotations, the granule size at its start, and the
// measured changes of N_g+ and N_g- over it.
struct Interval {
  double dr = 0.0;
  double size = 0.0;
  Series change{};
};

struct ModelPoint {
  Series value{};
  Series d_kp{}; // derivative with respect to k+
  Series d_km{}; // derivative with respect to k-
};

// The model's N_g+ and N_g- after r rotations from a granule of ng0 particles, and their
// derivatives. The model is Markov in N_g (dN_g/dN_r = k+ (1 - N_g/N_w) - k-), so these are also
// its changes over an interval of r rotations that starts at granule size ng0.
ModelPoint model_point(double r, double kp, double km, double nw, double ng0) {
  const double x = kp * r / nw;
  const double e = growth(x);
  const double omp = one_minus_phi(x);
  ModelPoint m;
  m.value[0] = (nw - ng0) * e + km * r * omp;
  m.value[1] = km * r;
  m.d_kp = {(r / nw) * ((nw - ng0) * std::exp(-x) - km * r * phi_prime(x)), 0.0};
  m.d_km = {r * omp, r};
  return m;
}

// Normal equations of the weighted problem at (k+, k-), in (k+, k-) coordinates.
struct Normal {
  double a00 = 0.0, a01 = 0.0, a11 = 0.0; // J^T W J
  double g0 = 0.0, g1 = 0.0;              // J^T W (y - f)
  double cost = 0.0;                      // sum of W (y - f)^2
  Series rss{};                           // unweighted residual sum of squares per series
};

Normal normal_equations(const std::vector<Interval>& iv, const Series& w, double nw, double kp,
                        double km) {
  Normal n;
  for (const Interval& in : iv) {
    const ModelPoint m = model_point(in.dr, kp, km, nw, in.size);
    for (std::size_t s = 0; s < n_series; ++s) {
      const double res = in.change[s] - m.value[s];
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
double profile_k_minus(const std::vector<Interval>& iv, const Series& w, double nw, double kp) {
  double num = 0.0, den = 0.0;
  for (const Interval& in : iv) {
    const ModelPoint base = model_point(in.dr, kp, 0.0, nw, in.size);
    for (std::size_t s = 0; s < n_series; ++s) {
      num += w[s] * base.d_km[s] * (in.change[s] - base.value[s]);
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

// The weighted residuals sqrt(w_s) (y - f) of the changes and their Jacobian in the free
// parameters: p = (u = ln k+, k-), or p = (u) with k- held at 0. The log keeps k+ > 0 and makes
// steps relative, which matters because k+ spans decades between runs. Outside [u_lo, u_hi] the
// residuals are those at the bound (and the u column of the Jacobian is 0), so the minimiser
// finds the bound's value there: the projection of the bound onto the problem.
struct ChangeResiduals : Eigen::DenseFunctor<double> {
  ChangeResiduals(const std::vector<Interval>& intervals, const Series& w, double n_wet,
                  const Bounds& u_bounds, bool free_km)
      : Eigen::DenseFunctor<double>(free_km ? 2 : 1, static_cast<int>(n_series * intervals.size())),
        iv(&intervals), nw(n_wet), bounds(u_bounds), km_free(free_km) {
    for (std::size_t s = 0; s < n_series; ++s)
      root_w[s] = std::sqrt(w[s]);
  }

  int operator()(const InputType& p, ValueType& r) const {
    const double kp = std::exp(std::clamp(p[0], bounds.u_lo, bounds.u_hi));
    const double km = km_free ? p[1] : 0.0;
    for (std::size_t i = 0; i < iv->size(); ++i) {
      const Interval& in = (*iv)[i];
      const ModelPoint m = model_point(in.dr, kp, km, nw, in.size);
      for (std::size_t s = 0; s < n_series; ++s)
        r[static_cast<Eigen::Index>(n_series * i + s)] = root_w[s] * (in.change[s] - m.value[s]);
    }
    return 0;
  }

  int df(const InputType& p, JacobianType& jac) const {
    const bool inside = p[0] > bounds.u_lo && p[0] < bounds.u_hi;
    const double kp = std::exp(std::clamp(p[0], bounds.u_lo, bounds.u_hi));
    const double km = km_free ? p[1] : 0.0;
    for (std::size_t i = 0; i < iv->size(); ++i) {
      const Interval& in = (*iv)[i];
      const ModelPoint m = model_point(in.dr, kp, km, nw, in.size);
      for (std::size_t s = 0; s < n_series; ++s) {
        const auto row = static_cast<Eigen::Index>(n_series * i + s);
        jac(row, 0) = inside ? -root_w[s] * m.d_kp[s] * kp : 0.0; // d/du = k+ d/dk+
        if (km_free)
          jac(row, 1) = -root_w[s] * m.d_km[s];
      }
    }
    return 0;
  }

  const std::vector<Interval>* iv;
  Series root_w{};
  double nw;
  Bounds bounds;
  bool km_free;
};

// One minimisation by Eigen's Levenberg-Marquardt (MINPACK's lmder) from (u, k-), k- free or
// held at 0; tolerances near round-off, because the sandwich errors are taken at the minimum.
LmResult minimise(const std::vector<Interval>& iv, const Series& w, double nw, double u, double km,
                  const Bounds& b, bool km_free) {
  ChangeResiduals residuals(iv, w, nw, b, km_free);
  Eigen::LevenbergMarquardt<ChangeResiduals> lm(residuals);
  lm.setXtol(1e-14);
  lm.setFtol(1e-15);
  lm.setGtol(0.0);
  lm.setMaxfev(2000);
  Eigen::VectorXd p(km_free ? 2 : 1);
  p[0] = u;
  if (km_free)
    p[1] = km;
  const Eigen::LevenbergMarquardtSpace::Status status = lm.minimize(p);
  using Eigen::LevenbergMarquardtSpace::Status;
  // Every stop but these is a minimum to the tolerance or to round-off (MINPACK's info 1 to 8).
  const bool converged = status != Status::ImproperInputParameters &&
                         status != Status::TooManyFunctionEvaluation &&
                         status != Status::UserAsked && p.allFinite();
  const double u_end = std::clamp(p[0], b.u_lo, b.u_hi);
  return {std::exp(u_end), km_free ? p[1] : 0.0, converged};
}

// The least-squares rates with k- >= 0 and u in its bounds: a free minimisation, and where it
// ends at k- < 0, one with k- held at 0 (the model is linear in k-, so the minimum then lies on
// the bound) unless the cost's slope in k- there points back inside, which frees it again.
LmResult fit_rates(const std::vector<Interval>& iv, const Series& w, double nw, double kp,
                   double km, const Bounds& b) {
  double u = std::clamp(std::log(kp), b.u_lo, b.u_hi);
  km = std::max(0.0, km);
  LmResult r{};
  bool km_free = true;
  for (int round = 0; round < 4; ++round) {
    r = minimise(iv, w, nw, u, km, b, km_free);
    u = std::log(r.kp);
    if (km_free && r.km < 0.0) {
      km_free = false; // held at its bound
      km = 0.0;
      continue;
    }
    if (!km_free && normal_equations(iv, w, nw, r.kp, 0.0).g1 > 0.0) {
      km_free = true; // the cost falls towards k- > 0: free it from the best k- at this k+
      km = profile_k_minus(iv, w, nw, r.kp);
      continue;
    }
    return r;
  }
  r.km = std::max(0.0, r.km);
  return r;
}

// First-pass weights: each series in the unit of its own typical change (root mean square), so
// that N_g-, often far fewer events than N_g+, still counts. A series that never changes takes
// the other's unit, then 1.
Series change_scales(const std::vector<Interval>& iv) {
  Series scale{};
  for (const Interval& in : iv) {
    for (std::size_t s = 0; s < n_series; ++s) {
      scale[s] += in.change[s] * in.change[s];
    }
  }
  for (double& v : scale) {
    v = std::sqrt(v / static_cast<double>(iv.size()));
  }
  const double largest = std::max(scale[0], scale[1]);
  for (double& v : scale) {
    if (v <= 0.0) {
      v = largest > 0.0 ? largest : 1.0;
    }
  }
  return scale;
}

// Newey-West bandwidth (Newey and West 1994): lags that grow slowly with the number of changes.
std::size_t hac_lags(std::size_t m) {
  return static_cast<std::size_t>(4.0 * std::pow(static_cast<double>(m) / 100.0, 2.0 / 9.0));
}

struct Covariance {
  double v00 = 0.0, v01 = 0.0, v11 = 0.0;
  bool ok = false;
};

// Sandwich covariance A^-1 B A^-1 of the weighted least-squares estimate, A = J^T W J, B the
// covariance of the score sum_i J_i^T W e_i estimated from the residuals e_i themselves
// (Newey-West: the products of scores up to hac_lags apart, with Bartlett's falling weights, so
// that a particle leaving one sample and rejoining the next, or a cluster joining over two
// samples, are counted as the correlated events they are). Nothing is assumed about the size of
// the scatter: a misfit or bursts of events make the errors large, as they should. With k- held
// at its bound only k+ is free (one parameter). The factor m / (m - p) is the usual small-sample
// correction for the p fitted parameters.
Covariance sandwich(const std::vector<Interval>& iv, const Series& w, double nw, double kp,
                    double km, bool km_held) {
  const std::size_t m = iv.size();
  std::vector<std::array<double, 2>> score(m);
  double a00 = 0.0, a01 = 0.0, a11 = 0.0;
  for (std::size_t i = 0; i < m; ++i) {
    const ModelPoint p = model_point(iv[i].dr, kp, km, nw, iv[i].size);
    for (std::size_t s = 0; s < n_series; ++s) {
      const double res = iv[i].change[s] - p.value[s];
      score[i][0] += w[s] * p.d_kp[s] * res;
      score[i][1] += w[s] * p.d_km[s] * res;
      a00 += w[s] * p.d_kp[s] * p.d_kp[s];
      a01 += w[s] * p.d_kp[s] * p.d_km[s];
      a11 += w[s] * p.d_km[s] * p.d_km[s];
    }
  }
  const std::size_t lags = std::min(hac_lags(m), m - 1);
  double b00 = 0.0, b01 = 0.0, b11 = 0.0;
  for (std::size_t l = 0; l <= lags; ++l) {
    const double weight =
        l == 0 ? 1.0 : 2.0 * (1.0 - static_cast<double>(l) / (static_cast<double>(lags) + 1.0));
    double c00 = 0.0, c01 = 0.0, c11 = 0.0;
    for (std::size_t i = l; i < m; ++i) {
      c00 += score[i][0] * score[i - l][0];
      // The cross term of lag l and its transpose, halved so that weight 2 counts both once.
      c01 += 0.5 * (score[i][0] * score[i - l][1] + score[i][1] * score[i - l][0]);
      c11 += score[i][1] * score[i - l][1];
    }
    b00 += weight * c00;
    b01 += weight * c01;
    b11 += weight * c11;
  }
  Covariance c;
  if (km_held) {
    if (a00 > 0.0 && m > 1) {
      c.v00 = b00 / (a00 * a00) * static_cast<double>(m) / static_cast<double>(m - 1);
      c.ok = std::isfinite(c.v00);
    }
    return c;
  }
  const double det = a00 * a11 - a01 * a01;
  if (!(std::isfinite(det) && det > 1e-14 * a00 * a11 && det > 0.0) || m <= 2) {
    return c;
  }
  // A^-1 = [a11 -a01; -a01 a00] / det.
  const double i00 = a11 / det, i01 = -a01 / det, i11 = a00 / det;
  const double correction = static_cast<double>(m) / static_cast<double>(m - 2);
  // (A^-1 B A^-1) for symmetric 2x2 matrices, entry by entry.
  const double t00 = i00 * b00 + i01 * b01, t01 = i00 * b01 + i01 * b11;
  const double t10 = i01 * b00 + i11 * b01, t11 = i01 * b01 + i11 * b11;
  c.v00 = correction * (t00 * i00 + t01 * i01);
  c.v01 = correction * (t00 * i01 + t01 * i11);
  c.v11 = correction * (t10 * i01 + t11 * i11);
  c.ok = std::isfinite(c.v00) && std::isfinite(c.v11) && c.v00 >= 0.0 && c.v11 >= 0.0;
  return c;
}

// R^2 of one cumulative series from the start against the model curve from the start's state.
double r_squared(const std::vector<double>& y, const std::vector<double>& f) {
  double mean = 0.0, scale = 0.0;
  for (double value : y) {
    mean += value;
    scale = std::max(scale, std::abs(value));
  }
  mean /= static_cast<double>(y.size());
  double ss_res = 0.0, ss_tot = 0.0;
  for (std::size_t i = 0; i < y.size(); ++i) {
    ss_res += (y[i] - f[i]) * (y[i] - f[i]);
    ss_tot += (y[i] - mean) * (y[i] - mean);
  }
  // R^2 of a constant series is 0/0; it is reported as 1 when the model reproduces it and 0
  // otherwise, so that it never comes out NaN.
  const double tiny = static_cast<double>(y.size()) * std::max(scale, 1.0) * std::max(scale, 1.0);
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
  if (!std::isfinite(d.n_wet) || d.n_wet <= 0.0) {
    throw Error("kinetic fit: n_wet (N_w) must be a positive number of wet particles");
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(d.rotations[i]) || !std::isfinite(d.granule_size[i]) ||
        !std::isfinite(d.accreted[i]) || !std::isfinite(d.eroded[i])) {
      throw Error("kinetic fit: sample " + std::to_string(i) +
                  " holds a non-finite value; remove or repair it");
    }
    if (d.rotations[i] < 0.0) {
      throw Error("kinetic fit: sample " + std::to_string(i) +
                  " has a negative number of rotations; count rotations from the wetting");
    }
    // The changes between samples need time order. A repeated sample (equal N_r) is tolerated:
    // its interval has no length, and whatever changed over it is left as residual.
    if (i > 0 && d.rotations[i] < d.rotations[i - 1]) {
      throw Error("kinetic fit: sample " + std::to_string(i) + " is before sample " +
                  std::to_string(i - 1) + " (N_r " + number(d.rotations[i]) + " after " +
                  number(d.rotations[i - 1]) + "); give the samples in time order");
    }
    if (d.granule_size[i] < 0.0 || d.granule_size[i] > d.n_wet) {
      throw Error(
          "kinetic fit: sample " + std::to_string(i) + " has N_g = " + number(d.granule_size[i]) +
          " outside [0, N_w = " + number(d.n_wet) + "]; the granule is made of wet particles");
    }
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

namespace {

// The fit's record from its start (the first sample with N_r > 0): the intervals between
// samples, the shortest of them and the span in rotations.
struct Record {
  std::size_t start = 0;
  std::vector<Interval> iv;
  double dr_min = std::numeric_limits<double>::infinity();
  double span = 0.0;
};

// The first sample with N_r > 0, recorded in `fit`; a message when the record is too short.
std::string locate_start(const KineticData& data, KineticFit& fit, Record& rec) {
  const std::size_t n = data.rotations.size();
  while (rec.start < n && data.rotations[rec.start] <= 0.0) {
    ++rec.start;
  }
  const std::size_t start = rec.start;
  const std::size_t used = n - start;
  fit.points = used;
  if (start < n) {
    fit.start_rotations = data.rotations[start];
    fit.start_size = data.granule_size[start];
    fit.start_accreted = data.accreted[start];
    fit.start_eroded = data.eroded[start];
  }
  if (start == n) {
    return n == 0 ? "too few points: no samples, need at least 4 after N_r = 0"
                  : "no sample after the start: every rotation count is 0";
  }
  if (used < 4) {
    return "too few points: " + std::to_string(used) +
           " samples after N_r = 0, need at least 4 (3 changes for 2 rates and their errors)";
  }
  return {};
}

// The intervals after the start, each with the granule size it starts from and its changes.
void collect_intervals(const KineticData& data, Record& rec) {
  const std::size_t n = data.rotations.size();
  rec.iv.reserve(n - rec.start - 1);
  for (std::size_t i = rec.start + 1; i < n; ++i) {
    Interval in;
    in.dr = data.rotations[i] - data.rotations[i - 1];
    in.size = data.granule_size[i - 1];
    in.change = {data.accreted[i] - data.accreted[i - 1], data.eroded[i] - data.eroded[i - 1]};
    if (in.dr > 0.0) {
      rec.dr_min = std::min(rec.dr_min, in.dr);
    }
    rec.iv.push_back(in);
  }
  rec.span = data.rotations[n - 1] - data.rotations[rec.start];
}

// Start. Over a short interval (x << 1) the change of N_g+ is k+ (1 - N_g/N_w) dN_r and that of
// N_g- is k- dN_r: linear least squares in closed form, the start for finely sampled records.
// A log-spaced scan of k+ with the best k- for each covers coarse sampling, where the changes
// saturate in k+; the lowest cost wins.
LmResult starting_rates(const Record& rec, const Series& w, double nw, const Bounds& bounds) {
  double best_kp = std::exp(0.5 * (bounds.u_lo + bounds.u_hi));
  {
    double num = 0.0, den = 0.0;
    for (const Interval& in : rec.iv) {
      const double u = (1.0 - in.size / nw) * in.dr;
      num += u * in.change[0];
      den += u * u;
    }
    if (den > 0.0 && num > 0.0) {
      best_kp = std::clamp(num / den, std::exp(bounds.u_lo), std::exp(bounds.u_hi));
    }
  }
  double best_km = profile_k_minus(rec.iv, w, nw, best_kp);
  double best_cost = normal_equations(rec.iv, w, nw, best_kp, best_km).cost;
  const double u_scan_lo = std::log(1e-8 * nw / rec.span);
  const int scan_points = 1 + static_cast<int>(std::ceil(2.0 * (bounds.u_hi - u_scan_lo)));
  for (int j = 0; j < scan_points; ++j) {
    const double kp = std::exp(u_scan_lo + (bounds.u_hi - u_scan_lo) * j / (scan_points - 1));
    const double km = profile_k_minus(rec.iv, w, nw, kp);
    const double cost = normal_equations(rec.iv, w, nw, kp, km).cost;
    if (cost < best_cost) {
      best_cost = cost;
      best_kp = kp;
      best_km = km;
    }
  }
  return {best_kp, best_km, true};
}

// R^2 of the cumulative series from the start, against the model's curves from its state.
void fill_r_squared(const KineticData& data, const Record& rec, double nw, KineticFit& fit) {
  std::vector<double> y_size, y_plus, y_minus, f_size, f_plus, f_minus;
  for (std::size_t i = rec.start; i < data.rotations.size(); ++i) {
    const double r = data.rotations[i] - fit.start_rotations;
    y_size.push_back(data.granule_size[i]);
    y_plus.push_back(data.accreted[i] - fit.start_accreted);
    y_minus.push_back(data.eroded[i] - fit.start_eroded);
    f_size.push_back(kinetic_granule_size(r, fit.k_plus, fit.k_minus, nw, fit.start_size));
    f_plus.push_back(kinetic_accreted(r, fit.k_plus, fit.k_minus, nw, fit.start_size));
    f_minus.push_back(kinetic_eroded(r, fit.k_minus));
  }
  fit.r2_size = r_squared(y_size, f_size);
  fit.r2_accreted = r_squared(y_plus, f_plus);
  fit.r2_eroded = r_squared(y_minus, f_minus);
}

// What keeps the fit from standing, or "" when nothing does.
std::string fit_problem(bool converged, const Record& rec, double nw, double kp, bool cov_ok) {
  const double x_span = kp * rec.span / nw, x_first = kp * rec.dr_min / nw;
  if (!converged) {
    return "Levenberg-Marquardt did not converge";
  }
  if (x_span < 1e-6) {
    return "k+ -> 0: the data show no accretion (the fit ran to k+ = " + number(kp) + ")";
  }
  if (x_first > 30.0) {
    return "k+ too large to resolve: the granule reaches its asymptote within a sampling "
           "interval (" +
           number(rec.dr_min) + " rotations); the k+ given is a lower limit; sample more finely";
  }
  if (!cov_ok) {
    return "k+ and k- are not both determined by these data (singular normal matrix)";
  }
  return {};
}

bool all_finite(const KineticFit& fit) {
  return std::isfinite(fit.k_plus) && std::isfinite(fit.k_minus) && std::isfinite(fit.k_plus_err) &&
         std::isfinite(fit.k_minus_err) && std::isfinite(fit.asymptote) &&
         std::isfinite(fit.r2_size) && std::isfinite(fit.r2_accreted) &&
         std::isfinite(fit.r2_eroded);
}

// The message of a converged fit: what the rates say, and where the model follows the record
// worse than a constant (the errors hold under the model, and the model does not follow this
// record; the rates are then a description at best).
std::string converged_message(const KineticFit& fit, bool km_held) {
  std::string message = "converged";
  if (!fit.granule_survives) {
    message += "; k- >= k+: the granule dies (asymptote <= 0)";
  }
  if (km_held) {
    message += "; k- at its bound 0 (its error is one event over the record)";
  }
  for (const auto& [r2, name] : {std::pair{fit.r2_size, "N_g"}, std::pair{fit.r2_accreted, "N_g+"},
                                 std::pair{fit.r2_eroded, "N_g-"}}) {
    if (r2 < 0.0) {
      message += std::string("; R^2 of ") + name + " = " + number(r2) +
                 " < 0: the model follows it worse than its mean";
    }
  }
  return message;
}

} // namespace

// Method (docs/outputs.md, fit.json, says the same for users).
//
// Start. Samples at N_r = 0 are the moment of wetting: no time has passed, so whatever N_g+ and
// N_g- hold there is bookkeeping, not accretion or erosion. The tracker's granule is a cluster of
// the bridge graph, so the seed particles outside the cluster that holds most of them (those that
// touch no other seed particle in the settled bed) count as eroded at that sample; they lie
// against the granule and rejoin within the next sample or so, which adds the same number to
// N_g+ and N_g- and leaves N_g as it was. The fit
// starts at the first sample with N_r > 0 and takes its N_g as the start's granule size: the model
// is Markov in N_g, so its curves from any sample, with that sample's N_g as N_g0, are the same
// curves, and the offsets of N_g+ and N_g- drop out because only their changes are fitted.
//
// Data. The changes of N_g+ and N_g- over each interval after the start are least-squares
// fitted with the model's changes from the granule size at the interval's start,
//   min sum_s w_s sum_i (dy_si - df_s(dN_r,i; N_g,i-1; k+, k-))^2,  s = N_g+, N_g-.
// The cumulative series themselves are not fitted: counts of events have residuals that carry
// every earlier event, so their residuals are correlated over the whole record and an error
// computed as if they were independent shrinks like 1/sqrt(samples) whatever the fit (the cause
// of issue #17's 0.7 % error on a fit worse than a constant). The changes of a count between
// samples are nearly independent, and conditioning on the measured N_g follows the granule's
// own path rather than the mean curve it wanders from.
//
// Weights: a first pass weighs each series by its mean square change (change_scales); its
// residuals give each series' variance, and the second pass uses w_s = 1 / variance (floored, so
// that a series fitted exactly does not take infinite weight).
//
// Errors: the sandwich estimate (function sandwich), which takes the size and the short-range
// correlation of the scatter from the residuals. It is a standard error under the model: the
// scatter of k+ and k- between repeated runs that the model describes. When no particle left
// after the start, k- is at its bound 0 with no scatter to measure; its error is then that of
// one event over the record, 1 / (rotations fitted), the scale of an upper limit.
//
// Starting values: the closed-form least squares of the short-interval limit, and a log-spaced
// scan of k+ with the best k- for each (variable projection); Levenberg-Marquardt from the best.
KineticFit fit_kinetic_model(const KineticData& data) {
  check_input(data);
  KineticFit fit;
  Record rec;
  if (std::string short_record = locate_start(data, fit, rec); !short_record.empty()) {
    fit.message = std::move(short_record);
    return fit;
  }
  const double nw = data.n_wet;
  collect_intervals(data, rec);
  if (!(rec.span > 0.0)) {
    fit.message = "no time after the start: every sample after it repeats its N_r";
    return fit;
  }

  // x = k+ dN_r / N_w: below x(span) = 1e-10 no growth shows in the record, and above
  // x(shortest interval) = 60 each interval ends at the asymptote, whatever k+.
  const Bounds bounds{std::log(1e-10 * nw / rec.span), std::log(60.0 * nw / rec.dr_min)};
  const Series scale = change_scales(rec.iv);
  Series w{};
  for (std::size_t s = 0; s < n_series; ++s) {
    w[s] = 1.0 / (scale[s] * scale[s]);
  }
  const LmResult start = starting_rates(rec, w, nw, bounds);
  const LmResult first = fit_rates(rec.iv, w, nw, start.kp, start.km, bounds);
  // Second pass: each series weighted by the inverse variance of its first-pass residuals.
  const Normal first_normal = normal_equations(rec.iv, w, nw, first.kp, first.km);
  for (std::size_t s = 0; s < n_series; ++s) {
    const double variance = first_normal.rss[s] / static_cast<double>(rec.iv.size());
    w[s] = 1.0 / std::max(variance, 1e-12 * scale[s] * scale[s]);
  }
  LmResult lm = fit_rates(rec.iv, w, nw, first.kp, first.km, bounds);

  // k- is held at its bound when the fit ends there or within round-off of it (the small pull of
  // N_g+ on k- can leave it at 1e-16 when no particle left).
  const bool km_held = lm.km <= 1e-12 * lm.kp;
  if (km_held) {
    lm.km = 0.0;
  }
  fit.k_plus = lm.kp;
  fit.k_minus = lm.km;
  fit.asymptote = nw * (1.0 - lm.km / lm.kp);
  fit.granule_survives = lm.kp > lm.km;
  fill_r_squared(data, rec, nw, fit);

  const Covariance cov = sandwich(rec.iv, w, nw, lm.kp, lm.km, km_held);
  if (cov.ok) {
    fit.k_plus_err = std::sqrt(cov.v00);
    fit.k_minus_err = std::sqrt(cov.v11);
  }
  const double eroded_after_start = data.eroded.back() - fit.start_eroded;
  if (cov.ok && (km_held || eroded_after_start < 1.0)) {
    fit.k_minus_err = std::max(fit.k_minus_err, 1.0 / rec.span);
  }

  std::string problem = fit_problem(lm.converged && first.converged, rec, nw, lm.kp, cov.ok);
  if (!all_finite(fit)) {
    // Defensive: the model is finite for all admissible parameters, but no NaN may leave here.
    KineticFit empty;
    empty.points = fit.points;
    empty.start_rotations = fit.start_rotations;
    empty.start_size = fit.start_size;
    empty.start_accreted = fit.start_accreted;
    empty.start_eroded = fit.start_eroded;
    fit = empty;
    problem = "the fit produced a non-finite value";
  }
  fit.converged = problem.empty();
  fit.message = fit.converged ? converged_message(fit, km_held) : problem;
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
                        {"start_rotations", fit.start_rotations},
                        {"start_size", fit.start_size},
                        {"start_accreted", fit.start_accreted},
                        {"start_eroded", fit.start_eroded},
                        {"converged", fit.converged},
                        {"message", fit.message}};
}

} // namespace granudrum
