// The force evaluation: the pair and wall loops over the contact model, the threads' force
// buffers and their reduction, and the dissipative sweep of the pairs it records
// (docs/ARCHITECTURE.md: threads and determinism; docs/models.md).
#include "granudrum/sim/contact_forces.hpp"

#include <array>
#include <cmath>
#ifdef _OPENMP
#include <omp.h>
#endif

namespace granudrum {

struct ContactForces::Loop {
  std::span<const Vec3> x, v, w;
  std::span<const double> r;
  std::span<const std::uint8_t> wet;
  std::span<Vec3> f, t;
  std::span<const std::uint32_t> offsets, nbr;
  ContactTable& pair_history;
  std::span<const std::uint32_t> wall_offsets;
  std::span<const WallSlot> wall_slots;
  ContactTable& wall_history;
  const std::vector<Wall>& walls;
  DissipationScheme scheme;
  double spring_dt;
  std::size_t owned;
};

void ContactForces::split_rows(const ContactLists& lists, std::size_t particle_count, int threads) {
  // Contiguous owner rows with about the same work per thread: a particle, its list slots and
  // its facet slots (a particle-facet slot costs about as much as eight pair slots).
  constexpr double wall_slot_weight = 8.0;
  const auto nt = static_cast<std::size_t>(threads);
  work_.resize(nt);
  const auto offsets = lists.neighbor_list().offsets();
  const auto wall_offsets = lists.wall_offsets();
  const std::size_t n = particle_count;
  const bool have_pairs = offsets.size() == n + 1;
  const bool have_walls = wall_offsets.size() == n + 1;
  const auto work_before = [&](std::size_t row) { // work of rows [0, row)
    double sum = static_cast<double>(row);
    if (have_pairs)
      sum += static_cast<double>(offsets[row]);
    if (have_walls)
      sum += wall_slot_weight * static_cast<double>(wall_offsets[row]);
    return sum;
  };
  const double total = work_before(n);
  std::size_t row = 0;
  for (std::size_t k = 0; k < nt; ++k) {
    work_[k].row_begin = row;
    const double target = total * static_cast<double>(k + 1) / static_cast<double>(nt);
    if (k + 1 == nt) {
      row = n;
    } else {
      while (row < n && work_before(row + 1) < target)
        ++row;
    }
    work_[k].row_end = row;
  }
}

void ContactForces::push_dissipative(ThreadWork& work, const DissipativePair& p) const {
  if (p.i >= owned_ || (p.j != DissipativePair::wall_partner && p.j >= owned_)) {
    work.cross.push_back(p); // an owned particle and a ghost: swept first, in id order
    return;
  }
  const bool internal =
      p.j == DissipativePair::wall_partner || (p.j >= work.row_begin && p.j < work.row_end);
  (internal ? work.internal : work.boundary).push_back(p);
}

void ContactForces::reset_work(std::size_t particle_count) {
  for (ThreadWork& w : work_) {
    w.internal.clear();
    w.boundary.clear();
    w.cross.clear();
    w.contacts = w.wall_contacts = 0;
    w.formed = w.ruptured = 0;
    w.liquid_dirty = false;
    w.worst.ratio = 0.0;
    const std::size_t ghost_size = work_.size() > 1 ? particle_count : 0;
    if (w.ghost_force.size() != ghost_size) {
      w.ghost_force.assign(ghost_size, Vec3{});
      w.ghost_torque.assign(ghost_size, Vec3{});
    }
  }
}

void ContactForces::compute(const ForceFrame& frame, double spring_dt, LiquidBridges& liquid,
                            bool redistribute) {
  const std::size_t n = frame.particles.size();
  if (work_.size() != static_cast<std::size_t>(frame.threads) || work_.back().row_end != n)
    split_rows(frame.lists, n, frame.threads);
  owned_ = frame.owned;
  wall_points_.resize(frame.lists.wall_slots().size());
  reset_work(n);
  [[maybe_unused]] const int nt = static_cast<int>(work_.size()); // unused without OpenMP
#pragma omp parallel num_threads(nt)
  {
#ifdef _OPENMP
    const int tid = omp_get_thread_num();
#else
    const int tid = 0;
#endif
    thread_forces(frame, spring_dt, liquid, redistribute, tid);
  }
  finish(frame);
}

void ContactForces::thread_forces(const ForceFrame& frame, double spring_dt, LiquidBridges& liquid,
                                  bool redistribute, int tid) {
  ParticleStore& particles = frame.particles;
  const std::size_t n = particles.size();
  const Loop loop{particles.position(),
                  particles.velocity(),
                  particles.angular_velocity(),
                  particles.radius(),
                  particles.wet(),
                  particles.force(),
                  particles.torque(),
                  frame.lists.neighbor_list().offsets(),
                  frame.lists.neighbor_list().neighbors(),
                  frame.lists.pair_history(),
                  frame.lists.wall_offsets(),
                  frame.lists.wall_slots(),
                  frame.lists.wall_history(),
                  frame.walls,
                  frame.scheme,
                  spring_dt,
                  frame.owned};
  ThreadWork& work = work_[static_cast<std::size_t>(tid)];
  ForceSink sink{loop.f.data(),
                 loop.t.data(),
                 work.ghost_force.data(),
                 work.ghost_torque.data(),
                 work.row_begin,
                 work.row_end,
                 n,
                 0};
  // Every thread adds into the force arrays of its own rows, which start from gravity: each
  // thread sets its own rows, so no barrier is needed before its pair loop.
  const auto m = particles.mass();
  for (std::size_t i = work.row_begin; i < work.row_end; ++i) {
    loop.f[i] = frame.gravity * m[i]; // m_i g
    loop.t[i] = {};
  }
  {
    auto scope = frame.timers.scope(Phase::PairForces, tid == 0);
    std::visit([&](const auto& model) { pair_forces(loop, model, work, sink); }, pair_model_);
  }
  work.ghost_lo = sink.ghost_lo;
  work.ghost_hi = std::max(sink.ghost_hi, sink.ghost_lo);
#pragma omp barrier
  gather_ghost_forces(frame, tid);
  // The liquid bookkeeping needs every thread's pair loop done (the barrier above), and the
  // wall loop does not touch it: thread 0 (which keeps the phase times) redistributes while
  // the others go on.
#pragma omp master
  finish_pairs(frame, liquid, redistribute);
  {
    auto scope = frame.timers.scope(Phase::WallForces, tid == 0);
    std::visit([&](const auto& model) { wall_forces(loop, model, work); }, wall_model_);
  }
}

void ContactForces::gather_ghost_forces(const ForceFrame& frame, int tid) {
  // Each thread adds the other threads' contributions to its rows, in thread order (the same
  // sums for a given thread count), and clears what it took.
  auto f = frame.particles.force();
  auto t = frame.particles.torque();
  const ThreadWork& work = work_[static_cast<std::size_t>(tid)];
  for (std::size_t k = 0; k < work_.size(); ++k) {
    ThreadWork& other = work_[k];
    if (k == static_cast<std::size_t>(tid))
      continue;
    const std::size_t lo = std::max(other.ghost_lo, work.row_begin);
    const std::size_t hi = std::min(other.ghost_hi, work.row_end);
    for (std::size_t i = lo; i < hi; ++i) {
      f[i] += other.ghost_force[i];
      t[i] += other.ghost_torque[i];
      other.ghost_force[i] = {};
      other.ghost_torque[i] = {};
    }
  }
}

void ContactForces::finish_pairs(const ForceFrame& frame, LiquidBridges& liquid,
                                 bool redistribute) {
  std::size_t contacts = 0;
  formed_ = ruptured_ = 0;
  bool dirty = false;
  for (const ThreadWork& w : work_) {
    formed_ += w.formed;
    ruptured_ += w.ruptured;
    dirty = dirty || w.liquid_dirty;
    contacts += w.contacts;
  }
  pair_contacts_ = contacts;
  if (dirty)
    liquid.mark_pending();
  if (liquid.pending() && redistribute) {
    auto scope = frame.timers.scope(Phase::Liquid);
    liquid.redistribute(frame.lists.pair_history().states(), frame.particles.liquid_volume());
  }
}

void ContactForces::finish(const ForceFrame& frame) {
  std::size_t wall_contacts = 0;
  for (const ThreadWork& w : work_)
    wall_contacts += w.wall_contacts;
  wall_contacts_ = wall_contacts;
  // The owned-ghost pairs in the order of their (owner id, other id): the same on both ranks
  // (none on one process).
  cross_pairs_.clear();
  for (const ThreadWork& w : work_)
    cross_pairs_.insert(cross_pairs_.end(), w.cross.begin(), w.cross.end());
  const auto ids = frame.particles.id();
  std::sort(cross_pairs_.begin(), cross_pairs_.end(),
            [ids](const DissipativePair& a, const DissipativePair& b) {
              return ids[a.i] != ids[b.i] ? ids[a.i] < ids[b.i] : ids[a.j] < ids[b.j];
            });
  if (frame.scheme == DissipationScheme::Implicit)
    count_contacts(frame.particles.size());
  if (frame.scheme == DissipationScheme::Explicit) {
    ParticleStore& p = frame.particles;
    for (const ThreadWork& w : work_) {
      add_explicit_damping(w.internal, p.velocity(), p.angular_velocity(), p.force(), p.torque());
      add_explicit_damping(w.boundary, p.velocity(), p.angular_velocity(), p.force(), p.torque());
    }
  }
}

WorstOverlap ContactForces::worst_overlap() const {
  WorstOverlap worst;
  for (const ThreadWork& w : work_) {
    if (w.worst.ratio > worst.ratio)
      worst = w.worst;
  }
  return worst;
}

void ContactForces::set_ghost_contact_counts(std::size_t owned, std::span<const double> counts) {
  for (std::size_t i = owned; i < contact_count_.size() && i < counts.size(); ++i)
    contact_count_[i] = static_cast<std::uint32_t>(counts[i]);
}

DissipativeState ContactForces::dissipative_state(ParticleStore& particles) {
  return {particles.velocity(), particles.angular_velocity(),
          particles.inv_mass(), particles.inv_inertia(),
          particles.force(),    contact_count_};
}

void ContactForces::count_contacts(std::size_t particle_count) {
  contact_count_.resize(particle_count);
  std::uint32_t* counts = contact_count_.data();
  // Every pair the sweep acts on: a contact (touching or separating) or a lubricated bridge
  // beyond contact. A pair whose bodies have no other is isolated: its exact step then depends on
  // no other pair's impulse, whatever the order of the sweep (docs/models.md).
  const auto contact = [](const DissipativePair& p) {
    return p.history != nullptr || p.gamma_lub > 0.0;
  };
  const auto wall = [](const DissipativePair& p) { return p.j == DissipativePair::wall_partner; };
  // Each thread counts into its own rows (an internal pair has both particles there); the
  // partners of the pairs that reach into another thread's rows are counted afterwards.
  const int nt = static_cast<int>(work_.size());
#pragma omp parallel for num_threads(nt) schedule(static, 1)
  for (int k = 0; k < nt; ++k) {
    const ThreadWork& w = work_[static_cast<std::size_t>(k)];
    std::fill(counts + w.row_begin, counts + w.row_end, 0u);
    w.internal.for_each([&](const DissipativePair& p) {
      if (!contact(p))
        return;
      ++counts[p.i];
      if (!wall(p))
        ++counts[p.j];
    });
    w.boundary.for_each([&](const DissipativePair& p) { counts[p.i] += contact(p) ? 1u : 0u; });
  }
  for (const ThreadWork& w : work_) {
    w.boundary.for_each([&](const DissipativePair& p) { counts[p.j] += contact(p) ? 1u : 0u; });
    for (const DissipativePair& p : w.cross) { // with ghosts: a ghost's own count comes from its
      if (!contact(p))                         // owner (DistributedSimulation)
        continue;
      ++counts[p.i];
      if (!wall(p))
        ++counts[p.j];
    }
  }
}

void ContactForces::kick_and_dissipate(ParticleStore& particles, double half_dt, double dt,
                                       int substeps) {
  const DissipativeState state = dissipative_state(particles);
  const int nt = static_cast<int>(work_.size());
  const HalfKick kick_one(particles);
  // The forward order of the sweep is every thread's internal pairs (disjoint particles, or a
  // wall: the threads' parts commute), then the pairs that straddle two ranges in thread order;
  // its reverse half runs that order backwards first (docs/models.md, "networks"). A Gauss-Seidel
  // sweep in a fixed order, the same for a given thread count.
  bool straddling = false;
  for (const ThreadWork& work : work_)
    straddling = straddling || !work.boundary.empty();
  const double h = dt / substeps;
  // With substeps only the bodies in the sweep take the window's kicks in parts: a particle in no
  // pair takes its half_dt at once, as without substeps.
  const std::uint32_t* const in_sweep = contact_count_.data();
#pragma omp parallel num_threads(nt)
  for (int q = 0; q < substeps; ++q) {
    const SweepSubstep sub{q, substeps};
#pragma omp for schedule(static, 1)
    for (int k = 0; k < nt; ++k) {
      const ThreadWork& work = work_[static_cast<std::size_t>(k)];
      if (substeps == 1) {
        for (std::size_t i = work.row_begin; i < work.row_end; ++i)
          kick_one(i, half_dt);
      } else {
        for (std::size_t i = work.row_begin; i < work.row_end; ++i) {
          if (in_sweep[i] != 0)
            kick_one(i, q == 0 ? 0.5 * h : h);
          else if (q == 0)
            kick_one(i, half_dt);
        }
      }
      if (!straddling) // no pair reaches outside the rows: the thread goes on without a barrier
        apply_dissipation(work.internal, state, dt, sub);
    }
    if (straddling) {
#pragma omp single
      for (std::size_t k = work_.size(); k-- > 0;)
        apply_reverse_half_decay(work_[k].boundary, state, dt, sub);
#pragma omp for schedule(static, 1)
      for (int k = 0; k < nt; ++k)
        apply_dissipation(work_[static_cast<std::size_t>(k)].internal, state, dt, sub);
#pragma omp single
      for (const ThreadWork& work : work_)
        apply_forward_sweep(work.boundary, state, dt, sub);
    }
  }
  if (substeps > 1) {
    // The window's last kick of h/2 is the next step's first half-kick, less what this takes back.
#pragma omp parallel for num_threads(nt) schedule(static, 1)
    for (int k = 0; k < nt; ++k) {
      const ThreadWork& work = work_[static_cast<std::size_t>(k)];
      for (std::size_t i = work.row_begin; i < work.row_end; ++i) {
        if (in_sweep[i] != 0)
          kick_one(i, 0.5 * h - half_dt);
      }
    }
  }
}

void ContactForces::dissipate_reverse_owned(ParticleStore& particles, double dt) {
  const DissipativeState state = dissipative_state(particles);
  for (std::size_t k = work_.size(); k-- > 0;)
    apply_reverse_half_decay(work_[k].boundary, state, dt);
  const int nt = static_cast<int>(work_.size());
#pragma omp parallel for num_threads(nt) schedule(static, 1)
  for (int k = 0; k < nt; ++k)
    apply_reverse_half_decay(work_[static_cast<std::size_t>(k)].internal, state, dt);
}

void ContactForces::dissipate(ParticleStore& particles, double dt) {
  const DissipativeState state = dissipative_state(particles);
  // Owned-ghost pairs first, in the order of their ids: both ranks of such a pair sweep the same
  // pairs in the same order from the same velocities (the ghosts' after their owners' reverse
  // half, dissipate_reverse_owned), so each applies the same impulses (and writes the same
  // history) as the other; then the pairs of owned particles, as in kick_and_dissipate. The whole
  // is one symmetric Gauss-Seidel sweep of all pairs in one order (docs/mpi.md).
  apply_dissipation(cross_pairs_, state, dt);
  const int nt = static_cast<int>(work_.size());
#pragma omp parallel for num_threads(nt) schedule(static, 1)
  for (int k = 0; k < nt; ++k)
    apply_forward_sweep(work_[static_cast<std::size_t>(k)].internal, state, dt);
  for (const ThreadWork& work : work_)
    apply_forward_sweep(work.boundary, state, dt);
}

template <class Model>
void ContactForces::pair_forces(const Loop& loop, const Model& model, ThreadWork& work,
                                ForceSink& sink) {
  // What every slot reads, in locals: the history writes and calls of the rare slots could
  // otherwise alias the loop's spans, which would be loaded again at every slot.
  const Vec3* const x = loop.x.data();
  const double* const r = loop.r.data();
  const std::uint8_t* const wet = loop.wet.data();
  const std::uint32_t* const nbr = loop.nbr.data();
  ContactState* const states = loop.pair_history.states().data();
  std::size_t contacts = 0;
  for (std::size_t i = work.row_begin; i < work.row_end; ++i) {
    // Counters count a pair once over the ranks: on the rank that owns its owner particle.
    const std::uint64_t counted = i < loop.owned ? 1 : 0;
    const Vec3 x_i = x[i];
    const double r_i = r[i];
    const bool wet_i = Model::forms_bridges && wet[i] != 0;
    const std::uint32_t end = loop.offsets[i + 1];
    for (std::uint32_t s = loop.offsets[i]; s < end; ++s) {
      const std::uint32_t j = nbr[s];
      const Vec3 d = x_i - x[j];
      const double dist2 = norm2(d);
      const double touch = r_i + r[j];
      const bool touching = dist2 < touch * touch;
      // A far slot with no history (most slots) needs nothing beyond its flags.
      ContactState& h = states[s];
      if (!touching && h.flags == 0)
        continue;
      if (!touching && h.touching())
        h.end_contact(loop.pair_history.sweep_to_write(s));
      const bool wet_pair = wet_i && wet[j] != 0;
      if (!touching && !(wet_pair && h.bridged())) {
        if (h.separating())
          push_separating(loop, work, i, j, d, touch, h, loop.pair_history.sweep_to_write(s));
        continue;
      }
      if (pair_interaction(loop, model, work, sink, {i, s, d, dist2, touching, wet_pair, counted}))
        contacts += counted;
    }
  }
  work.contacts = contacts;
}

template <class Model>
bool ContactForces::pair_interaction(const Loop& loop, const Model& model, ThreadWork& work,
                                     ForceSink& sink, const PairSlot& slot) {
  const std::size_t i = slot.i;
  const std::uint32_t j = loop.nbr[slot.s];
  const bool touching = slot.touching;
  const std::uint64_t counted = slot.counted;
  const auto r = loop.r;
  ContactState& h = loop.pair_history.state(slot.s);
  const double dist = std::sqrt(slot.dist2);
  PairGeometry g;
  g.normal = dist > 0.0 ? slot.d / dist : Vec3{0.0, 0.0, 1.0};
  g.gap = dist - (r[i] + r[j]); // delta_n = |r_i - r_j| - (R_i + R_j)
  g.radius_i = r[i];
  g.radius_j = r[j];
  DissipativePair p;
  p.i = static_cast<std::uint32_t>(i);
  p.j = j;
  p.normal = g.normal;
  double capillary_force = 0.0; // f_c (N, negative = attraction)
  if constexpr (Model::forms_bridges) {
    if (slot.wet_pair) {
      const BridgeEvent event =
          model.bridge(g, touching, h, loop.spring_dt, capillary_force, p.gamma_lub);
      work.formed += event == BridgeEvent::formed ? counted : 0;
      work.ruptured += event == BridgeEvent::ruptured ? counted : 0;
      work.liquid_dirty = work.liquid_dirty || event != BridgeEvent::none;
      if (event == BridgeEvent::ruptured)
        return false;
    }
  }
  p.capillary_normal = capillary_force;
  if (!touching) {        // bridge beyond contact: capillary and lubrication only
    if (h.separating()) { // the bridge's own decay takes over from the exact contact
      ContactSweepState& sweep = loop.pair_history.sweep_to_write(slot.s);
      h.flags &= static_cast<std::uint8_t>(~ContactState::offset_valid);
      sweep.drift_offset = 0.0;
      h.drop_tangential_offset(sweep);
    }
    sink.force[i] += g.normal * capillary_force;
    sink.add(j, g.normal * -capillary_force);
    p.branch_i = r[i] + 0.5 * g.gap;
    p.branch_j = r[j] + 0.5 * g.gap;
    push_dissipative(work, p);
    return false;
  }
  const double overlap = -g.gap;
  const double overlap_ratio = overlap / std::min(r[i], r[j]);
  if (overlap_ratio > work.worst.ratio)
    work.worst = {overlap_ratio, static_cast<std::uint32_t>(i), j};
  // The contact point at the middle of the overlap (docs/models.md, pair geometry).
  g.branch_i = r[i] - 0.5 * overlap;
  g.branch_j = r[j] - 0.5 * overlap;
  const Vec3 ci = g.normal * (-g.branch_i);
  const Vec3 cj = g.normal * g.branch_j;
  g.contact_velocity = loop.v[i] + cross(loop.w[i], ci) - loop.v[j] - cross(loop.w[j], cj);
  // A slot takes its sweep record when it first touches (docs/ARCHITECTURE.md).
  ContactSweepState& sweep = loop.pair_history.sweep_to_write(slot.s);
  const auto forces = model.touch(g, h, sweep, capillary_force, loop.spring_dt, loop.scheme, p);
  sink.force[i] += g.normal * forces.normal;
  sink.add(j, g.normal * -forces.normal);
  if (loop.scheme == DissipationScheme::Explicit) {
    const Vec3& ft = forces.tangential;
    sink.force[i] += ft;
    sink.add(j, -ft);
    sink.torque[i] += cross(ci, ft); // c_ij x (f_t t_ij)
    sink.add_torque(j, -cross(cj, ft));
  }
  push_dissipative(work, p);
  return true;
}

void ContactForces::push_separating(const Loop& loop, ThreadWork& work, std::size_t i,
                                    std::uint32_t j, const Vec3& d, double touch, ContactState& h,
                                    ContactSweepState& sweep) {
  const double dist = norm(d);
  DissipativePair p;
  p.i = static_cast<std::uint32_t>(i);
  p.j = j;
  p.normal = dist > 0.0 ? d / dist : Vec3{0.0, 0.0, 1.0};
  p.branch_i = loop.r[i] + 0.5 * (dist - touch);
  p.branch_j = loop.r[j] + 0.5 * (dist - touch);
  p.history = &h;
  p.sweep = &sweep;
  p.separating = true;
  push_dissipative(work, p);
}

void ContactForces::push_separating_wall(const Loop& loop, ThreadWork& work, std::size_t i,
                                         std::uint32_t slot) {
  const Wall& wall = loop.walls[loop.wall_slots[slot].wall];
  const SurfacePoint& sp = wall_points_[slot];
  DissipativePair p;
  p.i = static_cast<std::uint32_t>(i);
  p.normal = wall.motion.direction_to_world(sp.normal);
  p.branch_i = sp.distance;
  p.wall_velocity = wall.motion.velocity_at(loop.x[i] - p.normal * sp.distance);
  p.history = &loop.wall_history.state(slot);
  p.sweep = &loop.wall_history.sweep_to_write(slot);
  p.separating = true;
  push_dissipative(work, p);
}

bool ContactForces::wall_points(const Loop& loop, std::size_t i, std::uint32_t begin,
                                std::uint32_t end) {
  // One closest-point query per slot (rows are grouped by wall, so the body-frame position is
  // computed once per wall).
  bool any_touch = false;
  std::uint32_t body_wall = ~0u;
  Vec3 body{};
  for (std::uint32_t s = begin; s < end; ++s) {
    const WallSlot slot = loop.wall_slots[s];
    if (slot.wall != body_wall) {
      body_wall = slot.wall;
      body = loop.walls[slot.wall].motion.to_body(loop.x[i]);
    }
    wall_points_[s] = loop.walls[slot.wall].mesh.closest_point_within(slot.facet, body, loop.r[i]);
    any_touch = any_touch || wall_points_[s].distance < loop.r[i];
  }
  return any_touch;
}

void ContactForces::wall_no_contact(const Loop& loop, ThreadWork& work, std::size_t i,
                                    std::uint32_t s) {
  ContactState& h = loop.wall_history.state(s);
  if (h.touching())
    h.end_contact(loop.wall_history.sweep_to_write(s));
  if (h.separating())
    push_separating_wall(loop, work, i, s);
}

namespace {
// The facet contacts of one particle already taken (body frame, normal toward the particle), so
// that each physical contact counts once.
struct TakenContacts {
  std::array<Vec3, 16> points, face_points, face_normals;
  std::array<std::uint32_t, 16> walls, face_walls;
  std::size_t n_taken = 0, n_faces = 0;

