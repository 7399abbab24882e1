// Granule size distributions in logarithmic classes, and the rates a population balance model
// needs measured from the granules and events of GranulePopulation: the aggregation kernel
// beta(u, v) per class pair, its fits to the constant, sum and EKE kernels, and the breakage
// selection rate S(u) per class (docs/population.md).
#pragma once

#include "granudrum/analysis/granule_population.hpp"

#include <nlohmann/json_fwd.hpp>

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

namespace granudrum {

/// Logarithmic size classes: class k holds sizes in [lower r^k, lower r^(k+1)) for k < count - 1;
/// the last class is open above. Sizes below `lower` are in no class.
class SizeClasses {
public:
  /// lower > 0 and finite, ratio > 1 and finite, 1 <= count <= 1000: an Error otherwise.
  SizeClasses(double lower, double ratio, std::size_t count);
  std::optional<std::size_t> class_of(double size) const;
  /// Lower edge of class k (k <= count: edge(count) is the top of the last closed class).
  double edge(std::size_t k) const;
  double lower() const { return lower_; }
  double ratio() const { return ratio_; }
  std::size_t count() const { return count_; }

private:
  double lower_;
  double ratio_;
  std::size_t count_;
};

/// What a granule's size is measured in.
enum class SizeMeasure : std::uint8_t {
  Count,  ///< particles
  Volume, ///< solid volume, m^3
};

double granule_size(const Granule& g, SizeMeasure measure);
double part_size(const GranulePart& p, SizeMeasure measure);

/// The size distribution of one sample.
struct GranuleSizeDistribution {
  std::vector<std::size_t> number; ///< granules per class
  std::vector<double> volume_m3;   ///< solid volume per class
  std::size_t below = 0;           ///< granules smaller than the first class
  std::size_t granules = 0;        ///< all granules
  double volume_total_m3 = 0.0;    ///< of all granules
  /// Volume-weighted percentiles of the equivalent-sphere diameter d = (6 V / pi)^(1/3): d_p is
  /// the diameter of the smallest granule such that the granules up to it hold at least the
  /// fraction p of the granule volume (0 without granules).
  double d10_m = 0.0;
  double d50_m = 0.0;
  double d90_m = 0.0;
};

/// The granules' distribution over the classes, sized by `measure`.
GranuleSizeDistribution size_distribution(std::span<const Granule> granules,
                                          const SizeClasses& classes, SizeMeasure measure);

/// Shapes f(u, v) of the kernels fitted as beta(u, v) = beta0 f(u, v).
enum class KernelShape : std::uint8_t {
  Constant,      ///< 1 (Smoluchowski 1917)
  Sum,           ///< u + v (Golovin 1963)
  Equipartition, ///< (u^1/3 + v^1/3)^2 (1/u + 1/v)^1/2, equipartition of kinetic energy (Hounslow
                 ///< 1998)
};
inline constexpr std::array<KernelShape, 3> kernel_shapes = {
    KernelShape::Constant, KernelShape::Sum, KernelShape::Equipartition};
std::string_view to_string(KernelShape shape);
double kernel_shape(KernelShape shape, double u, double v);

/// A one-parameter kernel fitted by Poisson maximum likelihood over the class pairs.
struct KernelFit {
  KernelShape shape = KernelShape::Constant;
  double beta0 = 0.0;     ///< per granule pair per second, per unit of f
  double beta0_err = 0.0; ///< standard error, beta0 / sqrt(events)
  /// Poisson deviance 2 sum [C ln(C / mu) - (C - mu)] over the class pairs with exposure, mu the
  /// fitted count; about dof for a kernel of the right shape, much more for a wrong one.
  double deviance = 0.0;
  std::size_t dof = 0; ///< class pairs with exposure, minus one
  /// F_uv: the integral of the sum of f over the granule pairs of classes u and v (count x count,
  /// row-major, symmetric); the fitted kernel of the class pair is beta0 F_uv / E_uv.
  std::vector<double> shape_exposure;
};

/// What KernelEstimator measured. Matrices are count x count, row-major, symmetric.
struct KernelEstimate {
  std::size_t classes = 0;
  double observed_s = 0.0;                 ///< time from the first to the last sample
  std::vector<double> exposure_s;          ///< E_uv: granule pairs x seconds
  std::vector<std::uint64_t> coalescences; ///< C_uv: binary coalescences
  std::vector<double> beta;     ///< C_uv / E_uv, per pair per second (0 without exposure)
  std::vector<double> beta_err; ///< sqrt(C_uv) / E_uv
  std::vector<double> breakage_exposure_s; ///< X_u: granules x seconds
  std::vector<std::uint64_t> breakages;    ///< B_u: breakages of a parent in class u
  std::vector<double> selection_rate;      ///< S_u = B_u / X_u, per second
  std::vector<double> selection_rate_err;  ///< sqrt(B_u) / X_u
  /// Over all classes: S = sum B_u / sum X_u (per second) and its error sqrt(sum B_u) / sum X_u,
  /// the rate at which a granule of the classes breaks whatever its size.
  double selection_rate_all = 0.0;
  double selection_rate_all_err = 0.0;
  std::uint64_t multiway = 0; ///< coalescences of three or more parts (split into binary ones)
  std::uint64_t outside = 0;  ///< binary coalescences or breakages with a size below the classes
  std::array<KernelFit, 3> fits{}; ///< in the order of kernel_shapes
  /// The fit of the smallest deviance (all three are fitted over the same class pairs, so they
  /// have the same dof); none without a coalescence in the classes, where every fit is 0.
  std::optional<KernelShape> best_fit() const;
};

/// The standard estimator of a population's rates from observed samples (Gantt et al. 2006 for
/// DEM): beta(u, v) = C_uv / E_uv, the binary coalescences between classes u and v over the
/// exposure E_uv = integral of the number of granule pairs (N_u N_v, or N_u (N_u - 1) / 2 for
/// u = v) over the observed time, by the trapezoidal rule between samples; S(u) = B_u / X_u with
/// X_u = integral of N_u. A coalescence of parts p1 >= p2 >= ... counts as the binary events
/// (p1, p2), (p1 + p2, p3), ... The fits of beta0 f(u, v) maximise the Poisson likelihood of the
/// counts C_uv given the model counts beta0 F_uv, F_uv = integral of the sum of f over the
/// granule pairs (computed from each sample's sizes, not from class centres): beta0 = C / F.
class KernelEstimator {
public:
  KernelEstimator(SizeClasses classes, SizeMeasure measure);

