// The step loop: half kick, drift, wall motion, neighbour rebuild when needed, conservative
// forces, half kick, then the dissipative sweep (docs/study.md §1 and 4; docs/models.md).
#include "granudrum/sim/simulation.hpp"

#include "granudrum/core/error.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#ifdef _OPENMP
#include <omp.h>
#endif

namespace granudrum {

Simulation::Simulation(ParticleStore particles, SimulationParameters params, bool allow_empty)
    : particles_(std::move(particles)), params_(params),
      pair_model_(make_pair_model(params.particle, params.liquid)),
      wall_model_(make_wall_model(params.wall)), liquid_(params.liquid) {
  if (particles_.empty() && !allow_empty)
    throw Error("the simulation has no particles");
  // The rolling spring is integrated by the implicit sweep only (docs/models.md), and its
  // stiffness k_r = k_t R_r^2 follows the tangential spring: without one it would do nothing.
  for (const ContactLaw* law : {&params_.particle, &params_.wall}) {
    if (law->rolling_friction > 0.0 && params_.scheme != DissipationScheme::Implicit)
      throw Error(
          "rolling resistance (rolling_friction > 0) needs the implicit dissipative scheme");
    if (law->rolling_friction > 0.0 && !(law->tangential.k_t > 0.0))
      throw Error(
          fmt::format("rolling_friction = {} needs k_t_N_m > 0: the rolling stiffness is k_t R_r^2 "
                      "(docs/models.md); set k_t_N_m or rolling_friction = 0",
                      law->rolling_friction));
  }
  if (!(params_.dt > 0.0))
    throw Error(fmt::format("time step dt = {} s must be positive", params_.dt));
  if (!(params_.skin > 0.0))
    throw Error(fmt::format("neighbour skin = {} m must be positive", params_.skin));
  if (!particles_.empty())
    stability().require_stable();
}

std::size_t Simulation::add_wall(Wall wall) {
  if (wall.mesh.size() == 0)
    throw Error(fmt::format("wall '{}' has no facets", wall.name));
  walls_.push_back(std::move(wall));
  lists_.invalidate();
  return walls_.size() - 1;
}

void Simulation::set_dt(double dt) {
  if (!(dt > 0.0))
    throw Error(fmt::format("time step dt = {} s must be positive", dt));
  params_.dt = dt;
  stability().require_stable();
}

StabilityInputs Simulation::stability_inputs() const {
  StabilityInputs in;
  in.dt = params_.dt;
  in.min_mass = particles_.empty()
                    ? 1.0
                    : *std::min_element(particles_.mass().begin(), particles_.mass().end());
  in.min_radius = particles_.min_radius();
  in.implicit_tangential = params_.scheme == DissipationScheme::Implicit;
  const auto copy = [](const ContactLaw& law) {
    return SpringDashpot{law.normal.k_n, law.tangential.k_t, law.gamma_n, law.gamma_t,
                         law.rolling_friction > 0.0};
  };
  in.particle = copy(params_.particle);
  in.wall = copy(params_.wall);
  in.has_walls = !walls_.empty();
  const LiquidParameters& liq = params_.liquid;
  if (liq.enabled) {
    // The stiffest wet pair: two of the smallest wet particles, with half the liquid of one of
    // them in the bridge (a lower bound of V_b in practice; the current minimum when bridges
    // exist).
    double r_min = 0.0, v_min = 0.0;
    const auto wet = particles_.wet();
    for (std::size_t i = 0; i < particles_.size(); ++i) {
      if (!wet[i] || particles_.liquid_volume()[i] <= 0.0)
        continue;
      if (r_min == 0.0 || particles_.radius()[i] < r_min)
        r_min = particles_.radius()[i];
      if (v_min == 0.0 || particles_.liquid_volume()[i] < v_min)
        v_min = particles_.liquid_volume()[i];
    }
    const double v_b = liquid_.smallest_bridge_volume(lists_.pair_history().states(), 0.5 * v_min);
    if (r_min > 0.0) {
      in.lubrication_gamma_max = liq.lubrication.coefficient(0.0, r_min, r_min);
      in.capillary_stiffness_max = std::visit(
          [&](const auto& law) { return law.stiffness(r_min, r_min, v_b); }, liq.capillary);
    }
  }
  return in;
}

double Simulation::wet_range() const {
  return liquid_.wet_range(particles_);
}

LiquidBalance Simulation::liquid_balance() const {
  // With ghosts, this rank's share: the bridges it owns (owner row owned), and its owned wet
  // particles without a bridge (a bridge to a ghost counts).
  return liquid_.balance(lists_.pair_history().states(), particles_.wet(),
                         particles_.liquid_volume(), owned_count());
}

LiquidShare Simulation::liquid_share() {
  auto scope = timers_.scope(Phase::Liquid);
  return liquid_.share(lists_.pair_history().states(), particles_.liquid_volume(), owned_count());
}

void Simulation::set_bridge_volume(double v_b_m3) {
  auto scope = timers_.scope(Phase::Liquid);
  liquid_.set_bridge_volume(lists_.pair_history().states(), v_b_m3);
}

void Simulation::set_local_bridge_volumes(std::span<const double> counts) {
  auto scope = timers_.scope(Phase::Liquid);
  liquid_.set_local_bridge_volumes(lists_.pair_history().states(), particles_.liquid_volume(),
                                   counts);
}

void Simulation::prepare() {
  if (distributed_)
    throw Error("a simulation with ghosts is prepared by its DistributedSimulation");
  if (particles_.empty())
    throw Error("the simulation has no particles");
  stability().require_stable();
  rebuild_lists();
  compute_forces(0.0); // springs are not advanced by a force evaluation that is not a step
  prepared_ = true;
}

void Simulation::run(std::uint64_t steps) {
  for (std::uint64_t s = 0; s < steps; ++s)
    step();
}

void Simulation::set_owned_count(std::size_t owned) {
  if (owned > particles_.size()) {
    throw Error(fmt::format("set_owned_count: {} owned particles of {}", owned, particles_.size()));
  }
  if (params_.scheme != DissipationScheme::Implicit)
    throw Error("a simulation with ghosts needs the implicit dissipative scheme");
  distributed_ = true;
  owned_ = owned;
  lists_.invalidate();
}

Simulation::Kick Simulation::kicker() {
  return {particles_.velocity(), particles_.angular_velocity(), particles_.force(),
          particles_.torque(),   particles_.inv_mass(),         particles_.inv_inertia()};
}

void Simulation::kick(double half_dt) {
  const Kick kick_one = kicker();
  const auto n = static_cast<std::ptrdiff_t>(owned_count());
#pragma omp parallel for num_threads(thread_count()) schedule(static)
  for (std::ptrdiff_t i = 0; i < n; ++i)
    kick_one(static_cast<std::size_t>(i), half_dt);
}

void Simulation::step() {
  if (distributed_)
    throw Error("a simulation with ghosts is stepped by its DistributedSimulation");
  if (!prepared_ || !lists_.valid())
    prepare();
  const double dt = params_.dt;
  const double max_displacement = kick_and_drift();
  {
    auto scope = timers_.scope(Phase::Neighbor);
    if (needs_rebuild(max_displacement))
      rebuild_lists();
  }
  compute_forces(dt);
  if (params_.scheme == DissipationScheme::Implicit) {
    auto scope = timers_.scope(Phase::Dissipative);
    kick_and_dissipate(0.5 * dt); // the second half-kick, then the sweep
  } else {
    auto scope = timers_.scope(Phase::Integrate);
    kick(0.5 * dt);
  }
  check_state();
}

double Simulation::kick_and_drift() {
  const double dt = params_.dt;
  double max_d2 = 0.0; // largest squared displacement since the last neighbour build (m^2)
  const auto reference = lists_.neighbor_list().positions_at_build();
  const bool have_reference = reference.size() == particles_.size();
  // First half-kick and drift in one pass, with the displacement test of the neighbour list.
  auto scope = timers_.scope(Phase::Integrate);
  auto x = particles_.position();
  const auto v = particles_.velocity();
  const Kick kick_one = kicker();
  const auto n = static_cast<std::ptrdiff_t>(owned_count());
#pragma omp parallel for num_threads(thread_count()) schedule(static) reduction(max : max_d2)
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    kick_one(k, 0.5 * dt);
    x[k] += v[k] * dt;
    if (have_reference)
      max_d2 = std::max(max_d2, norm2(x[k] - reference[k]));
  }
  for (Wall& wall : walls_)
    wall.motion.advance(dt);
  time_ += dt;
  ++step_;
  return have_reference ? std::sqrt(max_d2) : std::numeric_limits<double>::infinity();
}

