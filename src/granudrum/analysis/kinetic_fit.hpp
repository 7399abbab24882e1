// Kinetic model of granule growth (docs/study.md §7): the model curves N_g, N_g+, N_g- against the
// number of drum rotations, and its least-squares fit for k+ and k- with N_w known.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include <cstddef>
#include <string>
#include <vector>

namespace granudrum {

/// The measured series of one run, one entry per sample in time order, all four vectors of the
/// same length. N_r counts from the wetting; the counts may carry any offset (only their changes
/// between samples enter the fit).
struct KineticData {
  std::vector<double> rotations;    ///< N_r, drum rotations at the sample (>= 0, in time order)
  std::vector<double> granule_size; ///< N_g, wet particles in the granule (0 <= N_g <= N_w)
  std::vector<double> accreted;     ///< N_g+, cumulative free wet particles that joined
  std::vector<double> eroded;       ///< N_g-, cumulative members that left
  double n_wet = 0.0;               ///< N_w, all wet particles (granule included), > 0
};

/// Result of fit_kinetic_model. Every number is finite: a fit that cannot be made (or whose
/// parameters the data do not determine) has converged = false, a message saying why, and the
/// best values it found (zeros where there are none); standard errors that do not exist are 0.
struct KineticFit {
  double k_plus = 0.0;           ///< accretion rate k+ (particles per rotation), > 0
  double k_minus = 0.0;          ///< erosion rate k- (particles per rotation), >= 0
  double k_plus_err = 0.0;       ///< standard error of k+ (see fit_kinetic_model)
  double k_minus_err = 0.0;      ///< standard error of k-
  double r2_size = 0.0;          ///< coefficient of determination of N_g, from the start on
  double r2_accreted = 0.0;      ///< of N_g+
  double r2_eroded = 0.0;        ///< of N_g-
  double asymptote = 0.0;        ///< N_w (1 - k-/k+), the granule size for N_r -> infinity
  bool granule_survives = false; ///< k+ > k-: the asymptote is positive
  std::size_t points = 0;        ///< samples used: the start and those after it
  /// The sample the fit starts from (the first with N_r > 0): its N_r, N_g, N_g+ and N_g-. The
  /// fitted curves are the model's from there: N_g = kinetic_granule_size(N_r - start_rotations,
  /// k+, k-, N_w, start_size), N_g+ = start_accreted + kinetic_accreted(...), N_g- likewise.
  double start_rotations = 0.0;
  double start_size = 0.0;
  double start_accreted = 0.0;
  double start_eroded = 0.0;
  bool converged = false;
  std::string message;
};

/// Model granule size N_g(N_r) = N_g0 + {N_w (1 - k-/k+) - N_g0} (1 - exp(-k+ N_r / N_w)).
/// Evaluated in a form that stays finite and accurate as k+ -> 0 (k_plus >= 0, n_wet > 0).
double kinetic_granule_size(double n_r, double k_plus, double k_minus, double n_wet, double n_g0);

/// Model cumulative accretion N_g+(N_r) = {N_w (1 - k-/k+) - N_g0} (1 - exp(-k+ N_r / N_w))
/// + k- N_r, so that N_g = N_g0 + N_g+ - N_g- (k_plus >= 0, n_wet > 0).
double kinetic_accreted(double n_r, double k_plus, double k_minus, double n_wet, double n_g0);

/// Model cumulative erosion N_g-(N_r) = k- N_r.
double kinetic_eroded(double n_r, double k_minus);

/// Least-squares fit of k+ > 0 and k- >= 0 to the changes of N_g+ and N_g- between samples,
/// each compared with the model's change from the granule size N_g at the sample before; the fit
/// starts at the first sample with N_r > 0 (the counts at N_r = 0 are the wetting's bookkeeping).
/// The standard errors come from the scatter of those changes (a sandwich estimate, robust to
/// unequal and short-range correlated scatter), not from an assumed noise. docs/outputs.md
/// (fit.json) and the .cpp give the method. Throws Error when the vectors differ in length, a
/// value is not finite, a rotation count is negative or falls from one sample to the next, N_g
/// is outside [0, N_w] or N_w <= 0; every other difficulty (too few points, constant data,
/// k+ -> 0, k+ too large to resolve) gives converged = false and a message.
KineticFit fit_kinetic_model(const KineticData& data);

/// All fields of the fit under the names of its members.
nlohmann::json to_json(const KineticFit& fit);

} // namespace granudrum