  /// A sample: every granule's size at time_s (times increasing; sizes finite and > 0).
  void add_sample(double time_s, std::span<const double> sizes);
  /// A coalescence seen at the last sample: the sizes of its two or more parts.
  void add_coalescence(std::span<const double> part_sizes);
  /// A breakage seen at the last sample: the parent's size at the sample before.
  void add_breakage(double parent_size);
  /// The population's granules and events of its last update, sized by the measure.
  void add(const GranulePopulation& population);

  KernelEstimate estimate() const;
  const SizeClasses& classes() const { return classes_; }
  SizeMeasure measure() const { return measure_; }

private:
  struct Sample {
    std::vector<double> pairs;                    // per class pair
    std::vector<double> granules;                 // per class
    std::array<std::vector<double>, 3> shape_sum; // per kernel, per class pair: sum of f
  };
  Sample measure_sample(std::span<const double> sizes) const;
  void add_binary(double a, double b);

  SizeClasses classes_;
  SizeMeasure measure_;
  std::size_t samples_ = 0;
  double first_time_s_ = 0.0;
  double last_time_s_ = 0.0;
  Sample last_;
  std::vector<double> exposure_;
  std::vector<double> breakage_exposure_;
  std::array<std::vector<double>, 3> shape_exposure_;
  std::vector<std::uint64_t> coalescences_;
  std::vector<std::uint64_t> breakages_;
  std::uint64_t multiway_ = 0;
  std::uint64_t outside_ = 0;
};

/// The estimate with its class edges, in the units of the measure.
nlohmann::json to_json(const KernelEstimate& estimate, const SizeClasses& classes);

} // namespace granudrum