bool Simulation::needs_rebuild(double max_displacement_m) const {
  return lists_.needs_rebuild(particles_.size(), max_displacement_m, walls_, time_);
}

void Simulation::second_kick() {
  auto scope = timers_.scope(Phase::Integrate);
  kick(0.5 * params_.dt);
}

void Simulation::dissipate() {
  auto scope = timers_.scope(Phase::Dissipative);
  const DissipativeState state = dissipative_state();
  // Owned-ghost pairs first, in the order of their ids: both ranks of such a pair sweep the same
  // pairs in the same order from the same velocities, so each applies the same impulses (and
  // writes the same history) as the other; then the pairs of owned particles, as in kick_and_
  // dissipate. The whole is one Gauss-Seidel sweep of all pairs in one order (docs/mpi.md).
  apply_dissipation(cross_pairs_, state, params_.dt);
  const int nt = static_cast<int>(work_.size());
#pragma omp parallel for num_threads(nt) schedule(static, 1)
  for (int k = 0; k < nt; ++k)
    apply_dissipation(work_[static_cast<std::size_t>(k)].internal, state, params_.dt);
  for (const ThreadWork& work : work_)
    apply_dissipation(work.boundary, state, params_.dt);
}

void Simulation::check_state() {
  // Cheap every-step guards: non-finite velocities, runaway overlaps, lost particles.
  const auto x = particles_.position();
  const auto v = particles_.velocity();
  const auto r = particles_.radius();
  const std::size_t owned = owned_count();
  const auto n = static_cast<std::ptrdiff_t>(owned);
  double sum = 0.0;
  bool outside = false;
  const SimulationParameters::Container* c = params_.container ? &*params_.container : nullptr;
#pragma omp parallel for num_threads(thread_count()) schedule(static) reduction(+ : sum) reduction(|| : outside)
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    sum += v[i].x + v[i].y + v[i].z + x[i].x + x[i].y + x[i].z; // NaN and inf propagate
    if (c) {
      const double reach = c->radius + r[i];
      outside = outside || x[i].x * x[i].x + x[i].y * x[i].y > reach * reach ||
                x[i].z < c->z_min - r[i] || x[i].z > c->z_max + r[i];
    }
  }
  const auto& stability_hint = [&] {
    const StabilityReport rep = stability();
    return fmt::format(
        "stability: max omega dt = {:.3g}, max gamma dt/m_eff = {:.3g}. Reduce dt (run.dt_s), "
        "soften the springs (contact.k_n_N_m, k_t_N_m) or check the damping (gamma_n_Ns_m).",
        rep.max_omega_dt(), rep.max_damping_dt());
  };
  if (!std::isfinite(sum)) {
    std::vector<std::size_t> bad;
    for (std::size_t i = 0; i < owned && bad.size() < 10; ++i) {
      if (!is_finite(x[i]) || !is_finite(v[i]))
        bad.push_back(i);
    }
    fail("non-finite",
         "positions or velocities became non-finite (NaN or infinite). " + stability_hint(), bad);
  }
  double worst = 0.0;
  std::uint32_t wi = 0, wj = 0;
  for (const ThreadWork& w : work_) {
    if (w.worst_overlap > worst) {
      worst = w.worst_overlap;
      wi = w.worst_i;
      wj = w.worst_j;
    }
  }
  if (worst > params_.max_overlap_fraction) {
    fail(
        "overlap",
        fmt::format(
            "particles {} and {} overlap by {:.3g} of the smaller radius (the guard is {:.3g}). {}",
            particles_.id()[wi], particles_.id()[wj], worst, params_.max_overlap_fraction,
            stability_hint()),
        {wi, wj});
  }
  if (outside) {
    std::vector<std::size_t> lost;
    for (std::size_t i = 0; i < owned && lost.size() < 10; ++i) {
      const double reach = c->radius + r[i];
      if (x[i].x * x[i].x + x[i].y * x[i].y > reach * reach || x[i].z < c->z_min - r[i] ||
          x[i].z > c->z_max + r[i]) {
        lost.push_back(i);
      }
    }
    const std::size_t i = lost.front();
    fail("lost particle",
         fmt::format("particle {} left the drum at ({:.6g}, {:.6g}, {:.6g}) m, {:.6g} m from the "
                     "axis (drum radius "
                     "{:.6g} m, z in [{:.6g}, {:.6g}] m). {}",
                     particles_.id()[i], x[i].x, x[i].y, x[i].z, std::hypot(x[i].x, x[i].y),
                     c->radius, c->z_min, c->z_max, stability_hint()),
         lost);
  }
}

