// StabilityReport: the stability figures of a run (docs/study.md §4) — omega dt of the stiffest
// normal, tangential and rolling springs, gamma dt / m_eff of the stiffest dashpots — and the
// time-step choice.
#pragma once

#include <string>
#include <vector>

namespace granudrum {

struct SpringDashpot {
  double k_n = 0.0, k_t = 0.0, gamma_n = 0.0, gamma_t = 0.0;
  bool rolling = false; ///< rolling resistance on (its spring k_t R_r^2 is then reported)
};

struct StabilityInputs {
  double dt = 0.0;
  double min_mass = 0.0;   ///< kg, the lightest particle
  double min_radius = 0.0; ///< m
  SpringDashpot particle;  ///< particle-particle law
  SpringDashpot wall;      ///< particle-wall law
  bool has_walls = true;
  /// The tangential springs are integrated implicitly by the dissipative step (the default
  /// scheme): they are reported but have no Verlet limit.
  bool implicit_tangential = true;
  /// Extra entries (lubrication, capillary) added by the liquid model.
  double lubrication_gamma_max = 0.0;   ///< N s/m, largest lubrication coefficient (in contact)
  double capillary_stiffness_max = 0.0; ///< N/m, largest |d f_c / d gap|
};

struct StabilityEntry {
  std::string name;    ///< e.g. "normal spring (particle-particle)"
  std::string measure; ///< "omega dt" or "gamma dt/m_eff"
  double value = 0.0;
  double limit = 0.0;        ///< 2 for conservative springs under velocity-Verlet; 0 = no limit
  bool conservative = false; ///< a spring (omega dt), not a dashpot
  bool implicit = false;     ///< a spring integrated implicitly: no Verlet limit
};

struct StabilityReport {
  double dt = 0.0;
  std::vector<StabilityEntry> entries;
  /// Largest omega dt over the springs under velocity-Verlet (the implicit ones excluded).
  double max_omega_dt() const;
  /// Largest gamma dt / m_eff over the dashpots.
  double max_damping_dt() const;
  /// True when every conservative spring is within the Verlet limit omega dt < 2.
  bool stable() const;
  /// Human-readable table, one line per entry, for the start of every run.
  std::string to_string() const;
  /// Throws Error naming the offending spring and the largest admissible dt.
  void require_stable() const;
};

StabilityReport stability_report(const StabilityInputs& in);

/// dt = safety * 2 / omega_max of the stiffest conservative spring (dt = "auto").
double auto_time_step(StabilityInputs in, double safety);

} // namespace granudrum
