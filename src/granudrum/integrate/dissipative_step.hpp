// The stable dissipative step (SPEC 4): pairwise exact updates of the normal and tangential
// dashpots and the lubrication force, applied as a Gauss-Seidel sweep over the active pairs
// between the two half-kicks of velocity-Verlet. Derivation and limits: docs/models.md.
#pragma once

#include "granudrum/core/vec3.hpp"

#include <cmath>
#include <cstdint>
#include <span>

namespace granudrum {

/// How dissipative pair forces are integrated.
enum class DissipationScheme : std::uint8_t {
  Exact,    ///< pairwise exact exponential update (default, stable for any gamma dt / m_eff)
  Explicit, ///< plain explicit dashpot inside the force, as most DEM codes do (for comparison)
};

/// One active pair as the dissipative step sees it. j == wall_partner marks a wall.
struct DissipativePair {
  static constexpr std::uint32_t wall_partner = 0xffffffffu;
  std::uint32_t i = 0;
  std::uint32_t j = wall_partner;
  Vec3 normal{};                 ///< n, from j to i
  double branch_i = 0.0;         ///< |c_i| (m)
  double branch_j = 0.0;         ///< |c_j| (m)
  double elastic_normal = 0.0;   ///< f_n^e (N, >= 0): the clamp and the Coulomb cap use it
  double coulomb_extra = 0.0;    ///< extra normal force (N) the Coulomb cap sees (capillary option)
  Vec3 spring_force{};           ///< elastic tangential force on i (N)
  double gamma_n = 0.0;          ///< contact normal dashpot (N s/m), 0 when not touching
  double gamma_lub = 0.0;        ///< lubrication coefficient 3/2 pi R^2 eta / (gap + d0) (N s/m)
  double gamma_t = 0.0;          ///< tangential dashpot (N s/m), 0 when not touching
  double mu = 0.0;               ///< Coulomb coefficient
  /// Precomputed e^-z and psi(z) of the contact dashpots (valid when has_factors; the normal
  /// ones only when gamma_lub == 0, since lubrication changes with the gap).
  double decay_n = 0.0, psi_n = 0.0, decay_t = 0.0, psi_t = 0.0;
  bool has_factors = false;
  Vec3 wall_velocity{};          ///< velocity of the wall at the contact point (m/s)
  Vec3 wall_acceleration{};      ///< acceleration of the wall at the contact point (m/s^2)
};

/// The velocity arrays the sweep updates and the conservative loads that drive each pair.
struct DissipativeState {
  std::span<Vec3> velocity;
  std::span<Vec3> angular_velocity;
  std::span<const Vec3> force;  ///< conservative force at the current positions (N)
  std::span<const Vec3> torque; ///< conservative torque (N m)
  std::span<const double> inv_mass;
  std::span<const double> inv_inertia;
};

/// psi(z) = (1 - e^-z)/z - (1 + e^-z)/2: the weight of the conservative acceleration in the
/// exact update of u' = a - (gamma/m) u across the kick-damp-kick window (docs/models.md).
inline double dissipative_psi(double z) {
  if (z < 1e-3) return z * z * (-1.0 / 12.0 + z * (1.0 / 24.0 - z / 80.0));
  const double em1 = std::expm1(-z); // e^-z - 1, accurate for small z
  return -em1 / z - 1.0 - 0.5 * em1;
}

/// e^-z and psi(z) of the contact dashpots of a pair with inverse masses inv_m (sum) and
/// inverse tangential inertia inv_rot (sum of |c|^2 / I), for caching in the pair history.
void dashpot_factors(double gamma_n, double gamma_t, double inv_m, double inv_rot, double dt, double& decay_n,
                     double& psi_n, double& decay_t, double& psi_t);

/// Applies the dissipative impulses of all pairs, in order, to the velocities (exact scheme).
void apply_dissipation(std::span<const DissipativePair> pairs, const DissipativeState& state, double dt);

/// Explicit dashpot forces f = -gamma u for each pair, added to the force and torque arrays
/// (the normal part clamped so that the contact never pulls, the total tangential force capped
/// by Coulomb): what LAMMPS and LIGGGHTS do, kept to show where it diverges.
void add_explicit_damping(std::span<const DissipativePair> pairs, std::span<const Vec3> velocity,
                          std::span<const Vec3> angular_velocity, std::span<Vec3> force,
                          std::span<Vec3> torque);

} // namespace granudrum