void Simulation::fail(std::string kind, std::string detail, std::vector<std::size_t> indices) {
  Diagnostic d;
  d.kind = std::move(kind);
  d.step = step_;
  d.time_s = time_;
  d.detail = std::move(detail);
  for (std::size_t i : indices) {
    d.particles.push_back({particles_.id()[i], particles_.position()[i], particles_.velocity()[i],
                           particles_.angular_velocity()[i], particles_.force()[i],
                           particles_.radius()[i]});
  }
  diagnostic_ = d;
  throw SimulationError(fmt::format("step {} (t = {:.6g} s): {}", d.step, d.time_s, d.detail));
}

std::string Diagnostic::to_json_text() const {
  const auto vec = [](const Vec3& v) { return fmt::format("[{}, {}, {}]", v.x, v.y, v.z); };
  std::string s = fmt::format(
      "{{\n  \"kind\": \"{}\",\n  \"step\": {},\n  \"time_s\": {},\n  \"detail\": \"{}\",\n"
      "  \"particles\": [",
      kind, step, time_s, detail);
  for (std::size_t k = 0; k < particles.size(); ++k) {
    const Particle& p = particles[k];
    s += fmt::format(
        "{}\n    {{\"id\": {}, \"radius_m\": {}, \"position_m\": {}, \"velocity_m_s\": {}, "
        "\"angular_velocity_rad_s\": {}, \"force_N\": {}}}",
        k ? "," : "", p.id, p.radius, vec(p.position), vec(p.velocity), vec(p.angular_velocity),
        vec(p.force));
  }
  s += "\n  ]\n}\n";
  return s;
}

ListSettings Simulation::list_settings() const {
  ListSettings s;
  s.skin_m = params_.skin;
  s.wet_range_m = wet_range();
  s.sort_every_rebuilds = params_.sort_every_rebuilds;
  s.threads = thread_count();
  s.owned = owned_count();
  s.time_s = time_;
  return s;
}

void Simulation::rebuild_lists() {
  lists_.rebuild(particles_, walls_, list_settings());
  lists_rebuilt();
}

