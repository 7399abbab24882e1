// The pairwise dissipative sweep (docs/study.md §4). It acts on the velocities between the two
// half-kicks of the same force, where every pair update is a contraction: the normal dashpot and
// lubrication decay the relative velocity exactly (a bridge beyond contact adds its own
// capillary pull exactly), and the tangential spring and dashpot are integrated by backward
// Euler, so that the stiff rotational modes of a cluster (beyond the Verlet limit at the
// study's dt) are stable, and so is the rolling resistance spring (docs/models.md).
#include "granudrum/integrate/dissipative_step.hpp"

#include "granudrum/integrate/normal_flow.hpp"
#include "granudrum/integrate/tangential_flow.hpp"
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

// The centres' separation rate u = (v_i - v_j) . n (a wall's velocity at the contact for j): the
// normal part of kinematics().vel_rel, for the passes that need nothing else.
double separation_rate(const DissipativePair& p, const DissipativeState& s) {
  const bool wall = p.j == DissipativePair::wall_partner;
  return dot(s.velocity[p.i] - (wall ? p.wall_velocity : s.velocity[p.j]), p.normal);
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
// `u` is the separation rate.
void bridge_decay(const DissipativePair& p, const DissipativeState& s, double u, double inv_m,
                  double dt) {
  if (!(p.gamma_lub > 0.0))
    return;
  const Vec3& n = p.normal;
  const double z = p.gamma_lub * dt * inv_m; // gamma dt / m_eff
  // Impulse m_eff (u' - u), u' = u e^-z, written without the cancellation of u' - u.
  const double impulse = u * std::expm1(-z) / inv_m + p.capillary_normal * dt * dissipative_psi(z);
  s.velocity[p.i] += n * (impulse * s.inv_mass[p.i]);
  if (p.j != DissipativePair::wall_partner)
    s.velocity[p.j] -= n * (impulse * s.inv_mass[p.j]);
}

// e^{-z} - 1 of a touching pair's normal decay over a part `h` of the step (dt/2 or dt),
// z = (gamma_n + gamma_lub) h / m_eff: the same for both halves of a split decay.
double normal_decay_m1(const DissipativePair& p, double inv_m, double h) {
  return std::expm1(-(p.gamma_n + p.gamma_lub) * h * inv_m);
}

// The normal decay over a part `h` of the step (dt/2 or dt) of a touching pair that shares a
// body with other contacts, from its separation rate `u` (between the half-kicks): the splitting
// of velocity-Verlet and the exact decay of the dashpot, u -> u e^{-z} (`decay_m1` = e^{-z} - 1,
// normal_decay_m1; docs/models.md). Returns the contact dashpot's impulse on i along n (N s),
// clamped so that over h the contact never pulls; `clamped` says whether it acted.
double coupled_normal_part(const DissipativePair& p, const DissipativeState& s, double u,
                           double inv_m, double decay_m1, double h, bool& clamped) {
  clamped = false;
  const double gamma_normal = p.gamma_n + p.gamma_lub;
  if (!(gamma_normal > 0.0))
    return 0.0;
  const bool wall = p.j == DissipativePair::wall_partner;
  const Vec3& n = p.normal;
  // Impulse m_eff (u' - u), u' = u e^-z, written without the cancellation of u' - u.
  const double total = u * decay_m1 / inv_m;
  // The contact force (spring + dashpot) never pulls the pair together (docs/study.md §2).
  const double dashpot = total * (p.gamma_n / gamma_normal);
  clamped = dashpot < -p.elastic_normal * h;
  const double contact_impulse = clamped ? -p.elastic_normal * h : dashpot;
  const double applied = contact_impulse + total * (p.gamma_lub / gamma_normal);
  s.velocity[p.i] += n * (applied * s.inv_mass[p.i]);
  if (!wall)
    s.velocity[p.j] -= n * (applied * s.inv_mass[p.j]);
  return contact_impulse;
}

// Whether a network pair's normal decay is split into two halves, the first swept in reverse
// order (apply_reverse_half_decay). Not with rolling resistance: a squeezed cluster with rolling
// springs on its wall contacts then keeps an undamped mode at rest (docs/models.md).
bool splits_normal_decay(const DissipativePair& p) {
  return !(p.k_r > 0.0);
}

// The normal impulses (N s) of a network contact over the step: what the Coulomb cap sees, and
// what the contact force records.
struct NetworkNormal {
  double cap = 0.0;
  double recorded = 0.0;
};

// The normal decay of a touching pair in a contact network over one substep of h (dt without
// substeps): the whole decay, or its second half after the first, which the reverse sweep left
// in p.first_half_impulse (with its factor in p.half_decay_m1). Returns the contact dashpot's
// impulse over h (N s).
double coupled_normal_decay(const DissipativePair& p, const DissipativeState& s, double u,
                            double inv_m, double h) {
  ContactState& hist = *p.history;
  bool clamped = false;
  const double contact_impulse =
      splits_normal_decay(p)
          ? p.first_half_impulse +
                coupled_normal_part(p, s, u, inv_m, p.half_decay_m1, 0.5 * h, clamped)
          : coupled_normal_part(p, s, u, inv_m, normal_decay_m1(p, inv_m, h), h, clamped);
  // Integrated, not exactly: should it become an isolated pair, the exact step continues from
  // its positions (no offset kept).
  std::uint8_t flags = hist.flags | ContactState::swept;
  flags &= static_cast<std::uint8_t>(~(ContactState::offset_valid | ContactState::clamped |
                                       ContactState::tangential_offset_valid));
  if (clamped) // the step (its last substep) ended clamped
    flags |= ContactState::clamped;
  hist.flags = flags;
  p.sweep->drift_offset = 0.0;
  return contact_impulse;
}

// The normal part of a network contact in the middle (or only) pass of the step: its decay over
// h, and the step's normal impulse. With substeps the cap takes the middle substep's dashpot
// impulse for every substep (the midpoint rule: the later ones are not known yet) and the record
// those so far (the later ones add theirs, apply_forward_normal).
NetworkNormal coupled_normal(const DissipativePair& p, const DissipativeState& s,
                             const PairKinematics& k, double inv_m, double dt, SweepSubstep sub) {
  const double u = dot(k.vel_rel, p.normal); // separation rate
  const double contact_impulse = coupled_normal_decay(p, s, u, inv_m, sub.length(dt));
  const double elastic = p.elastic_normal * dt;
  if (sub.count == 1)
    return {elastic + contact_impulse, elastic + contact_impulse};
  p.substep_impulse += contact_impulse;
  return {elastic + sub.count * contact_impulse, elastic + p.substep_impulse};
}

// The tangential part of an isolated contact for the exact pair step: its flow, the velocity the
// sweep found at the contact point (w_k, between the half-kicks) and what the step gave.
struct ExactTangential {
  TangentialFlow flow;
  Vec3 kicked{};
  TangentialFlow::State state{}; // at t_n on entry (set by exact_normal for a new contact)
  TangentialFlow::Segment step{};
  /// Extra normal force the Coulomb cap sees while the contact is pressed (N; capillary option).
  double coulomb_extra = 0.0;
  /// Segments a step may still take (advance_segment): a bound on the work of a step whatever
  /// its changes, ample for the few changes of a collision (each located in change_halvings).
  int segments_left = 0;
};

// How finely the exact pair step locates a change of the tangential contact inside a step (it
// starts or stops sliding): halving the stretch that holds it, down to 1/2^10 of the normal
// regime's stretch, so that the first-order error of placing it at a segment's end is below
// 1e-3 of a step (docs/models.md). Only segments with a change are halved; the normal regime's
// changes are the ends of its stretches, located by the normal flow.
constexpr int change_halvings = 10;

// The tangential contact over a segment of h (s) in which the normal motion stays in `regime`,
// from (x0, u0) to (x1, u1), with the sticking propagator `stick` over h: sticking exactly or
// sliding on the cap throughout, or, where it changes between the two, halved (`depth` halvings
// so far). Apart or clamped, the contact exerts nothing: the contact point moves freely under
// the load and the spring is gone (a cap of zero).
void tangential_segment(const NormalFlow& flow, NormalRegime regime, double h, double x0, double u0,
                        double x1, double u1, const OscillatorPropagator& stick, ExactTangential& t,
                        int depth) {
  const TangentialFlow& tf = t.flow;
  if (regime != NormalRegime::pressed) {
    TangentialFlow::State& st = t.state;
    t.step.displacement += st.velocity * h + tf.a * (0.5 * h * h);
    t.step.sliding = t.step.sliding || norm2(st.spring) > 0.0;
    st.velocity += tf.a * h;
    st.spring = {};
    return;
  }
  const double extra = t.coulomb_extra;
  const double normal_impulse = flow.pressed_impulse(x0, u0, x1, u1, h) + extra * h;
  const double cap_start = tf.mu * (std::max(0.0, flow.k * x0 + flow.gamma_c * u0) + extra);
  // Sliding at the start: the sticking force at or beyond the cap (a spring just rescaled onto
  // it counts as sliding, to 1e-9 of the cap, so that steady sliding is one segment).
  const double margin = 1.0 - 1e-9;
  const bool stuck_start = norm2(tf.stick_force(t.state)) < cap_start * cap_start * margin * margin;
  TangentialFlow::State trial = t.state;
  const double cap_force_end = std::max(0.0, flow.k * x1 + flow.gamma_c * u1) + extra;
  const TangentialFlow::Segment one = tf.advance(trial, h, normal_impulse, cap_force_end, stick);
  const bool steady =
      one.sliding ? !stuck_start && dot(trial.velocity, t.state.velocity) > 0.0 : stuck_start;
  if (!steady && depth < change_halvings && t.segments_left > 0) {
    const double half = 0.5 * h;
    double xm = 0.0, um = 0.0;
    flow.state_in(regime, x0, u0, half, xm, um);
    const OscillatorPropagator stick_half = tf.stick_over(half);
    tangential_segment(flow, regime, half, x0, u0, xm, um, stick_half, t, depth + 1);
    tangential_segment(flow, regime, half, xm, um, x1, u1, stick_half, t, depth + 1);
    return;
  }
  --t.segments_left;
  t.state = trial;
  t.step.impulse += one.impulse;
  t.step.displacement += one.displacement;
  t.step.sliding = t.step.sliding || one.sliding;
}

// The normal motion (exact, NormalFlow::advance) and the tangential one of an isolated contact
// over h (s) from (x, u) and t.state: the tangential contact follows each stretch of one normal
// regime (tangential_segment).
NormalFlow::Outcome advance_contact(const NormalFlow& flow, double x, double u, double h,
                                    const OscillatorPropagator& over_h, ExactTangential& t) {
  NormalFlow::Pieces pieces;
  const NormalFlow::Outcome whole = flow.advance(x, u, h, over_h, &pieces);
  t.step = {};
  t.segments_left = 8 * change_halvings;
  for (int k = 0; k < pieces.count; ++k) {
    const NormalFlow::Piece& piece = pieces.piece[k];
    const OscillatorPropagator stick = piece.regime == NormalRegime::pressed
                                           ? t.flow.stick_over(piece.duration)
                                           : OscillatorPropagator{};
    tangential_segment(flow, piece.regime, piece.duration, piece.x0, piece.u0, piece.x1, piece.u1,
                       stick, t, 0);
  }
  return whole;
}

// What exact_normal knows of a pair's approach when it starts: the rate the last drift used (s,
// m/s), the relative acceleration of the force arrays along the approach (A^w, m/s^2), 1/m_eff
// and the step (s).
struct Approach {
  double drift_rate = 0.0;
  double a_shared = 0.0;
  double inv_m = 0.0;
  double dt = 0.0;
};

// The exact overlap and rate (x, u) at t_n of a touching contact, and whether it is new.
struct ExactStart {
  double x = 0.0, u = 0.0;
  bool fresh = false;
};

// The exact state at t_n of a touching pair, from what its history says of the last step
// (docs/models.md, "The exact pair step", item 2): the kept offset after a regime change, the
// redone step of a new contact, free motion when clamped, or the two positions when pressed.
ExactStart exact_start(const DissipativePair& p, const NormalFlow& flow, const Approach& a,
                       const OscillatorPropagator& over_dt, ExactTangential* tangential) {
  ContactState& h = *p.history;
  const ContactSweepState& e = *p.sweep;
  const double drift_rate = a.drift_rate, dt = a.dt;
  ExactStart start{p.overlap, 0.0, false};
  if ((h.flags & ContactState::offset_valid) != 0) {
    start.u = drift_rate + e.drift_offset;
  } else if ((h.flags & ContactState::swept) == 0) {
    // A new contact: the last step drifted the pair from x0 = x - s dt at the rate s, after a
    // kick of the load it had there (its own spring included if it overlapped already, at the
    // start of a run). Redo that step exactly, which places the moment of contact inside it.
    const double x0 = p.overlap - drift_rate * dt;
    const double spring0 = x0 > 0.0 ? p.k_n * x0 * a.inv_m : 0.0;
    const double u0 = drift_rate - 0.5 * (flow.a - spring0) * dt;
    NormalFlow::Outcome last;
    if (tangential != nullptr) {
      // The tangential contact too, from a spring of zero and the free flight's velocity at
      // the start of the last step.
      tangential->state = {Vec3{}, tangential->kicked - tangential->flow.a * dt};
      last = advance_contact(flow, x0, u0, dt, over_dt, *tangential);
      h.tangential_spring = tangential->state.spring; // the spring at t_n the redo gave
    } else {
      last = flow.advance(x0, u0, dt, over_dt);
      // The tangential spring grew over the whole drift; the contact lasted only part of it.
      if (x0 < 0.0)
        h.tangential_spring *= std::clamp(last.contact_time / dt, 0.0, 1.0);
    }
    start = {last.x, last.u, true};
  } else if ((h.flags & ContactState::clamped) != 0) {
    start.u = drift_rate + 0.5 * flow.a * dt; // free motion under the load over the last step
  } else {
    // Pressed over the whole last step: the exact rate follows from the two positions,
    // u = (det s dt + (Phi22 - det) xi) / Phi12 with xi = x - m a_L / k = -m A^w / k.
    const double xi = -a.a_shared * (1.0 / a.inv_m) / p.k_n;
    start.u = (over_dt.det * drift_rate * dt + (over_dt.p22 - over_dt.det) * xi) / over_dt.p12;
  }
  return start;
}

// The normal part of an isolated (or just separated) pair: its overlap x follows the exact
// clamped spring-dashpot over the step under its load (integrate/normal_flow.hpp), written in the
// drift form of velocity-Verlet (docs/models.md, "The exact pair step"). Returns the contact's
// normal impulse over the step (N s).
double exact_normal(const DissipativePair& p, const DissipativeState& s, const PairKinematics& k,
                    double inv_m, double dt, ExactTangential* tangential = nullptr) {
  const bool wall = p.j == DissipativePair::wall_partner;
  const Vec3& n = p.normal;
  ContactState& h = *p.history;
  ContactSweepState& e = *p.sweep;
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
    next_rate = drift_rate + e.drift_offset + 0.5 * flow.a * dt;
    h.flags &= static_cast<std::uint8_t>(~ContactState::offset_valid);
    e.drift_offset = 0.0;
  } else {
    const OscillatorPropagator over_dt =
        OscillatorPropagator::over(0.5 * (p.gamma_n + p.gamma_lub) * inv_m, p.k_n * inv_m, dt);
    const ExactStart start =
        exact_start(p, flow, {drift_rate, a_shared, inv_m, dt}, over_dt, tangential);
    const double x = start.x, u = start.u;
    const bool fresh = start.fresh;
    const NormalFlow::Outcome next = tangential != nullptr
                                         ? advance_contact(flow, x, u, dt, over_dt, *tangential)
                                         : flow.advance(x, u, dt, over_dt);
    next_rate = (next.x - p.overlap) / dt;
    // With friction: the contact force's impulse over the step, which the tangential flow has
    // capped in its segments. Without: the contact force at t_n (spring + dashpot, never pulling)
    // over the step, what the recorded contact force sees, as in the coupled splitting.
    impulse = tangential != nullptr ? next.contact_impulse
                                    : std::max(0.0, p.k_n * x + p.gamma_n * u) * dt;
    std::uint8_t flags = h.flags | ContactState::swept;
    flags &= static_cast<std::uint8_t>(~(ContactState::offset_valid | ContactState::clamped));
    if (next.event || fresh)
      flags |= ContactState::offset_valid;
    if (next.regime == NormalRegime::clamped)
      flags |= ContactState::clamped;
    h.flags = flags;
    e.drift_offset = next.u - next_rate;
  }
  // The impulse on the approach that makes the next drift reach the exact overlap:
  // J = m (s' - s - A^w dt); i moves along -n when the approach grows.
  const double approach_impulse = m * (next_rate - drift_rate - a_shared * dt);
  s.velocity[p.i] -= n * (approach_impulse * s.inv_mass[p.i]);
  if (!wall)
    s.velocity[p.j] += n * (approach_impulse * s.inv_mass[p.j]);
  return impulse;
}

