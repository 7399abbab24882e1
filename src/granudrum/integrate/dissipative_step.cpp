// Pairwise exact dissipative update (SPEC 4). For one pair the relative velocity u along a
// direction obeys m_eff du/dt = m_eff a - gamma u with a the conservative relative
// acceleration, held constant across the step; the exact solution over the kick-damp-kick
// window gives the update below, which is exact for an isolated pair, never gains energy, and
// tends to the right over-damped creep u = m_eff a / gamma when gamma dt / m_eff is large.
#include "granudrum/integrate/dissipative_step.hpp"

#include <algorithm>

namespace granudrum {

namespace {

struct PairKinematics {
  Vec3 vel_rel;   // v_i - v_j (centres)
  Vec3 point_rel; // velocity of i's material point minus j's at the contact point
  Vec3 acc_rel;   // conservative relative acceleration of the centres
  Vec3 point_acc; // same at the contact point
};

PairKinematics kinematics(const DissipativePair& p, const DissipativeState& s) {
  const bool wall = p.j == DissipativePair::wall_partner;
  const Vec3 ci = p.normal * (-p.branch_i); // c_i: centre of i to contact point
  const Vec3 ai = s.force[p.i] * s.inv_mass[p.i];
  const Vec3 alpha_i = s.torque[p.i] * s.inv_inertia[p.i];
  PairKinematics k;
  k.vel_rel = s.velocity[p.i];
  k.point_rel = s.velocity[p.i] + cross(s.angular_velocity[p.i], ci);
  k.acc_rel = ai;
  k.point_acc = ai + cross(alpha_i, ci);
  if (wall) {
    k.vel_rel -= p.wall_velocity;
    k.point_rel -= p.wall_velocity;
    k.acc_rel -= p.wall_acceleration;
    k.point_acc -= p.wall_acceleration;
  } else {
    const Vec3 cj = p.normal * p.branch_j;
    const Vec3 aj = s.force[p.j] * s.inv_mass[p.j];
    const Vec3 alpha_j = s.torque[p.j] * s.inv_inertia[p.j];
    k.vel_rel -= s.velocity[p.j];
    k.point_rel -= s.velocity[p.j] + cross(s.angular_velocity[p.j], cj);
    k.acc_rel -= aj;
    k.point_acc -= aj + cross(alpha_j, cj);
  }
  return k;
}

} // namespace

void dashpot_factors(double gamma_n, double gamma_t, double inv_m, double inv_rot, double dt, double& decay_n,
                     double& psi_n, double& decay_t, double& psi_t) {
  const double z_n = gamma_n * dt * inv_m;             // gamma dt / m_eff
  const double z_t = gamma_t * dt * (inv_m + inv_rot); // gamma dt / m_t
  decay_n = std::exp(-z_n);
  psi_n = dissipative_psi(z_n);
  decay_t = std::exp(-z_t);
  psi_t = dissipative_psi(z_t);
}

void apply_dissipation(std::span<const DissipativePair> pairs, const DissipativeState& s, double dt) {
  for (const DissipativePair& p : pairs) {
    const bool wall = p.j == DissipativePair::wall_partner;
    const double inv_m = s.inv_mass[p.i] + (wall ? 0.0 : s.inv_mass[p.j]);
    const double inv_rot = p.branch_i * p.branch_i * s.inv_inertia[p.i] +
                           (wall ? 0.0 : p.branch_j * p.branch_j * s.inv_inertia[p.j]);
    const PairKinematics k = kinematics(p, s);
    const Vec3& n = p.normal;

    // Normal: contact dashpot and lubrication act on the same relative velocity.
    double normal_impulse = 0.0; // on i along n (N s); contact dashpot part only
    const double gamma_normal = p.gamma_n + p.gamma_lub;
    if (gamma_normal > 0.0) {
      const double m_eff = 1.0 / inv_m;
      const double u = dot(k.vel_rel, n); // separation rate
      const double a = dot(k.acc_rel, n);
      double decay = p.decay_n, psi = p.psi_n;
      if (!p.has_factors || p.gamma_lub > 0.0) {
        const double z = gamma_normal * dt / m_eff; // gamma dt / m_eff
        decay = std::exp(-z);
        psi = dissipative_psi(z);
      }
      const double u_new = u * decay + a * dt * psi;
      const double total = m_eff * (u_new - u);
      double contact_part = total * (p.gamma_n / gamma_normal);
      // The contact force (spring + dashpot) never pulls the pair together (SPEC 2).
      contact_part = std::max(contact_part, -p.elastic_normal * dt);
      normal_impulse = contact_part;
      const double applied = contact_part + total * (p.gamma_lub / gamma_normal);
      s.velocity[p.i] += n * (applied * s.inv_mass[p.i]);
      if (!wall) s.velocity[p.j] -= n * (applied * s.inv_mass[p.j]);
    }

    // Tangential dashpot at the contact point, then Coulomb on the total impulse.
    if (p.gamma_t > 0.0 || norm2(p.spring_force) > 0.0) {
      // The normal update changed only the centres' normal velocities, which do not enter
      // the tangential part, so the kinematics computed above still hold.
      Vec3 impulse{};
      if (p.gamma_t > 0.0) {
        const Vec3 w = k.point_rel - n * dot(k.point_rel, n);
        const Vec3 a_t = k.point_acc - n * dot(k.point_acc, n);
        const double m_t = 1.0 / (inv_m + inv_rot); // tangential effective mass (translation + spin)
        double decay = p.decay_t, psi = p.psi_t;
        if (!p.has_factors) {
          const double z = p.gamma_t * dt / m_t;
          decay = std::exp(-z);
          psi = dissipative_psi(z);
        }
        const Vec3 w_new = w * decay + a_t * (dt * psi);
        impulse = (w_new - w) * m_t;
      }
      const Vec3 spring_impulse = p.spring_force * dt;
      const double normal_total = std::max(0.0, p.elastic_normal * dt + normal_impulse) + p.coulomb_extra * dt;
      const double cap = p.mu * normal_total; // |f_t| <= mu f_n, in impulse form
      const Vec3 total = spring_impulse + impulse;
      const double t2 = norm2(total);
      if (t2 > cap * cap) impulse = total * (cap / std::sqrt(t2)) - spring_impulse;
      const Vec3 ci = n * (-p.branch_i);
      s.velocity[p.i] += impulse * s.inv_mass[p.i];
      s.angular_velocity[p.i] += cross(ci, impulse) * s.inv_inertia[p.i];
      if (!wall) {
        const Vec3 cj = n * p.branch_j;
        s.velocity[p.j] -= impulse * s.inv_mass[p.j];
        s.angular_velocity[p.j] -= cross(cj, impulse) * s.inv_inertia[p.j];
      }
    }
  }
}

void add_explicit_damping(std::span<const DissipativePair> pairs, std::span<const Vec3> velocity,
                          std::span<const Vec3> angular_velocity, std::span<Vec3> force,
                          std::span<Vec3> torque) {
  for (const DissipativePair& p : pairs) {
    const bool wall = p.j == DissipativePair::wall_partner;
    const Vec3& n = p.normal;
    const Vec3 ci = n * (-p.branch_i);
    Vec3 vel_rel = velocity[p.i] - (wall ? p.wall_velocity : velocity[p.j]);
    Vec3 point_rel = velocity[p.i] + cross(angular_velocity[p.i], ci);
    const Vec3 cj = n * p.branch_j;
    if (wall) {
      point_rel -= p.wall_velocity;
    } else {
      point_rel -= velocity[p.j] + cross(angular_velocity[p.j], cj);
    }
    const double u = dot(vel_rel, n);
    const double contact = std::max(-p.gamma_n * u, -p.elastic_normal); // clamp: never pulls
    const double normal = contact - p.gamma_lub * u;
    const Vec3 w = point_rel - n * dot(point_rel, n);
    Vec3 ft = p.spring_force - w * p.gamma_t;
    const double cap = p.mu * (std::max(0.0, p.elastic_normal + contact) + p.coulomb_extra);
    const double f2 = norm2(ft);
    if (f2 > cap * cap) ft *= cap / std::sqrt(f2);
    const Vec3 extra_t = ft - p.spring_force; // the spring is already in the force arrays
    force[p.i] += n * normal + extra_t;
    torque[p.i] += cross(ci, extra_t);
    if (!wall) {
      force[p.j] -= n * normal + extra_t;
      torque[p.j] -= cross(cj, extra_t);
    }
  }
}

} // namespace granudrum