void Simulation::lists_rebuilt() {
  const VerletList& list = lists_.neighbor_list();
  liquid_.rebuild_slots(list.offsets(), list.neighbors(), particles_.wet());
  wall_points_.resize(lists_.wall_slots().size());
  split_rows();
}

void Simulation::collect_history(std::vector<PairHistoryRecord>& pairs,
                                 std::vector<WallHistoryRecord>& walls) const {
  lists_.collect_history(particles_.id(), owned_count(), pairs, walls);
}

void Simulation::rebuild_lists_from(std::span<const PairHistoryRecord> pairs,
                                    std::span<const PairHistoryRecord> ghost_pairs,
                                    std::span<const WallHistoryRecord> walls) {
  auto scope = timers_.scope(Phase::Neighbor);
  lists_.rebuild_from(particles_, walls_, list_settings(), pairs, ghost_pairs, walls);
  lists_rebuilt();
}

Simulation::Counters Simulation::counters() const {
  return {time_, step_, bridges_formed_, bridges_ruptured_, pair_contacts_, wall_contacts_};
}

void Simulation::adopt_exact_state(ContactLists lists, const Counters& counters) {
  lists_ = std::move(lists);
  time_ = counters.time_s;
  step_ = counters.step;
  bridges_formed_ = counters.bridges_formed;
  bridges_ruptured_ = counters.bridges_ruptured;
  pair_contacts_ = counters.pair_contacts;
  wall_contacts_ = counters.wall_contacts;
  wall_points_.resize(lists_.wall_slots().size());
  ensure_wall_grids(walls_, particles_, params_.skin);
  const VerletList& list = lists_.neighbor_list();
  liquid_.rebuild_slots(list.offsets(), list.neighbors(), particles_.wet());
  liquid_.mark_current(); // the bridge volumes were saved with the history
  prepared_ = lists_.valid();
}

RunClock Simulation::clock() const {
  RunClock c;
  c.time_s = time_;
  c.step = step_;
  for (const Wall& w : walls_)
    c.wall_angles_rad.push_back(w.motion.angle());
  c.bridges_formed = bridges_formed_;
  c.bridges_ruptured = bridges_ruptured_;
  return c;
}

void Simulation::set_clock(const RunClock& c) {
  if (c.wall_angles_rad.size() != walls_.size()) {
    throw Error(
        fmt::format("the state has {} walls, the run {}", c.wall_angles_rad.size(), walls_.size()));
  }
  time_ = c.time_s;
  step_ = c.step;
  for (std::size_t k = 0; k < walls_.size(); ++k)
    walls_[k].motion.set_angle(c.wall_angles_rad[k]);
  bridges_formed_ = c.bridges_formed;
  bridges_ruptured_ = c.bridges_ruptured;
}

PortableState Simulation::export_state() const {
  if (distributed_)
    throw Error("the portable state of a distributed run is gathered by DistributedSimulation");
  PortableState s;
  s.clock = clock();
  s.particles = particles_;
  collect_history(s.pairs, s.walls);
  s.sort();
  return s;
}

void Simulation::restore(PortableState state) {
  if (distributed_)
    throw Error("a simulation with ghosts is restored by its DistributedSimulation");
  if (state.particles.empty())
    throw Error("the state to restore has no particles");
  for (const WallHistoryRecord& r : state.walls) {
    if (r.wall >= walls_.size() || r.facet >= walls_[r.wall].mesh.size()) {
      throw Error(fmt::format("a facet record of particle {} names wall {} facet {}, which this "
                              "run does not have",
                              r.particle, r.wall, r.facet));
    }
  }
  set_clock(state.clock);
  particles_ = std::move(state.particles);
  rebuild_lists_from(state.pairs, {}, state.walls);
  liquid_.mark_current(); // the bridge volumes came with the history
  prepared_ = true;
}

int Simulation::thread_count() const {
#ifdef _OPENMP
  return params_.threads > 0 ? params_.threads : omp_get_max_threads();
#else
  return 1;
#endif
}