// `v` (found in an earlier tangent plane) turned into the plane normal to n, its length kept, as
// the force loop turns the spring (models/linear_tangential.hpp).
Vec3 in_tangent_plane(const Vec3& v, const Vec3& n) {
  const double len2 = norm2(v);
  const Vec3 t = v - n * dot(v, n);
  const double t2 = norm2(t);
  return t2 > 1e-12 * len2 ? t * std::sqrt(len2 / t2) : Vec3{};
}

// 1/m_t of a pair: the contact point's response to an impulse there (translation and spin of both
// bodies).
double inverse_tangential_mass(const DissipativePair& p, const DissipativeState& s, double inv_m) {
  const bool wall = p.j == DissipativePair::wall_partner;
  return inv_m + p.branch_i * p.branch_i * s.inv_inertia[p.i] +
         (wall ? 0.0 : p.branch_j * p.branch_j * s.inv_inertia[p.j]);
}

// A contact that opened inside the last step leaves with the exact tangential velocity the last
// step found at its end.
void give_tangential_exit(const DissipativePair& p, const DissipativeState& s, double inv_m) {
  ContactState& h = *p.history;
  ContactSweepState& e = *p.sweep;
  if ((h.flags & ContactState::tangential_offset_valid) != 0)
    apply_point_impulse(p, s, e.tangential_offset / inverse_tangential_mass(p, s, inv_m));
  h.drop_tangential_offset(e);
}