  // A face contact at the same point as one already taken (a sphere over the seam or the
  // diagonal of coplanar facets) is dropped, and an edge or vertex contact is dropped when its
  // point lies in the plane of a face contact of the same wall (the surface already touched
  // there: coplanar neighbours, fans, ridges next to the face) or repeats a point already taken.
  void clear() { n_taken = n_faces = 0; }
  bool accepts(std::uint32_t wall, const SurfacePoint& sp, bool face, double radius) const {
    const double tol2 = 1e-12 * radius * radius;
    for (std::size_t q = 0; q < n_taken; ++q) {
      if (walls[q] == wall && norm2(points[q] - sp.point) <= tol2)
        return false;
    }
    if (face)
      return true;
    for (std::size_t q = 0; q < n_faces; ++q) {
      if (face_walls[q] == wall && dot(sp.point - face_points[q], face_normals[q]) <= 1e-6 * radius)
        return false;
    }
    return true;
  }
  void take(std::uint32_t wall, const SurfacePoint& sp, bool face) {
    if (n_taken < points.size()) {
      walls[n_taken] = wall;
      points[n_taken++] = sp.point;
    }
    if (face && n_faces < face_walls.size()) {
      face_walls[n_faces] = wall;
      face_points[n_faces] = sp.point;
      face_normals[n_faces++] = sp.normal;
    }
  }
};
} // namespace

template <class Model>
void ContactForces::wall_forces(const Loop& loop, const Model& model, ThreadWork& work) {
  std::size_t contacts = 0;
  TakenContacts taken; // per-particle scratch, cleared for each row
  for (std::size_t i = work.row_begin; i < work.row_end; ++i) {
    const std::uint32_t begin = loop.wall_offsets[i], end = loop.wall_offsets[i + 1];
    if (begin == end)
      continue;
    if (!wall_points(loop, i, begin, end)) {
      for (std::uint32_t s = begin; s < end; ++s)
        wall_no_contact(loop, work, i, s);
      continue;
    }
    // Faces first, edges and vertices second; each physical contact counts once.
    taken.clear();
    for (std::uint32_t pass = 0; pass < 2; ++pass) {
      for (std::uint32_t s = begin; s < end; ++s) {
        const std::uint32_t wall = loop.wall_slots[s].wall;
        const SurfacePoint& sp = wall_points_[s];
        const bool face = sp.feature == FacetFeature::Face;
        if ((pass == 0) != face)
          continue;
        if (!(sp.distance < loop.r[i]) || !taken.accepts(wall, sp, face, loop.r[i])) {
          wall_no_contact(loop, work, i, s);
          continue;
        }
        taken.take(wall, sp, face);
        wall_contact(loop, model, work, i, s);
        ++contacts;
      }
    }
  }
  work.wall_contacts = contacts;
}

template <class Model>
void ContactForces::wall_contact(const Loop& loop, const Model& model, ThreadWork& work,
                                 std::size_t i, std::uint32_t s) {
  const Wall& wall = loop.walls[loop.wall_slots[s].wall];
  const SurfacePoint& sp = wall_points_[s];
  const auto r = loop.r;
  PairGeometry g;
  g.is_wall = true;
  g.normal = wall.motion.direction_to_world(sp.normal);
  g.gap = sp.distance - r[i];
  g.radius_i = r[i];
  g.branch_i = sp.distance; // the contact point lies on the wall surface
  const Vec3 ci = g.normal * (-g.branch_i);
  const Vec3 point = loop.x[i] + ci;
  const Vec3 wall_v = wall.motion.velocity_at(point);
  g.contact_velocity = loop.v[i] + cross(loop.w[i], ci) - wall_v;
  DissipativePair p;
  p.i = static_cast<std::uint32_t>(i);
  p.normal = g.normal;
  p.wall_velocity = wall_v;
  if constexpr (Model::resists_rolling)
    p.wall_angular_velocity = wall.motion.axis_direction() * wall.motion.omega();
  ContactState& h = loop.wall_history.state(s);
  const auto forces =
      model.touch(g, h, loop.wall_history.sweep_to_write(s), 0.0, loop.spring_dt, loop.scheme, p);
  loop.f[i] += g.normal * forces.normal;
  if (loop.scheme == DissipationScheme::Explicit) {
    loop.f[i] += forces.tangential;
    loop.t[i] += cross(ci, forces.tangential);
  }
  push_dissipative(work, p);
}

double ContactForces::elastic_energy(const ParticleStore& particles, const ContactLists& lists,
                                     const std::vector<Wall>& walls, std::size_t owned) const {
  double e = 0.0;
  const auto x = particles.position();
  const auto r = particles.radius();
  const auto offsets = lists.neighbor_list().offsets();
  const auto nbr = lists.neighbor_list().neighbors();
  const ContactTable& pair_history = lists.pair_history();
  std::visit(
      [&](const auto& pair_law) {
        for (std::size_t i = 0; i + 1 < offsets.size() && i < owned; ++i) {
          for (std::uint32_t s = offsets[i]; s < offsets[i + 1]; ++s) {
            const double overlap = r[i] + r[nbr[s]] - norm(x[i] - x[nbr[s]]);
            if (overlap > 0.0)
              e += pair_law.normal_energy(overlap);
            e += pair_law.tangential_energy(pair_history.state(s));
            if constexpr (std::decay_t<decltype(pair_law)>::resists_rolling)
              e += pair_law.rolling_energy(pair_history.sweep(s), r[i], r[nbr[s]], false);
          }
        }
      },
      pair_model_);
  const ContactTable& wall_history = lists.wall_history();
  const auto wall_offsets = lists.wall_offsets();
  const auto wall_slots = lists.wall_slots();
  std::visit(
      [&](const auto& wall_law) {
        for (std::size_t i = 0; i + 1 < wall_offsets.size(); ++i) {
          for (std::uint32_t s = wall_offsets[i]; s < wall_offsets[i + 1]; ++s) {
            const Wall& wall = walls[wall_slots[s].wall];
            const double overlap =
                r[i] -
                wall.mesh.closest_point(wall_slots[s].facet, wall.motion.to_body(x[i])).distance;
            if (overlap > 0.0 && wall_history.state(s).touching())
              e += wall_law.normal_energy(overlap);
            e += wall_law.tangential_energy(wall_history.state(s));
            if constexpr (std::decay_t<decltype(wall_law)>::resists_rolling)
              e += wall_law.rolling_energy(wall_history.sweep(s), r[i], 0.0, true);
          }
        }
      },
      wall_model_);
  return e;
}

} // namespace granudrum