void Simulation::split_rows() {
  // Contiguous owner rows with about the same work per thread: a particle, its list slots and
  // its facet slots (a particle-facet slot costs about as much as eight pair slots).
  constexpr double wall_slot_weight = 8.0;
  const auto nt = static_cast<std::size_t>(thread_count());
  work_.resize(nt);
  const auto offsets = lists_.neighbor_list().offsets();
  const auto wall_offsets = lists_.wall_offsets();
  const std::size_t n = particles_.size();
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

void Simulation::push_dissipative(ThreadWork& work, const DissipativePair& p) const {
  if (distributed_ && (p.i >= owned_ || (p.j != DissipativePair::wall_partner && p.j >= owned_))) {
    work.cross.push_back(p); // an owned particle and a ghost: swept first, in id order
    return;
  }
  const bool internal =
      p.j == DissipativePair::wall_partner || (p.j >= work.row_begin && p.j < work.row_end);
  (internal ? work.internal : work.boundary).push_back(p);
}

void Simulation::compute_forces(double spring_dt) {
  auto f = particles_.force();
  auto t = particles_.torque();
  const auto m = particles_.mass();
  const std::size_t n = particles_.size();
  if (work_.size() != static_cast<std::size_t>(thread_count()) || work_.back().row_end != n)
    split_rows();
  [[maybe_unused]] const int nt = static_cast<int>(work_.size()); // unused without OpenMP
  for (ThreadWork& w : work_) {
    w.internal.clear();
    w.boundary.clear();
    w.cross.clear();
    w.contacts = w.wall_contacts = 0;
    w.formed = w.ruptured = 0;
    w.liquid_dirty = false;
    w.worst_overlap = 0.0;
  }
#pragma omp parallel num_threads(nt)
  {
#ifdef _OPENMP
    const int tid = omp_get_thread_num();
#else
    const int tid = 0;
#endif
    ThreadWork& work = work_[static_cast<std::size_t>(tid)];
    if (work.ghost_force.size() != n) {
      work.ghost_force.assign(n, Vec3{});
      work.ghost_torque.assign(n, Vec3{});
    }
    ForceSink sink{f.data(),
                   t.data(),
                   work.ghost_force.data(),
                   work.ghost_torque.data(),
                   work.row_begin,
                   work.row_end,
                   n,
                   0};
    // Every thread adds into the force arrays of its own rows, which start from gravity: each
    // thread sets its own rows, so no barrier is needed before its pair loop.
    for (std::size_t i = work.row_begin; i < work.row_end; ++i) {
      f[i] = params_.gravity * m[i]; // m_i g
      t[i] = {};
    }
    {
      auto scope = timers_.scope(Phase::PairForces, tid == 0);
      std::visit([&](const auto& model) { pair_forces(spring_dt, model, work, sink); },
                 pair_model_);
    }
    work.ghost_lo = sink.ghost_lo;
    work.ghost_hi = std::max(sink.ghost_hi, sink.ghost_lo);
#pragma omp barrier
    // Each thread adds the other threads' contributions to its rows, in thread order (the same
    // sums for a given thread count), and clears what it took.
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
    // The liquid bookkeeping needs every thread's pair loop done (the barrier above), and the
    // wall loop does not touch it: thread 0 (which keeps the phase times) redistributes while
    // the others go on.
#pragma omp master
    {
      std::size_t contacts = 0;
      for (ThreadWork& w : work_) {
        bridges_formed_ += w.formed;
        bridges_ruptured_ += w.ruptured;
        if (w.liquid_dirty)
          liquid_.mark_pending();
        contacts += w.contacts;
      }
      pair_contacts_ = contacts;
      if (liquid_.pending() && !distributed_) {    // with ghosts the driver redistributes
        auto scope = timers_.scope(Phase::Liquid); // (collective)
        liquid_.redistribute(lists_.pair_history().states(), particles_.liquid_volume());
      }
    }
    {
      auto scope = timers_.scope(Phase::WallForces, tid == 0);
      std::visit([&](const auto& model) { wall_forces(spring_dt, model, work); }, wall_model_);
    }
  }
  std::size_t wall_contacts = 0;
  for (const ThreadWork& w : work_)
    wall_contacts += w.wall_contacts;
  wall_contacts_ = wall_contacts;
  if (distributed_) {
    // The owned-ghost pairs in the order of their (owner id, other id): the same on both ranks.
    cross_pairs_.clear();
    for (const ThreadWork& w : work_)
      cross_pairs_.insert(cross_pairs_.end(), w.cross.begin(), w.cross.end());
    const auto ids = particles_.id();
    std::sort(cross_pairs_.begin(), cross_pairs_.end(),
              [ids](const DissipativePair& a, const DissipativePair& b) {
                return ids[a.i] != ids[b.i] ? ids[a.i] < ids[b.i] : ids[a.j] < ids[b.j];
              });
  }
  if (params_.scheme == DissipationScheme::Implicit)
    count_contacts();
  if (params_.scheme == DissipationScheme::Explicit) {
    for (const ThreadWork& w : work_) {
      add_explicit_damping(w.internal, particles_.velocity(), particles_.angular_velocity(), f, t);
      add_explicit_damping(w.boundary, particles_.velocity(), particles_.angular_velocity(), f, t);
    }
  }
}

void Simulation::set_ghost_contact_counts(std::span<const double> counts) {
  for (std::size_t i = owned_count(); i < contact_count_.size() && i < counts.size(); ++i)
    contact_count_[i] = static_cast<std::uint32_t>(counts[i]);
}

DissipativeState Simulation::dissipative_state() {
  return {particles_.velocity(), particles_.angular_velocity(),
          particles_.inv_mass(), particles_.inv_inertia(),
          particles_.force(),    contact_count_};
}

void Simulation::count_contacts() {
  contact_count_.resize(particles_.size());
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
    for (const DissipativePair& p : w.internal) {
      if (!contact(p))
        continue;
      ++counts[p.i];
      if (!wall(p))
        ++counts[p.j];
    }
    for (const DissipativePair& p : w.boundary)
      counts[p.i] += contact(p) ? 1u : 0u;
  }
  for (const ThreadWork& w : work_) {
    for (const DissipativePair& p : w.boundary)
      counts[p.j] += contact(p) ? 1u : 0u;
    for (const DissipativePair& p : w.cross) { // with ghosts: a ghost's own count comes from its
      if (!contact(p))                         // owner (DistributedSimulation)
        continue;
      ++counts[p.i];
      if (!wall(p))
        ++counts[p.j];
    }
  }
}

