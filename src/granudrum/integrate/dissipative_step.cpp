// The pairwise dissipative sweep (docs/study.md §4). It acts on the velocities between the two
// half-kicks of the same force, where every pair update is a contraction: the normal dashpot and
// lubrication decay the relative velocity exactly (a bridge beyond contact adds its own
// capillary pull exactly), and the tangential spring and dashpot are integrated by backward
// Euler, so that the stiff rotational modes of a cluster (beyond the Verlet limit at the
// study's dt) are stable, and so is the rolling resistance spring (docs/models.md).
#include "granudrum/integrate/dissipative_step.hpp"

#include "granudrum/integrate/normal_flow.hpp"
#include "granudrum/models/coulomb.hpp"

#include <algorithm>

namespace granudrum {

namespace {

struct PairKinematics {
  Vec3 vel_rel;   // v_i - v_j (centres)
  Vec3 point_rel; // velocity of i's material point minus j's at the contact point
};

PairKinematics kinematics(const DissipativePair& p, const DissipativeState& s) {
  const Vec3 ci = p.normal * (-p.branch_i); // c_i: centre of i to contact point
  PairKinematics k;
  k.vel_rel = s.velocity[p.i];
  k.point_rel = s.velocity[p.i] + cross(s.angular_velocity[p.i], ci);
  if (p.j == DissipativePair::wall_partner) {
    k.vel_rel -= p.wall_velocity;
    k.point_rel -= p.wall_velocity;
  } else {
    const Vec3 cj = p.normal * p.branch_j;
    k.vel_rel -= s.velocity[p.j];
    k.point_rel -= s.velocity[p.j] + cross(s.angular_velocity[p.j], cj);
  }
  return k;
}

// Applies the impulse J (on i, opposite on j) at the contact point.
void apply_point_impulse(const DissipativePair& p, const DissipativeState& s, const Vec3& impulse) {
  const Vec3 ci = p.normal * (-p.branch_i);
  s.velocity[p.i] += impulse * s.inv_mass[p.i];
  s.angular_velocity[p.i] += cross(ci, impulse) * s.inv_inertia[p.i];
  if (p.j != DissipativePair::wall_partner) {
    const Vec3 cj = p.normal * p.branch_j;
    s.velocity[p.j] -= impulse * s.inv_mass[p.j];
    s.angular_velocity[p.j] -= cross(cj, impulse) * s.inv_inertia[p.j];
  }
}

// A bridge beyond contact (no contact force): lubrication decays the relative normal velocity
// exactly, and the bridge's own capillary pull drives the lubricated approach, also exactly
// (it has no static equilibrium; docs/models.md).
void bridge_decay(const DissipativePair& p, const DissipativeState& s, const PairKinematics& k,
                  double inv_m, double dt) {
  if (!(p.gamma_lub > 0.0))
    return;
  const Vec3& n = p.normal;
  const double u = dot(k.vel_rel, n);        // separation rate
  const double z = p.gamma_lub * dt * inv_m; // gamma dt / m_eff
  // Impulse m_eff (u' - u), u' = u e^-z, written without the cancellation of u' - u.
  const double impulse = u * std::expm1(-z) / inv_m + p.capillary_normal * dt * dissipative_psi(z);
  s.velocity[p.i] += n * (impulse * s.inv_mass[p.i]);
  if (p.j != DissipativePair::wall_partner)
    s.velocity[p.j] -= n * (impulse * s.inv_mass[p.j]);
}

// The normal part of a touching pair that shares a body with other contacts: the splitting of
// velocity-Verlet and the exact decay of the dashpot (docs/models.md). Returns the contact's
// normal impulse over the step (N s).
double coupled_normal(const DissipativePair& p, const DissipativeState& s, const PairKinematics& k,
                      double inv_m, double dt) {
  const bool wall = p.j == DissipativePair::wall_partner;
  const Vec3& n = p.normal;
  ContactState& h = *p.history;
  double contact_impulse = 0.0; // on i along n (N s); contact dashpot part only
  const double gamma_normal = p.gamma_n + p.gamma_lub;
  bool clamped = false;
  if (gamma_normal > 0.0) {
    const double u = dot(k.vel_rel, n);         // separation rate
    const double z = gamma_normal * dt * inv_m; // gamma dt / m_eff
    // Impulse m_eff (u' - u), u' = u e^-z, written without the cancellation of u' - u.
    const double total = u * std::expm1(-z) / inv_m;
    // The contact force (spring + dashpot) never pulls the pair together (docs/study.md §2).
    const double dashpot = total * (p.gamma_n / gamma_normal);
    clamped = dashpot < -p.elastic_normal * dt;
    contact_impulse = clamped ? -p.elastic_normal * dt : dashpot;
    const double applied = contact_impulse + total * (p.gamma_lub / gamma_normal);
    s.velocity[p.i] += n * (applied * s.inv_mass[p.i]);
    if (!wall)
      s.velocity[p.j] -= n * (applied * s.inv_mass[p.j]);
  }
  // Integrated, not exactly: should it become an isolated pair, the exact step continues from
  // its positions (no offset kept).
  std::uint8_t flags = h.flags | ContactState::swept;
  flags &= static_cast<std::uint8_t>(~(ContactState::offset_valid | ContactState::clamped));
  if (clamped)
    flags |= ContactState::clamped;
  h.flags = flags;
  h.drift_offset = 0.0;
  return p.elastic_normal * dt + contact_impulse;
}

// The normal part of an isolated (or just separated) pair: its overlap x follows the exact
// clamped spring-dashpot over the step under its load (integrate/normal_flow.hpp), written in the
// drift form of velocity-Verlet (docs/models.md, "The exact pair step"). Returns the contact's
// normal impulse over the step (N s).
double exact_normal(const DissipativePair& p, const DissipativeState& s, const PairKinematics& k,
                    double inv_m, double dt) {
  const bool wall = p.j == DissipativePair::wall_partner;
  const Vec3& n = p.normal;
  ContactState& h = *p.history;
  const double m = 1.0 / inv_m;
  // The load of each body along the approach, shared among the body's contacts (A^w).
  const auto share = [&](std::uint32_t q) {
    return s.inv_mass[q] / static_cast<double>(std::max<std::uint32_t>(1, s.contact_count[q]));
  };
  Vec3 load = s.force[p.i] * share(p.i);
  if (!wall)
    load -= s.force[p.j] * share(p.j);
  const double a_shared = -dot(load, n);
  const double u_kicked = -dot(k.vel_rel, n);               // approach rate between the kicks
  const double drift_rate = u_kicked - 0.5 * a_shared * dt; // the rate the last drift used (s)
  // The load without the pair's own spring (a_L): gravity, capillary, the other contacts' share.
  NormalFlow flow{m, p.k_n, p.gamma_n, p.gamma_lub, a_shared + p.elastic_normal * inv_m};
  double next_rate = 0.0, impulse = 0.0;
  if (p.separating) {
    // The contact opened inside the last step: go on from the exact rate, in free flight.
    next_rate = drift_rate + h.drift_offset + 0.5 * flow.a * dt;
    h.flags &= static_cast<std::uint8_t>(~ContactState::offset_valid);
    h.drift_offset = 0.0;
  } else {
    const OscillatorPropagator over_dt =
        OscillatorPropagator::over(0.5 * (p.gamma_n + p.gamma_lub) * inv_m, p.k_n * inv_m, dt);
    double x = p.overlap, u = 0.0;
    bool fresh = false;
    if ((h.flags & ContactState::offset_valid) != 0) {
      u = drift_rate + h.drift_offset;
    } else if ((h.flags & ContactState::swept) == 0) {
      // A new contact: the last step drifted the pair from x0 = x - s dt at the rate s, after a
      // kick of the load it had there (its own spring included if it overlapped already, at the
      // start of a run). Redo that step exactly, which places the moment of contact inside it.
      const double x0 = p.overlap - drift_rate * dt;
      const double spring0 = x0 > 0.0 ? p.k_n * x0 * inv_m : 0.0;
      const auto last = flow.advance(x0, drift_rate - 0.5 * (flow.a - spring0) * dt, dt, over_dt);
      x = last.x;
      u = last.u;
      fresh = true;
      // The tangential spring grew over the whole drift; the contact lasted only part of it.
      if (x0 < 0.0)
        h.tangential_spring *= std::clamp(last.contact_time / dt, 0.0, 1.0);
    } else if ((h.flags & ContactState::clamped) != 0) {
      u = drift_rate + 0.5 * flow.a * dt; // free motion under the load over the last step
    } else {
      // Pressed over the whole last step: the exact rate follows from the two positions,
      // u = (det s dt + (Phi22 - det) xi) / Phi12 with xi = x - m a_L / k = -m A^w / k.
      const double xi = -a_shared * m / p.k_n;
      u = (over_dt.det * drift_rate * dt + (over_dt.p22 - over_dt.det) * xi) / over_dt.p12;
    }
    const NormalFlow::Outcome next = flow.advance(x, u, dt, over_dt);
    next_rate = (next.x - p.overlap) / dt;
    // The contact force at t_n (spring + dashpot, never pulling) over the step: what the
    // Coulomb cap and the recorded contact force see, as in the coupled splitting.
    impulse = std::max(0.0, p.k_n * x + p.gamma_n * u) * dt;
    std::uint8_t flags = h.flags | ContactState::swept;
    flags &= static_cast<std::uint8_t>(~(ContactState::offset_valid | ContactState::clamped));
    if (next.event || fresh)
      flags |= ContactState::offset_valid;
    if (next.regime == NormalRegime::clamped)
      flags |= ContactState::clamped;
    h.flags = flags;
    h.drift_offset = next.u - next_rate;
  }
  // The impulse on the approach that makes the next drift reach the exact overlap:
  // J = m (s' - s - A^w dt); i moves along -n when the approach grows.
  const double approach_impulse = m * (next_rate - drift_rate - a_shared * dt);
  s.velocity[p.i] -= n * (approach_impulse * s.inv_mass[p.i]);
  if (!wall)
    s.velocity[p.j] += n * (approach_impulse * s.inv_mass[p.j]);
  return impulse;
}

} // namespace

void apply_dissipation(std::span<const DissipativePair> pairs, const DissipativeState& s,
                       double dt) {
  for (const DissipativePair& p : pairs) {
    const bool wall = p.j == DissipativePair::wall_partner;
    const double inv_m = s.inv_mass[p.i] + (wall ? 0.0 : s.inv_mass[p.j]);
    const PairKinematics k = kinematics(p, s);
    const Vec3& n = p.normal;
    if (p.history == nullptr) { // a bridge beyond contact: lubrication and its own pull
      bridge_decay(p, s, k, inv_m, dt);
      continue;
    }
    // A pair whose bodies touch nothing else (a binary collision, a particle on a wall) follows
    // the exact pair step; a pair in a contact network keeps the splitting (docs/models.md).
    const bool isolated =
        p.k_n > 0.0 && s.contact_count[p.i] == 1 && (wall || s.contact_count[p.j] == 1);
    const double contact_impulse = isolated || p.separating ? exact_normal(p, s, k, inv_m, dt)
                                                            : coupled_normal(p, s, k, inv_m, dt);
    if (p.separating)
      continue;

    // Tangential, at the contact point. The normal update changed only the centres' normal
    // velocities, which do not enter the tangential part, so the kinematics above still hold.
    const bool implicit_spring = p.k_t > 0.0;
    if (!implicit_spring && p.gamma_t <= 0.0) {
      p.history->contact_force = n * (contact_impulse / dt);
      continue;
    }
    const double inv_rot = p.branch_i * p.branch_i * s.inv_inertia[p.i] +
                           (wall ? 0.0 : p.branch_j * p.branch_j * s.inv_inertia[p.j]);
    const double inv_mt = inv_m + inv_rot; // 1/m_t: translation + spin of both bodies
    const Vec3 w = k.point_rel - n * dot(k.point_rel, n);
    Vec3 impulse{};
    if (implicit_spring) {
      // Backward Euler: m_t (w' - w) = -dt [k_t (delta + dt w') + gamma_t w'].
      // Solved for J = m_t (w' - w) directly: J = -dt [k_t delta + (k_t dt + gamma_t) w] / (1 +
      // z_eff).
      const Vec3& delta = p.history->tangential_spring; // already in the tangent plane
      const double c = p.k_t * dt + p.gamma_t;
      impulse = (delta * p.k_t + w * c) * (-dt / (1.0 + inv_mt * dt * c));
    } else if (p.gamma_t > 0.0) {
      const double z = p.gamma_t * dt * inv_mt;
      impulse = w * (std::expm1(-z) / inv_mt); // exact decay of the dashpot alone
    }
    // Coulomb on the total tangential impulse (spring + dashpot): |f_t| <= mu f_n.
    const double normal_total = std::max(0.0, contact_impulse) + p.coulomb_extra * dt;
    // Sliding: the spring carries the Coulomb force, f_t = -k_t delta = J / dt.
    if (coulomb_cap(impulse, p.mu * normal_total).sliding && implicit_spring)
      p.history->tangential_spring = impulse * (-1.0 / (p.k_t * dt));
    apply_point_impulse(p, s, impulse);
    if (p.k_r > 0.0) // rolling resistance needs the tangential spring (k_r = k_t R_r^2)
      apply_rolling(p, s, dt, normal_total);
    p.history->contact_force = n * (contact_impulse / dt) + impulse / dt;
  }
}

void apply_rolling(const DissipativePair& p, const DissipativeState& s, double dt,
                   double normal_impulse) {
  const bool wall = p.j == DissipativePair::wall_partner;
  const Vec3& n = p.normal;
  Vec3 spin = s.angular_velocity[p.i] - (wall ? p.wall_angular_velocity : s.angular_velocity[p.j]);
  spin -= n * dot(spin, n); // twisting about n is not rolling
  const double inv_inertia = s.inv_inertia[p.i] + (wall ? 0.0 : s.inv_inertia[p.j]); // 1/I_eff
  const Vec3& torque = p.history->rolling_torque; // in the tangent plane (turned in the force loop)
  // Backward Euler, solved for the angular impulse L = dt M_r' on i.
  Vec3 impulse = (torque - spin * (p.k_r * dt)) * (dt / (1.0 + p.k_r * dt * dt * inv_inertia));
  // |M_r| <= mu_r R_r f_n: once capped the contact rolls with the constant resisting torque.
  coulomb_cap(impulse, p.rolling_arm * normal_impulse);
  p.history->rolling_torque = impulse * (1.0 / dt);
  s.angular_velocity[p.i] += impulse * s.inv_inertia[p.i];
  if (!wall)
    s.angular_velocity[p.j] -= impulse * s.inv_inertia[p.j];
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
    coulomb_cap(ft, p.mu * (std::max(0.0, p.elastic_normal + contact) + p.coulomb_extra));
    const Vec3 extra_t = ft - p.spring_force; // the spring is already in the force arrays
    if (p.history)
      p.history->contact_force = n * (p.elastic_normal + contact) + ft;
    force[p.i] += n * normal + extra_t;
    torque[p.i] += cross(ci, extra_t);
    if (!wall) {
      force[p.j] -= n * normal + extra_t;
      torque[p.j] -= cross(cj, extra_t);
    }
  }
}

} // namespace granudrum
