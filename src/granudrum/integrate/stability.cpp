// Stability figures of the stiffest pairs: two of the lightest particles (and one on a wall).
#include "granudrum/integrate/stability.hpp"

#include "granudrum/core/error.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>

namespace granudrum {

namespace {
// For solid spheres (I = 2/5 m R^2) the tangential motion of the contact point responds to an
// impulse with 1/m_t = sum over the bodies of (1/m + R^2/I) = 3.5/m per body.
constexpr double tangential_mass_factor = 3.5;
// The rolling spring k_r = k_t R_r^2 on the relative spin, omega^2 = k_r / I_eff: for two equal
// spheres R_r = R/2 and 1/I_eff = 2/I = 5/(m R^2), so omega^2 = 1.25 k_t/m; on a wall R_r = R
// and 1/I = 2.5/(m R^2), so omega^2 = 2.5 k_t/m (models/rolling_resistance.hpp).
constexpr double rolling_pair_factor = 1.25, rolling_wall_factor = 2.5;
} // namespace

StabilityReport stability_report(const StabilityInputs& in) {
  if (!(in.dt > 0.0) || !(in.min_mass > 0.0))
    throw Error("stability report needs dt > 0 and particles");
  StabilityReport r;
  r.dt = in.dt;
  const double m = in.min_mass;
  const auto add = [&](std::string name, double k_or_gamma, double inv_mass_eff, bool spring,
                       bool implicit = false) {
    StabilityEntry e;
    e.name = std::move(name);
    e.conservative = spring;
    e.implicit = implicit;
    if (spring) {
      e.measure = "omega dt";
      e.value = std::sqrt(k_or_gamma * inv_mass_eff) * in.dt; // omega = sqrt(k / m_eff)
      e.limit = implicit ? 0.0 : 2.0;
    } else {
      e.measure = "gamma dt/m_eff";
      e.value = k_or_gamma * inv_mass_eff * in.dt;
    }
    r.entries.push_back(std::move(e));
  };
  const double inv_pair = 2.0 / m, inv_wall = 1.0 / m;
  const double inv_pair_t = tangential_mass_factor * inv_pair;
  const double inv_wall_t = tangential_mass_factor * inv_wall;
  add("normal spring k_n (particle-particle)", in.particle.k_n, inv_pair, true);
  const bool it = in.implicit_tangential;
  add("tangential spring k_t (particle-particle)", in.particle.k_t, inv_pair_t, true, it);
  add("normal dashpot gamma_n (particle-particle)", in.particle.gamma_n, inv_pair, false);
  add("tangential dashpot gamma_t (particle-particle)", in.particle.gamma_t, inv_pair_t, false);
  if (in.particle.rolling) // always implicit: the rolling spring is in the dissipative step
    add("rolling spring k_t R_r^2 (particle-particle)", in.particle.k_t, rolling_pair_factor / m,
        true, true);
  if (in.has_walls) {
    add("normal spring k_n (particle-wall)", in.wall.k_n, inv_wall, true);
    add("tangential spring k_t (particle-wall)", in.wall.k_t, inv_wall_t, true, it);
    add("normal dashpot gamma_n (particle-wall)", in.wall.gamma_n, inv_wall, false);
    add("tangential dashpot gamma_t (particle-wall)", in.wall.gamma_t, inv_wall_t, false);
    if (in.wall.rolling)
      add("rolling spring k_t R_r^2 (particle-wall)", in.wall.k_t, rolling_wall_factor / m, true,
          true);
  }
  if (in.lubrication_gamma_max > 0.0)
    add("lubrication in contact (wet pair)", in.lubrication_gamma_max, inv_pair, false);
  if (in.capillary_stiffness_max > 0.0)
    add("capillary force gradient (wet pair)", in.capillary_stiffness_max, inv_pair, true);
  return r;
}

double StabilityReport::max_omega_dt() const {
  double v = 0.0;
  for (const auto& e : entries) {
    if (e.conservative && !e.implicit)
      v = std::max(v, e.value);
  }
  return v;
}

double StabilityReport::max_damping_dt() const {
  double v = 0.0;
  for (const auto& e : entries) {
    if (!e.conservative)
      v = std::max(v, e.value);
  }
  return v;
}

bool StabilityReport::stable() const {
  return max_omega_dt() < 2.0;
}

std::string StabilityReport::to_string() const {
  std::string s = fmt::format("stability at dt = {:.4g} s:\n", dt);
  for (const auto& e : entries) {
    const char* note = "";
    if (e.implicit) {
      note = "  (implicit: no Verlet limit)";
    } else if (e.conservative) {
      note = e.value < e.limit ? "  (Verlet limit 2)" : "  BEYOND THE VERLET LIMIT 2";
    } else if (e.value >= 2.0) {
      note = "  (an explicit dashpot would diverge; the implicit step is stable)";
    }
    s += fmt::format("  {:<48} {:>15} = {:8.4g}{}\n", e.name, e.measure, e.value, note);
  }
  return s;
}

void StabilityReport::require_stable() const {
  for (const auto& e : entries) {
    if (e.conservative && !e.implicit && !(e.value < e.limit)) {
      throw Error(fmt::format(
          "unstable time step: {} has omega dt = {:.4g} >= 2, the velocity-Verlet limit. "
          "Use dt < {:.4g} s (run.dt_s), or dt = \"auto\", or a softer spring.",
          e.name, e.value, dt * e.limit / e.value));
    }
  }
}

double auto_time_step(StabilityInputs in, double safety) {
  if (!(safety > 0.0 && safety < 1.0))
    throw Error(fmt::format("dt safety fraction {} must be in (0, 1)", safety));
  in.dt = 1.0;
  const StabilityReport r = stability_report(in);
  const double omega = r.max_omega_dt(); // at dt = 1 this is omega itself
  if (!(omega > 0.0))
    throw Error("cannot choose dt automatically: no spring is stiffer than zero");
  return safety * 2.0 / omega;
}

} // namespace granudrum