void Simulation::kick_and_dissipate(double half_dt) {
  const DissipativeState state = dissipative_state();
  const int nt = static_cast<int>(work_.size());
  const Kick kick_one = kicker();
  // Each thread kicks its own rows and sweeps the pairs inside them (disjoint particles, or a
  // wall), with no barrier between; then the pairs that straddle two ranges are swept in thread
  // order: a Gauss-Seidel sweep in a fixed order, the same for a given thread count.
#pragma omp parallel for num_threads(nt) schedule(static, 1)
  for (int k = 0; k < nt; ++k) {
    const ThreadWork& work = work_[static_cast<std::size_t>(k)];
    for (std::size_t i = work.row_begin; i < work.row_end; ++i)
      kick_one(i, half_dt);
    apply_dissipation(work.internal, state, params_.dt);
  }
  for (const ThreadWork& work : work_)
    apply_dissipation(work.boundary, state, params_.dt);
}

template <class Model>
void Simulation::pair_forces(double spring_dt, const Model& model, ThreadWork& work,
                             ForceSink& sink) {
  const auto x = particles_.position();
  const auto v = particles_.velocity();
  const auto w = particles_.angular_velocity();
  const auto r = particles_.radius();
  const auto wet = particles_.wet();
  const auto offsets = lists_.neighbor_list().offsets();
  const auto nbr = lists_.neighbor_list().neighbors();
  ContactTable& history = lists_.pair_history();
  const DissipationScheme scheme = params_.scheme;
  std::size_t contacts = 0;
  const std::size_t owned = owned_count();
  for (std::size_t i = work.row_begin; i < work.row_end; ++i) {
    // Counters count a pair once over the ranks: on the rank that owns its owner particle.
    const std::uint64_t counted = i < owned ? 1 : 0;
    for (std::uint32_t s = offsets[i]; s < offsets[i + 1]; ++s) {
      const std::uint32_t j = nbr[s];
      ContactState& h = history.state(s);
      ContactSweepState& sweep = history.sweep(s);
      const Vec3 d = x[i] - x[j];
      const double dist2 = norm2(d);
      const double touch = r[i] + r[j];
      const bool touching = dist2 < touch * touch;
      if (!touching && h.touching())
        h.end_contact(sweep);
      const bool wet_pair = Model::forms_bridges && wet[i] != 0 && wet[j] != 0;
      if (!touching && !(wet_pair && h.bridged())) {
        if (h.separating())
          push_separating(work, i, j, d, r[i] + r[j], h, sweep);
        continue;
      }

      const double dist = std::sqrt(dist2);
      PairGeometry g;
      g.normal = dist > 0.0 ? d / dist : Vec3{0.0, 0.0, 1.0};
      g.gap = dist - touch; // delta_n = |r_i - r_j| - (R_i + R_j)
      g.radius_i = r[i];
      g.radius_j = r[j];
      DissipativePair p;
      p.i = static_cast<std::uint32_t>(i);
      p.j = j;
      p.normal = g.normal;

      double capillary_force = 0.0; // f_c (N, negative = attraction)
      if constexpr (Model::forms_bridges) {
        if (wet_pair) {
          switch (model.bridge(g, touching, h, spring_dt, capillary_force, p.gamma_lub)) {
          case BridgeEvent::formed:
            work.formed += counted;
            work.liquid_dirty = true;
            break;
          case BridgeEvent::ruptured:
            work.ruptured += counted;
            work.liquid_dirty = true;
            continue;
          case BridgeEvent::none:
            break;
          }
        }
      }
      p.capillary_normal = capillary_force;
      if (!touching) {        // bridge beyond contact: capillary and lubrication only
        if (h.separating()) { // the bridge's own decay takes over from the exact contact
          h.flags &= static_cast<std::uint8_t>(~ContactState::offset_valid);
          sweep.drift_offset = 0.0;
          h.drop_tangential_offset(sweep);
        }
        sink.force[i] += g.normal * capillary_force;
        sink.add(j, g.normal * -capillary_force);
        p.branch_i = r[i] + 0.5 * g.gap;
        p.branch_j = r[j] + 0.5 * g.gap;
        push_dissipative(work, p);
        continue;
      }
      const double overlap = -g.gap;
      const double overlap_ratio = overlap / std::min(r[i], r[j]);
      if (overlap_ratio > work.worst_overlap) {
        work.worst_overlap = overlap_ratio;
        work.worst_i = static_cast<std::uint32_t>(i);
        work.worst_j = j;
      }
      // The contact point at the middle of the overlap (docs/models.md, pair geometry).
      g.branch_i = r[i] - 0.5 * overlap;
      g.branch_j = r[j] - 0.5 * overlap;
      const Vec3 ci = g.normal * (-g.branch_i);
      const Vec3 cj = g.normal * g.branch_j;
      g.contact_velocity = v[i] + cross(w[i], ci) - v[j] - cross(w[j], cj);
      const auto forces = model.touch(g, h, sweep, capillary_force, spring_dt, scheme, p);
      sink.force[i] += g.normal * forces.normal;
      sink.add(j, g.normal * -forces.normal);
      if (scheme == DissipationScheme::Explicit) {
        const Vec3& ft = forces.tangential;
        sink.force[i] += ft;
        sink.add(j, -ft);
        sink.torque[i] += cross(ci, ft); // c_ij x (f_t t_ij)
        sink.add_torque(j, -cross(cj, ft));
      }
      push_dissipative(work, p);
      contacts += counted;
    }
  }
  work.contacts = contacts;
}