// An isolated touching pair with a tangential spring: the exact normal step with the tangential
// contact beside it (integrate/tangential_flow.hpp), in the drift form of velocity-Verlet as the
// normal part: the impulse J = m_t (D/dt - w_k - a dt/2) makes the next drift move the contact
// point by D, the integral of the exact w over the step; the spring is set so that the force
// loop's growth by that drift gives the exact delta_t(t_{n+1}); the exact w(t_{n+1}) is kept as
// an offset (docs/models.md, "The exact pair step").
void exact_pair(const DissipativePair& p, const DissipativeState& s, const PairKinematics& k,
                double inv_m, double dt) {
  const bool wall = p.j == DissipativePair::wall_partner;
  const Vec3& n = p.normal;
  ContactState& h = *p.history;
  ContactSweepState& e = *p.sweep;
  const double inv_mt = inverse_tangential_mass(p, s, inv_m);
  Vec3 load = s.force[p.i] * s.inv_mass[p.i]; // isolated: each body's load is all its own
  if (!wall)
    load -= s.force[p.j] * s.inv_mass[p.j];
  ExactTangential t;
  t.flow.m = 1.0 / inv_mt;
  t.flow.k = p.k_t;
  t.flow.gamma = p.gamma_t;
  t.flow.mu = p.mu;
  t.flow.a = load - n * dot(load, n);
  t.kicked = k.point_rel - n * dot(k.point_rel, n);
  Vec3 offset{};
  if ((h.flags & ContactState::tangential_offset_valid) != 0) {
    offset = in_tangent_plane(e.tangential_offset, n);
    h.tangential_spring += in_tangent_plane(e.tangential_slip, n); // the drift's growth + slip
  }
  t.state = {h.tangential_spring, t.kicked + offset};
  t.coulomb_extra = p.coulomb_extra;
  const double normal_impulse = exact_normal(p, s, k, inv_m, dt, &t);
  const Vec3 mean_velocity = t.step.displacement * (1.0 / dt); // D / dt
  const Vec3 impulse = (mean_velocity - t.kicked - t.flow.a * (0.5 * dt)) * t.flow.m;
  e.tangential_offset = t.state.velocity - mean_velocity - t.flow.a * (0.5 * dt);
  // h.tangential_spring is delta_t(t_n) (a new contact's from its redone last step).
  e.tangential_slip = t.state.spring - h.tangential_spring - t.step.displacement;
  h.flags |= ContactState::tangential_offset_valid;
  apply_point_impulse(p, s, impulse);
  e.contact_force = n * (normal_impulse / dt) + t.step.impulse / dt;
}

