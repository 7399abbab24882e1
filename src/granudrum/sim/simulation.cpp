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
      forces_(params.particle, params.liquid, params.wall), liquid_(params.liquid) {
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
  if (params_.sweep_substeps < 1 || params_.sweep_substeps % 2 == 0)
    throw Error(fmt::format("run.sweep_substeps = {} must be an odd count (1, 3, 5, ...): the "
                            "exact pair step takes the middle substep",
                            params_.sweep_substeps));
  if (params_.sweep_substeps != 1 && params_.scheme != DissipationScheme::Implicit)
    throw Error(fmt::format("run.sweep_substeps = {} needs the implicit dissipative sweep; the "
                            "explicit dashpots have no sweep to cut into substeps",
                            params_.sweep_substeps));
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
  const bool forces_saved = halo_->distribute(*this);
  halo_->stability(*this).require_stable(); // before any bridge of the new lists exists
  halo_->rebuild_lists(*this, false);
  if (!forces_saved) {
    // Springs are not advanced by a force evaluation that is not a step.
    halo_->agree("prepare", [this] { compute_forces(0.0); });
  }
  halo_->prepared(*this);
  prepared_ = true;
}

void Simulation::run(std::uint64_t steps) {
  for (std::uint64_t s = 0; s < steps; ++s)
    step();
}

void Simulation::kick(double half_dt) {
  const HalfKick kick_one(particles_);
  const auto n = static_cast<std::ptrdiff_t>(owned_count());
#pragma omp parallel for num_threads(thread_count()) schedule(static)
  for (std::ptrdiff_t i = 0; i < n; ++i)
    kick_one(static_cast<std::size_t>(i), half_dt);
}

void Simulation::step() {
  if (!prepared_ || !lists_.valid())
    prepare();
  const double max_displacement = kick_and_drift();
  bool rebuild = false;
  {
    auto scope = timers_.scope(Phase::Neighbor);
    rebuild = needs_rebuild(max_displacement);
  }
  // Ranks: the ghosts' new positions, and one decision for all (every displacement counts).
  if (halo_->after_drift(*this, rebuild))
    halo_->rebuild_lists(*this, true);
  compute_forces(params_.dt);
  second_kick_and_sweep();
  halo_->end_step(*this); // the state checks; ranks: agreed, then the liquid
}

void Simulation::second_kick_and_sweep() {
  const double dt = params_.dt;
  if (params_.scheme != DissipationScheme::Implicit) {
    auto scope = timers_.scope(Phase::Integrate);
    kick(0.5 * dt);
    return;
  }
  if (!halo_->exchanges()) {
    auto scope = timers_.scope(Phase::Dissipative);
    // The second half-kick, then the sweep.
    forces_.kick_and_dissipate(particles_, 0.5 * dt, dt, params_.sweep_substeps);
    return;
  }
  // With ghosts the sweep of an owned-ghost pair needs the ghost's velocity after its owner's
  // second half-kick, and the ghost's contact count (the exact pair step, docs/models.md).
  {
    auto scope = timers_.scope(Phase::Integrate);
    kick(0.5 * dt);
  }
  halo_->after_second_kick(*this);
  {
    auto scope = timers_.scope(Phase::Dissipative);
    forces_.dissipate_reverse_owned(particles_, dt);
  }
  halo_->between_sweep_halves(*this);
  auto scope = timers_.scope(Phase::Dissipative);
  forces_.dissipate(particles_, dt);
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
  const HalfKick kick_one(particles_);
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
  const WorstOverlap worst_pair = forces_.worst_overlap();
  const double worst = worst_pair.ratio;
  const std::uint32_t wi = worst_pair.i, wj = worst_pair.j;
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
  auto scope = timers_.scope(Phase::Neighbor);
  lists_.rebuild(particles_, walls_, list_settings());
  lists_rebuilt();
}

void Simulation::lists_rebuilt() {
  const VerletList& list = lists_.neighbor_list();
  liquid_.rebuild_slots(list.offsets(), list.neighbors(), particles_.wet());
  forces_.split_rows(lists_, particles_.size(), thread_count());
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
  if (halo_->exchanges())
    throw Error("the portable state of a distributed run is gathered by DistributedSimulation");
  PortableState s;
  s.clock = clock();
  s.particles = particles_;
  collect_history(s.pairs, s.walls);
  s.sort();
  return s;
}

void Simulation::restore(PortableState state) {
  if (halo_->exchanges())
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

void Simulation::compute_forces(double spring_dt) {
  const ForceFrame frame{particles_,    lists_,         walls_,          timers_,
                         owned_count(), params_.scheme, params_.gravity, thread_count()};
  // With other processes the halo redistributes the liquid (collective), at the step's end.
  forces_.compute(frame, spring_dt, liquid_, !halo_->exchanges());
  bridges_formed_ += forces_.bridges_formed();
  bridges_ruptured_ += forces_.bridges_ruptured();
  pair_contacts_ = forces_.pair_contacts();
  wall_contacts_ = forces_.wall_contacts();
}

void Simulation::set_ghost_contact_counts(std::span<const double> counts) {
  forces_.set_ghost_contact_counts(owned_count(), counts);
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
  e.elastic = forces_.elastic_energy(particles_, lists_, walls_, owned);
  return e;
}

} // namespace granudrum