void Simulation::push_separating(ThreadWork& work, std::size_t i, std::uint32_t j, const Vec3& d,
                                 double touch, ContactState& h, ContactSweepState& sweep) {
  const double dist = norm(d);
  DissipativePair p;
  p.i = static_cast<std::uint32_t>(i);
  p.j = j;
  p.normal = dist > 0.0 ? d / dist : Vec3{0.0, 0.0, 1.0};
  p.branch_i = particles_.radius()[i] + 0.5 * (dist - touch);
  p.branch_j = particles_.radius()[j] + 0.5 * (dist - touch);
  p.history = &h;
  p.sweep = &sweep;
  p.separating = true;
  push_dissipative(work, p);
}

void Simulation::push_separating_wall(ThreadWork& work, std::size_t i, std::uint32_t slot) {
  const Wall& wall = walls_[lists_.wall_slots()[slot].wall];
  const SurfacePoint& sp = wall_points_[slot];
  DissipativePair p;
  p.i = static_cast<std::uint32_t>(i);
  p.normal = wall.motion.direction_to_world(sp.normal);
  p.branch_i = sp.distance;
  p.wall_velocity = wall.motion.velocity_at(particles_.position()[i] - p.normal * sp.distance);
  p.history = &lists_.wall_history().state(slot);
  p.sweep = &lists_.wall_history().sweep(slot);
  p.separating = true;
  push_dissipative(work, p);
}

template <class Model>
void Simulation::wall_forces(double spring_dt, const Model& model, ThreadWork& work) {
  const auto x = particles_.position();
  const auto v = particles_.velocity();
  const auto w = particles_.angular_velocity();
  const auto r = particles_.radius();
  auto f = particles_.force();
  auto t = particles_.torque();
  const DissipationScheme scheme = params_.scheme;
  const auto wall_offsets = lists_.wall_offsets();
  const auto wall_slots = lists_.wall_slots();
  ContactTable& wall_history = lists_.wall_history();
  std::size_t contacts = 0;
  // Per-particle scratch of the de-duplication below (body frame, normal toward the particle).
  std::array<Vec3, 16> taken_points, face_points, face_normals;
  std::array<std::uint32_t, 16> taken_walls, face_walls;
  for (std::size_t i = work.row_begin; i < work.row_end; ++i) {
    const std::uint32_t begin = wall_offsets[i], end = wall_offsets[i + 1];
    if (begin == end)
      continue;
    // Each physical contact counts once: a face contact at the same point as one already taken
    // (a sphere over the seam or the diagonal of coplanar facets) is dropped, and an edge or
    // vertex contact is dropped when its point lies in the plane of a face contact of the same
    // wall (the surface already touched there) or repeats a point already taken.
    std::size_t n_taken = 0, n_faces = 0;
    const double tol2 = 1e-12 * r[i] * r[i];
    // One closest-point query per slot (rows are grouped by wall, so the body-frame position is
    // computed once per wall); then faces first, edges and vertices second.
    bool any_touch = false;
    {
      std::uint32_t body_wall = ~0u;
      Vec3 body{};
      for (std::uint32_t s = begin; s < end; ++s) {
        const WallSlot slot = wall_slots[s];
        if (slot.wall != body_wall) {
          body_wall = slot.wall;
          body = walls_[slot.wall].motion.to_body(x[i]);
        }
        wall_points_[s] = walls_[slot.wall].mesh.closest_point_within(slot.facet, body, r[i]);
        any_touch = any_touch || wall_points_[s].distance < r[i];
      }
    }
    if (!any_touch) {
      for (std::uint32_t s = begin; s < end; ++s) {
        ContactState& h = wall_history.state(s);
        if (h.touching())
          h.end_contact(wall_history.sweep(s));
        if (h.separating())
          push_separating_wall(work, i, s);
      }
      continue;
    }
    for (std::uint32_t pass = 0; pass < 2; ++pass) {
      for (std::uint32_t s = begin; s < end; ++s) {
        const WallSlot slot = wall_slots[s];
        const Wall& wall = walls_[slot.wall];
        const SurfacePoint& sp = wall_points_[s];
        ContactState& h = wall_history.state(s);
        const bool face = sp.feature == FacetFeature::Face;
        if ((pass == 0) != face)
          continue;
        bool accept = sp.distance < r[i];
        for (std::size_t q = 0; q < n_taken && accept; ++q) {
          if (taken_walls[q] == slot.wall && norm2(taken_points[q] - sp.point) <= tol2)
            accept = false;
        }
        if (accept && !face) {
          // An edge or vertex that lies in (or behind) the plane of a face contact of the same
          // wall is part of that surface: coplanar neighbours, fans, ridges next to the face.
          for (std::size_t q = 0; q < n_faces && accept; ++q) {
            if (face_walls[q] != slot.wall)
              continue;
            if (dot(sp.point - face_points[q], face_normals[q]) <= 1e-6 * r[i])
              accept = false;
          }
        }
        if (!accept) {
          if (h.touching())
            h.end_contact(wall_history.sweep(s));
          if (h.separating())
            push_separating_wall(work, i, s);
          continue;
        }
        if (n_taken < taken_points.size()) {
          taken_walls[n_taken] = slot.wall;
          taken_points[n_taken++] = sp.point;
        }
        if (face && n_faces < face_walls.size()) {
          face_walls[n_faces] = slot.wall;
          face_points[n_faces] = sp.point;
          face_normals[n_faces++] = sp.normal;
        }
        PairGeometry g;
        g.is_wall = true;
        g.normal = wall.motion.direction_to_world(sp.normal);
        g.gap = sp.distance - r[i];
        g.radius_i = r[i];
        g.branch_i = sp.distance; // the contact point lies on the wall surface
        const Vec3 ci = g.normal * (-g.branch_i);
        const Vec3 point = x[i] + ci;
        const Vec3 wall_v = wall.motion.velocity_at(point);
        g.contact_velocity = v[i] + cross(w[i], ci) - wall_v;
        DissipativePair p;
        p.i = static_cast<std::uint32_t>(i);
        p.normal = g.normal;
        p.wall_velocity = wall_v;
        if constexpr (Model::resists_rolling)
          p.wall_angular_velocity = wall.motion.axis_direction() * wall.motion.omega();
        const auto forces = model.touch(g, h, wall_history.sweep(s), 0.0, spring_dt, scheme, p);
        f[i] += g.normal * forces.normal;
        if (scheme == DissipationScheme::Explicit) {
          f[i] += forces.tangential;
          t[i] += cross(ci, forces.tangential);
        }
        push_dissipative(work, p);
        ++contacts;
      }
    }
  }
  work.wall_contacts = contacts;
}