// A pair whose bodies touch nothing else (a binary collision, a particle on a wall) follows the
// exact pair step; a pair in a contact network keeps the splitting (docs/models.md).
bool is_isolated(const DissipativePair& p, const DissipativeState& s) {
  const bool wall = p.j == DissipativePair::wall_partner;
  return p.k_n > 0.0 && s.contact_count[p.i] == 1 && (wall || s.contact_count[p.j] == 1);
}

// Whether the sweep gives the pair the splitting's normal decay in two halves (coupled_normal).
bool takes_reverse_half(const DissipativePair& p, const DissipativeState& s) {
  return p.history != nullptr && !p.separating && !is_isolated(p, s) && splits_normal_decay(p);
}

double inverse_reduced_mass(const DissipativePair& p, const DissipativeState& s) {
  const bool wall = p.j == DissipativePair::wall_partner;
  return s.inv_mass[p.i] + (wall ? 0.0 : s.inv_mass[p.j]);
}

} // namespace

void apply_reverse_half_decay(std::span<const DissipativePair> pairs, const DissipativeState& s,
                              double dt, SweepSubstep sub) {
  const double h = sub.length(dt);
  for (auto it = pairs.rbegin(); it != pairs.rend(); ++it) {
    const DissipativePair& p = *it;
    // The forward pass reads the scratch of exactly these pairs (coupled_normal with the split).
    if (!takes_reverse_half(p, s))
      continue;
    const double inv_m = inverse_reduced_mass(p, s);
    const double u = separation_rate(p, s);
    if (sub.index == 0) // the same factor in every substep
      p.half_decay_m1 = normal_decay_m1(p, inv_m, 0.5 * h);
    bool clamped = false;
    p.first_half_impulse = coupled_normal_part(p, s, u, inv_m, p.half_decay_m1, 0.5 * h, clamped);
  }
}

