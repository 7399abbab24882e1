// Size classes, per-sample size distributions, and the kernel and breakage-rate estimator with
// its Poisson maximum-likelihood fits.
#include "granudrum/analysis/aggregation_kernel.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <utility>

namespace granudrum {

SizeClasses::SizeClasses(double lower, double ratio, std::size_t count)
    : lower_(lower), ratio_(ratio), count_(count) {
  if (!(std::isfinite(lower) && lower > 0.0)) {
    throw Error(fmt::format("size classes: the lower edge {} must be finite and > 0", lower));
  }
  if (!(std::isfinite(ratio) && ratio > 1.0)) {
    throw Error(fmt::format("size classes: the ratio {} of neighbouring edges must be finite and "
                            "> 1 (2 gives the classes of Hounslow et al. 1988)",
                            ratio));
  }
  if (count < 1 || count > 1000) {
    throw Error(fmt::format("size classes: {} classes; give 1 to 1000", count));
  }
}

std::optional<std::size_t> SizeClasses::class_of(double size) const {
  if (!(size >= lower_))
    return std::nullopt;
  // The logarithm can land a hair below an exact edge; the edge comparisons settle it.
  auto k = static_cast<std::size_t>(
      std::min(std::floor(std::log(size / lower_) / std::log(ratio_)), 1e6));
  while (k > 0 && size < edge(k))
    --k;
  while (k + 1 < count_ && size >= edge(k + 1))
    ++k;
  return std::min(k, count_ - 1);
}

double SizeClasses::edge(std::size_t k) const {
  return lower_ * std::pow(ratio_, static_cast<double>(k));
}

double granule_size(const Granule& g, SizeMeasure measure) {
  return measure == SizeMeasure::Count ? static_cast<double>(g.count) : g.volume_m3;
}

double part_size(const GranulePart& p, SizeMeasure measure) {
  return measure == SizeMeasure::Count ? static_cast<double>(p.count) : p.volume_m3;
}

GranuleSizeDistribution size_distribution(std::span<const Granule> granules,
                                          const SizeClasses& classes, SizeMeasure measure) {
  GranuleSizeDistribution d;
  d.number.assign(classes.count(), 0);
  d.volume_m3.assign(classes.count(), 0.0);
  d.granules = granules.size();
  std::vector<double> volumes;
  for (const Granule& g : granules) {
    volumes.push_back(g.volume_m3);
    d.volume_total_m3 += g.volume_m3;
    if (const auto k = classes.class_of(granule_size(g, measure))) {
      ++d.number[*k];
      d.volume_m3[*k] += g.volume_m3;
    } else {
      ++d.below;
    }
  }
  std::sort(volumes.begin(), volumes.end());
  const auto diameter = [](double v) { return std::cbrt(6.0 * v / pi); };
  const auto percentile = [&](double p) {
    double cumulative = 0.0;
    for (double v : volumes) {
      cumulative += v;
      if (cumulative >= p * d.volume_total_m3)
        return diameter(v);
    }
    return volumes.empty() ? 0.0 : diameter(volumes.back());
  };
  d.d10_m = percentile(0.1);
  d.d50_m = percentile(0.5);
  d.d90_m = percentile(0.9);
  return d;
}

std::string_view to_string(KernelShape shape) {
  switch (shape) {
  case KernelShape::Constant:
    return "constant";
  case KernelShape::Sum:
    return "sum";
  case KernelShape::Equipartition:
    return "equipartition";
  }
  return "unknown";
}

double kernel_shape(KernelShape shape, double u, double v) {
  switch (shape) {
  case KernelShape::Constant:
    return 1.0;
  case KernelShape::Sum:
    return u + v;
  case KernelShape::Equipartition: {
    const double s = std::cbrt(u) + std::cbrt(v);
    return s * s * std::sqrt(1.0 / u + 1.0 / v);
  }
  }
  return 0.0;
}

KernelEstimator::KernelEstimator(SizeClasses classes, SizeMeasure measure)
    : classes_(classes), measure_(measure) {
  const std::size_t n = classes_.count();
  exposure_.assign(n * n, 0.0);
  breakage_exposure_.assign(n, 0.0);
  for (auto& e : shape_exposure_)
    e.assign(n * n, 0.0);
  coalescences_.assign(n * n, 0);
  breakages_.assign(n, 0);
}

KernelEstimator::Sample KernelEstimator::measure_sample(std::span<const double> sizes) const {
  const std::size_t n = classes_.count();
  Sample s;
  s.pairs.assign(n * n, 0.0);
  s.granules.assign(n, 0.0);
  for (auto& e : s.shape_sum)
    e.assign(n * n, 0.0);
  // Equal sizes grouped (counts repeat, and the pair sums are then over distinct sizes only).
  std::vector<double> sorted;
  for (double x : sizes) {
    if (!(std::isfinite(x) && x > 0.0)) {
      throw Error(fmt::format("kernel estimator: granule size {} is not finite and > 0", x));
    }
    if (x >= classes_.lower())
      sorted.push_back(x);
  }
  std::sort(sorted.begin(), sorted.end());
  struct Group {
    double size;
    double multiplicity;
    std::size_t cls;
  };
  std::vector<Group> groups;
  for (std::size_t k = 0; k < sorted.size(); ++k) {
    if (k == 0 || sorted[k] != sorted[k - 1])
      groups.push_back({sorted[k], 0.0, *classes_.class_of(sorted[k])});
    groups.back().multiplicity += 1.0;
  }
  for (const Group& g : groups)
    s.granules[g.cls] += g.multiplicity;
  for (std::size_t u = 0; u < n; ++u) {
    s.pairs[u * n + u] = s.granules[u] * (s.granules[u] - 1.0) / 2.0;
    for (std::size_t v = u + 1; v < n; ++v)
      s.pairs[u * n + v] = s.granules[u] * s.granules[v];
  }
  for (std::size_t a = 0; a < groups.size(); ++a) {
    const Group& ga = groups[a];
    for (std::size_t b = a; b < groups.size(); ++b) {
      const Group& gb = groups[b];
      const double pairs = a == b ? ga.multiplicity * (ga.multiplicity - 1.0) / 2.0
                                  : ga.multiplicity * gb.multiplicity;
      if (pairs == 0.0)
        continue;
      // groups are sorted by size, so ga.cls <= gb.cls: the upper triangle.
      const std::size_t at = ga.cls * n + gb.cls;
      for (std::size_t k = 0; k < kernel_shapes.size(); ++k)
        s.shape_sum[k][at] += pairs * kernel_shape(kernel_shapes[k], ga.size, gb.size);
    }
  }
  return s;
}

void KernelEstimator::add_sample(double time_s, std::span<const double> sizes) {
  if (!std::isfinite(time_s))
    throw Error(fmt::format("kernel estimator: sample time {} is not finite", time_s));
  if (samples_ > 0 && !(time_s > last_time_s_)) {
    throw Error(fmt::format("kernel estimator: sample time {} s is not after the previous "
                            "sample's {} s",
                            time_s, last_time_s_));
  }
  Sample now = measure_sample(sizes);
  if (samples_ == 0) {
    first_time_s_ = time_s;
  } else {
    // Trapezoidal rule: the exposure of the interval from its two end samples.
    const double half_dt = 0.5 * (time_s - last_time_s_);
    for (std::size_t k = 0; k < exposure_.size(); ++k) {
      exposure_[k] += half_dt * (last_.pairs[k] + now.pairs[k]);
      for (std::size_t s = 0; s < kernel_shapes.size(); ++s)
        shape_exposure_[s][k] += half_dt * (last_.shape_sum[s][k] + now.shape_sum[s][k]);
    }
    for (std::size_t u = 0; u < breakage_exposure_.size(); ++u)
      breakage_exposure_[u] += half_dt * (last_.granules[u] + now.granules[u]);
  }
  last_ = std::move(now);
  last_time_s_ = time_s;
  ++samples_;
}

void KernelEstimator::add_binary(double a, double b) {
  const auto ca = classes_.class_of(a);
  const auto cb = classes_.class_of(b);
  if (!ca || !cb) {
    ++outside_;
    return;
  }
  const std::size_t n = classes_.count();
  ++coalescences_[std::min(*ca, *cb) * n + std::max(*ca, *cb)];
}

void KernelEstimator::add_coalescence(std::span<const double> part_sizes) {
  if (samples_ == 0)
    throw Error("kernel estimator: a coalescence before the first sample (no interval holds it)");
  if (part_sizes.size() < 2) {
    throw Error(fmt::format("kernel estimator: a coalescence of {} part(s); it needs two or more",
                            part_sizes.size()));
  }
  std::vector<double> parts(part_sizes.begin(), part_sizes.end());
  for (double x : parts) {
    if (!(std::isfinite(x) && x > 0.0))
      throw Error(fmt::format("kernel estimator: part size {} is not finite and > 0", x));
  }
  std::sort(parts.begin(), parts.end(), std::greater<>());
  if (parts.size() > 2)
    ++multiway_;
  double merged = parts[0];
  for (std::size_t k = 1; k < parts.size(); ++k) {
    add_binary(merged, parts[k]);
    merged += parts[k];
  }
}

void KernelEstimator::add_breakage(double parent_size) {
  if (samples_ == 0)
    throw Error("kernel estimator: a breakage before the first sample (no interval holds it)");
  if (!(std::isfinite(parent_size) && parent_size > 0.0))
    throw Error(fmt::format("kernel estimator: parent size {} is not finite and > 0", parent_size));
  if (const auto c = classes_.class_of(parent_size)) {
    ++breakages_[*c];
  } else {
    ++outside_;
  }
}

void KernelEstimator::add(const GranulePopulation& population) {
  std::vector<double> sizes;
  for (const Granule& g : population.granules())
    sizes.push_back(granule_size(g, measure_));
  add_sample(population.time(), sizes);
  std::vector<double> parts;
  for (const PopulationEvent& e : population.events()) {
    if (e.kind == PopulationEventKind::Coalescence) {
      parts.clear();
      for (const GranulePart& p : e.parts)
        parts.push_back(part_size(p, measure_));
      add_coalescence(parts);
    } else if (e.kind == PopulationEventKind::Breakage) {
      add_breakage(measure_ == SizeMeasure::Count ? static_cast<double>(e.count) : e.volume_m3);
    }
  }
}

namespace {

// The rate of each breakage class, and over all classes.
void set_selection_rates(std::span<const double> breakage_exposure,
                         std::span<const std::uint64_t> breakages, KernelEstimate& r) {
  const std::size_t n = breakage_exposure.size();
  r.selection_rate.assign(n, 0.0);
  r.selection_rate_err.assign(n, 0.0);
  for (std::size_t u = 0; u < n; ++u) {
    if (breakage_exposure[u] > 0.0) {
      r.selection_rate[u] = static_cast<double>(breakages[u]) / breakage_exposure[u];
      r.selection_rate_err[u] = std::sqrt(static_cast<double>(breakages[u])) / breakage_exposure[u];
    }
  }
  double broken = 0.0, exposed = 0.0;
  for (std::size_t u = 0; u < n; ++u) {
    broken += static_cast<double>(breakages[u]);
    exposed += breakage_exposure[u];
  }
  if (exposed > 0.0) {
    r.selection_rate_all = broken / exposed;                // S = sum B_u / sum X_u
    r.selection_rate_all_err = std::sqrt(broken) / exposed; // Poisson: sqrt(B) / X
  }
}

// beta0 of one kernel shape over the class pairs it exposes (upper triangle of n x n), its
// Poisson error and the deviance of the fit.
void fit_shape(std::span<const double> shape_exposure, std::span<const std::uint64_t> coalescences,
               std::size_t n, KernelFit& fit) {
  fit.shape_exposure.assign(n * n, 0.0);
  for (std::size_t u = 0; u < n; ++u) {
    for (std::size_t v = u; v < n; ++v) {
      fit.shape_exposure[u * n + v] = shape_exposure[u * n + v];
      fit.shape_exposure[v * n + u] = shape_exposure[u * n + v];
    }
  }
  double events = 0.0, model = 0.0;
  std::size_t pairs = 0;
  for (std::size_t u = 0; u < n; ++u) {
    for (std::size_t v = u; v < n; ++v) {
      if (shape_exposure[u * n + v] > 0.0) {
        events += static_cast<double>(coalescences[u * n + v]);
        model += shape_exposure[u * n + v];
        ++pairs;
      }
    }
  }
  if (pairs == 0)
    return;
  fit.beta0 = events / model;
  fit.beta0_err = events > 0.0 ? fit.beta0 / std::sqrt(events) : 0.0;
  fit.dof = pairs - 1;
  for (std::size_t u = 0; u < n; ++u) {
    for (std::size_t v = u; v < n; ++v) {
      const double f = shape_exposure[u * n + v];
      if (!(f > 0.0))
        continue;
      const double c = static_cast<double>(coalescences[u * n + v]);
      const double mu = fit.beta0 * f;
      fit.deviance += 2.0 * ((c > 0.0 ? c * std::log(c / mu) : 0.0) - (c - mu));
    }
  }
}

} // namespace

KernelEstimate KernelEstimator::estimate() const {
  const std::size_t n = classes_.count();
  KernelEstimate r;
  r.classes = n;
  r.observed_s = samples_ > 0 ? last_time_s_ - first_time_s_ : 0.0;
  r.exposure_s.assign(n * n, 0.0);
  r.coalescences.assign(n * n, 0);
  r.beta.assign(n * n, 0.0);
  r.beta_err.assign(n * n, 0.0);
  for (std::size_t u = 0; u < n; ++u) {
    for (std::size_t v = u; v < n; ++v) {
      const double e = exposure_[u * n + v];
      const std::uint64_t c = coalescences_[u * n + v];
      for (const std::size_t at : {u * n + v, v * n + u}) {
        r.exposure_s[at] = e;
        r.coalescences[at] = c;
        if (e > 0.0) {
          r.beta[at] = static_cast<double>(c) / e;
          r.beta_err[at] = std::sqrt(static_cast<double>(c)) / e;
        }
      }
    }
  }
  r.breakage_exposure_s = breakage_exposure_;
  r.breakages = breakages_;
  set_selection_rates(breakage_exposure_, breakages_, r);
  r.multiway = multiway_;
  r.outside = outside_;
  for (std::size_t s = 0; s < kernel_shapes.size(); ++s) {
    KernelFit& fit = r.fits[s];
    fit.shape = kernel_shapes[s];
    fit_shape(shape_exposure_[s], coalescences_, n, fit);
  }
  return r;
}

std::optional<KernelShape> KernelEstimate::best_fit() const {
  std::uint64_t events = 0;
  for (std::uint64_t c : coalescences)
    events += c;
  if (events == 0)
    return std::nullopt;
  const KernelFit* best = &fits[0];
  for (const KernelFit& f : fits) {
    if (f.deviance < best->deviance)
      best = &f;
  }
  return best->shape;
}

nlohmann::json to_json(const KernelEstimate& estimate, const SizeClasses& classes) {
  nlohmann::json j;
  std::vector<double> edges;
  for (std::size_t k = 0; k <= classes.count(); ++k)
    edges.push_back(classes.edge(k));
  j["class_edges"] = edges;
  j["last_class_open"] = true;
  j["observed_s"] = estimate.observed_s;
  const std::size_t n = estimate.classes;
  const auto matrix = [n](const auto& flat) {
    nlohmann::json rows = nlohmann::json::array();
    for (std::size_t u = 0; u < n; ++u)
      rows.push_back(std::vector(flat.begin() + static_cast<std::ptrdiff_t>(u * n),
                                 flat.begin() + static_cast<std::ptrdiff_t>((u + 1) * n)));
    return rows;
  };
  j["exposure_pair_s"] = matrix(estimate.exposure_s);
  j["coalescences"] = matrix(estimate.coalescences);
  j["beta_per_pair_s"] = matrix(estimate.beta);
  j["beta_err_per_pair_s"] = matrix(estimate.beta_err);
  j["breakage_exposure_s"] = estimate.breakage_exposure_s;
  j["breakages"] = estimate.breakages;
  j["selection_rate_per_s"] = estimate.selection_rate;
  j["selection_rate_err_per_s"] = estimate.selection_rate_err;
  j["selection_rate_all_per_s"] = estimate.selection_rate_all;
  j["selection_rate_all_err_per_s"] = estimate.selection_rate_all_err;
  j["multiway_coalescences"] = estimate.multiway;
  j["events_below_classes"] = estimate.outside;
  nlohmann::json fits = nlohmann::json::object();
  for (const KernelFit& f : estimate.fits) {
    fits[std::string(to_string(f.shape))] = {{"beta0", f.beta0},
                                             {"beta0_err", f.beta0_err},
                                             {"deviance", f.deviance},
                                             {"dof", f.dof},
                                             {"shape_exposure_pair_s", matrix(f.shape_exposure)}};
  }
  j["fits"] = fits;
  const std::optional<KernelShape> best = estimate.best_fit();
  j["best_fit"] = best ? std::string(to_string(*best)) : std::string();
  return j;
}

} // namespace granudrum