Energies Simulation::energies() const {
  Energies e;
  const auto v = particles_.velocity();
  const auto w = particles_.angular_velocity();
  const auto m = particles_.mass();
  const auto ii = particles_.inv_inertia();
  const auto x = particles_.position();
  const std::size_t owned = owned_count(); // with ghosts: this rank's share
  for (std::size_t i = 0; i < owned; ++i) {
    e.translational += 0.5 * m[i] * norm2(v[i]);
    if (ii[i] > 0.0)
      e.rotational += 0.5 * norm2(w[i]) / ii[i];
    e.gravitational -= m[i] * dot(params_.gravity, x[i]);
  }
  const auto r = particles_.radius();
  const auto offsets = lists_.neighbor_list().offsets();
  const auto nbr = lists_.neighbor_list().neighbors();
  const ContactTable& pair_history = lists_.pair_history();
  const ContactTable& wall_history = lists_.wall_history();
  const auto wall_offsets = lists_.wall_offsets();
  const auto wall_slots = lists_.wall_slots();
  std::visit(
      [&](const auto& pair_law) {
        for (std::size_t i = 0; i + 1 < offsets.size() && i < owned; ++i) {
          for (std::uint32_t s = offsets[i]; s < offsets[i + 1]; ++s) {
            const double overlap = r[i] + r[nbr[s]] - norm(x[i] - x[nbr[s]]);
            if (overlap > 0.0)
              e.elastic += pair_law.normal_energy(overlap);
            e.elastic += pair_law.tangential_energy(pair_history.state(s));
            if constexpr (std::decay_t<decltype(pair_law)>::resists_rolling)
              e.elastic += pair_law.rolling_energy(pair_history.sweep(s), r[i], r[nbr[s]], false);
          }
        }
      },
      pair_model_);
  std::visit(
      [&](const auto& wall_law) {
        for (std::size_t i = 0; i + 1 < wall_offsets.size(); ++i) {
          for (std::uint32_t s = wall_offsets[i]; s < wall_offsets[i + 1]; ++s) {
            const Wall& wall = walls_[wall_slots[s].wall];
            const double overlap =
                r[i] -
                wall.mesh.closest_point(wall_slots[s].facet, wall.motion.to_body(x[i])).distance;
            if (overlap > 0.0 && wall_history.state(s).touching())
              e.elastic += wall_law.normal_energy(overlap);
            e.elastic += wall_law.tangential_energy(wall_history.state(s));
            if constexpr (std::decay_t<decltype(wall_law)>::resists_rolling)
              e.elastic += wall_law.rolling_energy(wall_history.sweep(s), r[i], 0.0, true);
          }
        }
      },
      wall_model_);
  return e;
}

} // namespace granudrum