void apply_forward_sweep(std::span<const DissipativePair> pairs, const DissipativeState& s,
                         double dt, SweepSubstep sub) {
  for (const DissipativePair& p : pairs) {
    const bool wall = p.j == DissipativePair::wall_partner;
    const double inv_m = inverse_reduced_mass(p, s);
    const PairKinematics k = kinematics(p, s);
    const Vec3& n = p.normal;
    if (p.history == nullptr) { // a bridge beyond contact: lubrication and its own pull
      bridge_decay(p, s, dot(k.vel_rel, n), inv_m, sub.length(dt));
      continue;
    }
    const bool isolated = is_isolated(p, s);
    if (p.separating) {
      exact_normal(p, s, k, inv_m, dt);
      give_tangential_exit(p, s, inv_m);
      continue;
    }
    // With rolling resistance the tangential and rolling springs share the spin, and their
    // joint statics are exact only in the implicit update below: the normal part stays exact.
    if (isolated && p.k_t > 0.0 && p.k_r == 0.0) {
      exact_pair(p, s, k, inv_m, dt);
      continue;
    }
    NetworkNormal normal;
    if (isolated) {
      normal.cap = normal.recorded = exact_normal(p, s, k, inv_m, dt);
    } else {
      normal = coupled_normal(p, s, k, inv_m, dt, sub);
    }
    if ((p.history->flags & ContactState::tangential_offset_valid) != 0) {
      // Leaving the exact step: the slip it found for this step still belongs to the spring.
      p.history->tangential_spring += in_tangent_plane(p.sweep->tangential_slip, n);
      p.history->drop_tangential_offset(*p.sweep);
    }

    // Tangential, at the contact point. The normal update changed only the centres' normal
    // velocities, which do not enter the tangential part, so the kinematics above still hold.
    const bool implicit_spring = p.k_t > 0.0;
    if (!implicit_spring && p.gamma_t <= 0.0) {
      p.sweep->contact_force = n * (normal.recorded / dt);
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
    const double normal_total = std::max(0.0, normal.cap) + p.coulomb_extra * dt;
    // Sliding: the spring carries the Coulomb force, f_t = -k_t delta = J / dt.
    if (coulomb_cap(impulse, p.mu * normal_total).sliding && implicit_spring)
      p.history->tangential_spring = impulse * (-1.0 / (p.k_t * dt));
    apply_point_impulse(p, s, impulse);
    if (p.k_r > 0.0) // rolling resistance needs the tangential spring (k_r = k_t R_r^2)
      apply_rolling(p, s, dt, normal_total);
    p.sweep->contact_force = n * (normal.recorded / dt) + impulse / dt;
  }
}

void apply_forward_normal(std::span<const DissipativePair> pairs, const DissipativeState& s,
                          double dt, SweepSubstep sub) {
  const double h = sub.length(dt);
  for (const DissipativePair& p : pairs) {
    const double inv_m = inverse_reduced_mass(p, s);
    if (p.history == nullptr) { // a bridge beyond contact: lubrication and its own pull
      bridge_decay(p, s, separation_rate(p, s), inv_m, h);
      continue;
    }
    // The exact pair step and the opening contacts take the whole step in the middle substep.
    if (p.separating || is_isolated(p, s))
      continue;
    const double contact_impulse = coupled_normal_decay(p, s, separation_rate(p, s), inv_m, h);
    if (sub.after_middle())
      p.sweep->contact_force += p.normal * (contact_impulse / dt);
    else if (sub.index == 0)
      p.substep_impulse = contact_impulse;
    else
      p.substep_impulse += contact_impulse;
  }
}

void apply_dissipation(std::span<const DissipativePair> pairs, const DissipativeState& s,
                       double dt) {
  apply_reverse_half_decay(pairs, s, dt);
  apply_forward_sweep(pairs, s, dt);
}

void apply_rolling(const DissipativePair& p, const DissipativeState& s, double dt,
                   double normal_impulse) {
  const bool wall = p.j == DissipativePair::wall_partner;
  const Vec3& n = p.normal;
  Vec3 spin = s.angular_velocity[p.i] - (wall ? p.wall_angular_velocity : s.angular_velocity[p.j]);
  spin -= n * dot(spin, n); // twisting about n is not rolling
  const double inv_inertia = s.inv_inertia[p.i] + (wall ? 0.0 : s.inv_inertia[p.j]); // 1/I_eff
  const Vec3& torque = p.sweep->rolling_torque; // in the tangent plane (turned in the force loop)
  // Backward Euler, solved for the angular impulse L = dt M_r' on i.
  Vec3 impulse = (torque - spin * (p.k_r * dt)) * (dt / (1.0 + p.k_r * dt * dt * inv_inertia));
  // |M_r| <= mu_r R_r f_n: once capped the contact rolls with the constant resisting torque.
  coulomb_cap(impulse, p.rolling_arm * normal_impulse);
  p.sweep->rolling_torque = impulse * (1.0 / dt);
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
    if (p.sweep)
      p.sweep->contact_force = n * (p.elastic_normal + contact) + ft;
    force[p.i] += n * normal + extra_t;
    torque[p.i] += cross(ci, extra_t);
    if (!wall) {
      force[p.j] -= n * normal + extra_t;
      torque[p.j] -= cross(cj, extra_t);
    }
  }
}

} // namespace granudrum
