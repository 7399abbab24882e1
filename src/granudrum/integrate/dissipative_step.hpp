// The stable dissipative step (docs/study.md §4): pairwise updates of the normal dashpot and
// lubrication (exact for an isolated pair) and the implicit tangential spring-dashpot, applied as a
// Gauss-Seidel sweep over the active pairs between the two half-kicks of velocity-Verlet.
// Derivation and limits: docs/models.md.
#pragma once

#include "granudrum/contact/contact_state.hpp"
#include "granudrum/core/vec3.hpp"

#include <cmath>
#include <cstdint>
#include <span>

namespace granudrum {

/// How dissipative pair forces are integrated.
enum class DissipationScheme : std::uint8_t {
  Implicit, ///< pairwise implicit sweep (default, stable for any gamma dt / m_eff)
  Explicit, ///< plain explicit dashpot inside the force, as most DEM codes do (for comparison)
};

/// One active pair as the dissipative step sees it. j == wall_partner marks a wall.
struct DissipativePair {
  static constexpr std::uint32_t wall_partner = 0xffffffffu;
  std::uint32_t i = 0;
  std::uint32_t j = wall_partner;
  Vec3 normal{};               ///< n, from j to i
  double branch_i = 0.0;       ///< |c_i| (m)
  double branch_j = 0.0;       ///< |c_j| (m)
  double elastic_normal = 0.0; ///< f_n^e (N, >= 0): the clamp and the Coulomb cap use it
  double k_n = 0.0;            ///< normal stiffness (N/m) of a touching pair
  double overlap = 0.0;        ///< overlap x (m) of a touching pair at this force evaluation
  /// A contact that ended inside the last step and has just opened: the sweep gives it the
  /// velocity the exact motion had at the end of that step (DissipativePair::history is set).
  bool separating = false;
  double capillary_normal = 0.0; ///< f_c of this pair along n (N, < 0 = attraction)
  double coulomb_extra = 0.0;    ///< extra normal force (N) the Coulomb cap sees (capillary option)
  /// The pair's history while touching (nullptr for a bridge beyond contact): the sweep reads
  /// its tangential spring delta_t (m, grown by this step's drift), rescales it on sliding and
  /// records the contact force there.
  ContactState* history = nullptr;
  /// The rest of that history (with history): the exact step's offsets, the rolling torque and
  /// the recorded contact force.
  ContactSweepState* sweep = nullptr;
  double k_t = 0.0;       ///< implicit scheme: k_t (N/m) of the spring the sweep applies; 0 = none
  Vec3 spring_force{};    ///< explicit scheme: elastic tangential force on i already applied (N)
  double gamma_n = 0.0;   ///< contact normal dashpot (N s/m), 0 when not touching
  double gamma_lub = 0.0; ///< lubrication coefficient 3/2 pi R^2 eta / (gap + d0) (N s/m)
  double gamma_t = 0.0;   ///< tangential dashpot (N s/m), 0 when not touching
  double mu = 0.0;        ///< Coulomb coefficient
  Vec3 wall_velocity{};   ///< velocity of the wall at the contact point (m/s)
  /// Rolling resistance (implicit scheme; models/rolling_resistance.hpp): the rolling stiffness
  /// k_r (N m/rad; 0 = none), the cap arm mu_r R_r (m) and the wall's angular velocity (rad/s),
  /// the partner's spin of a wall contact. The torque lives in sweep->rolling_torque.
  double k_r = 0.0;
  double rolling_arm = 0.0;
  Vec3 wall_angular_velocity{};
  /// The contact dashpot's normal impulse (N s) of the sweep's first half, which runs over the
  /// pairs in reverse order; the second half adds it (apply_dissipation). Scratch of the sweep.
  mutable double first_half_impulse = 0.0;
  /// e^{-z/2} - 1 of that split decay, z = (gamma_n + gamma_lub) dt / m_eff: the forward pass
  /// reuses the first half's factor. Scratch of the sweep.
  mutable double half_decay_m1 = 0.0;
  /// With substeps (SweepSubstep): the contact dashpot's normal impulse (N s) of the substeps so
  /// far, up to the middle one, where it enters the recorded contact force. Scratch of the sweep.
  mutable double substep_impulse = 0.0;
};

/// Where a pass of the sweep sits among the substeps of a step (run.sweep_substeps, an odd
/// count; docs/models.md, "networks"). The step's kick-damp-kick window is cut into `count`
/// windows of h = dt / count with the forces of the step frozen: the normal decay of the
/// network's pairs runs in each, everything else (the exact pair step, the tangential and
/// rolling parts) once, in the middle one, where the bodies have had half the step's kick.
struct SweepSubstep {
  int index = 0; ///< 0 .. count - 1
  int count = 1;
  bool middle() const { return 2 * index + 1 == count; }
  bool after_middle() const { return 2 * index + 1 > count; }
  double length(double dt) const { return dt / count; } // dt / 1 is dt exactly
};

/// The velocity arrays the sweep updates, and what it reads of the loads.
struct DissipativeState {
  std::span<Vec3> velocity;
  std::span<Vec3> angular_velocity;
  std::span<const double> inv_mass;
  std::span<const double> inv_inertia;
  /// The conservative force on each particle at this step (N: gravity, springs, capillary).
  std::span<const Vec3> force;
  /// The pairs of each particle in the sweep (contacts touching or separating, lubricated bridges
  /// beyond contact): a pair whose two bodies have one each is isolated and takes the exact pair
  /// step (docs/models.md).
  std::span<const std::uint32_t> contact_count;
};

/// psi(z) = (1 - e^-z)/z - (1 + e^-z)/2: the weight of a pair's own conservative acceleration in
/// the exact update of u' = a - (gamma/m) u across the kick-damp-kick window (docs/models.md).
inline double dissipative_psi(double z) {
  if (z < 1e-3)
    return z * z * (-1.0 / 12.0 + z * (1.0 / 24.0 - z / 80.0));
  const double em1 = std::expm1(-z); // e^-z - 1, accurate for small z
  return -em1 / z - 1.0 - 0.5 * em1;
}

/// Applies the dissipative impulses of all pairs to the velocities (implicit scheme).
/// Normal: the pair's relative velocity u (between the half-kicks) decays as u e^-z,
/// z = gamma dt / m_eff; a pair in a contact network without rolling resistance does so in two
/// halves, e^-z/2 with the pairs in reverse order and then e^-z/2 in order (a symmetric
/// composition, second order in dt where one pass in one order is first order: docs/models.md); a
/// bridge beyond contact adds its own capillary pull a = f_c / m_eff as a dt psi(z), so that its
/// lubricated approach is exact. Tangential: backward Euler on the spring and dashpot, J = -dt [k_t
/// (delta + dt w') + gamma_t w'], capped by Coulomb (the spring rescaled on sliding). Every update
/// is a pairwise contraction of the velocities between the half-kicks, which keeps the sweep stable
/// however many contacts a particle has. Rolling resistance, where a pair has it, follows its
/// tangential part (apply_rolling).
void apply_dissipation(std::span<const DissipativePair> pairs, const DissipativeState& state,
                       double dt);
/// The two passes of apply_dissipation, for a list held in parts: the first half of the
/// network's normal decay over `pairs` in reverse order (call it for the parts last to first),
/// then everything else in order (first to last).
/// With substeps the first half's decay is over h = dt / substep.count, its factor computed in
/// the first substep and kept for the others.
void apply_reverse_half_decay(std::span<const DissipativePair> pairs, const DissipativeState& state,
                              double dt, SweepSubstep substep = {});
void apply_forward_sweep(std::span<const DissipativePair> pairs, const DissipativeState& state,
                         double dt, SweepSubstep substep = {});
/// The forward pass of a substep other than the middle one (`substep`): only the normal decay of
/// the network's pairs and of the bridges beyond contact, over h = dt / substep.count, after
/// apply_reverse_half_decay over h.
void apply_forward_normal(std::span<const DissipativePair> pairs, const DissipativeState& state,
                          double dt, SweepSubstep substep);

/// The rolling part of one touching pair (p.k_r > 0, p.history set), after its tangential part:
/// backward Euler on the rolling spring and the relative spin of the two bodies,
/// M_r' = M_r - k_r dt omega_r', I_eff (omega_r' - omega_r) = M_r' dt (omega_r = omega_i -
/// omega_j in the tangent plane, 1/I_eff = 1/I_i + 1/I_j, or 1/I_i on a wall), so
/// L = dt (M_r - k_r dt omega_r) / (1 + k_r dt^2 / I_eff); then the cap
/// |L| <= mu_r R_r `normal_impulse` (N s: the normal impulse of the step the Coulomb cap sees),
/// +L on i and -L on j, and the history keeps M_r' = L / dt.
void apply_rolling(const DissipativePair& p, const DissipativeState& state, double dt,
                   double normal_impulse);

/// Explicit dashpot forces f = -gamma u for each pair, added to the force and torque arrays
/// (the normal part clamped so that the contact never pulls, the total tangential force capped
/// by Coulomb): what LAMMPS and LIGGGHTS do, kept to show where it diverges.
void add_explicit_damping(std::span<const DissipativePair> pairs, std::span<const Vec3> velocity,
                          std::span<const Vec3> angular_velocity, std::span<Vec3> force,
                          std::span<Vec3> torque);

} // namespace granudrum
