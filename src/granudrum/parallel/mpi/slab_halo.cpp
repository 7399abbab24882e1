// SlabHalo (docs/mpi.md): the decomposition at the first prepare, the collective rebuild
// (migration, rebalance, ghosts, history), the ghost updates of the step and the liquid.
#include "granudrum/parallel/mpi/slab_halo.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/sim/simulation.hpp"

#include <algorithm>
#include <exception>
#include <fmt/format.h>
#include <limits>
#include <utility>

namespace granudrum {

namespace {

/// The lowest failing rank, or `size` when none failed.
int first_failed(MPI_Comm comm, int rank, int size, bool failed) {
  int first = failed ? rank : size;
  MPI_Allreduce(MPI_IN_PLACE, &first, 1, MPI_INT, MPI_MIN, comm);
  return first;
}

} // namespace

SlabHalo::SlabHalo(MPI_Comm comm, LocalDomain domain, DistributedSettings settings,
                   std::optional<RunClock> restored_clock, bool forces_from_state)
    : comm_(comm), exchange_(comm), domain_(std::move(domain)), settings_(std::move(settings)),
      restored_clock_(std::move(restored_clock)), forces_from_state_(forces_from_state) {}

const SlabDecomposition& SlabHalo::slabs() const {
  if (!slabs_)
    throw Error("the decomposition is made by prepare()");
  return *slabs_;
}

template <class F>
void SlabHalo::with_domain(Simulation& sim, F&& f) {
  std::swap(domain_.particles(), sim.particles());
  struct GiveBack {
    SlabHalo& halo;
    Simulation& sim;
    ~GiveBack() {
      std::swap(halo.domain_.particles(), sim.particles());
      halo.owned_ = halo.domain_.owned(); // migration changes it
    }
  } give_back{*this, sim};
  f();
}

template <class F>
void SlabHalo::agreed(const char* what, F&& f) {
  std::exception_ptr failure;
  try {
    f();
  } catch (...) {
    failure = std::current_exception();
  }
  const int first = first_failed(comm_, rank(), size(), failure != nullptr);
  if (failure)
    std::rethrow_exception(failure);
  if (first < size())
    throw SimulationError(
        fmt::format("{}: failed on rank {} (its own error says why)", what, first));
}

void SlabHalo::agree(const char* what, const std::function<void()>& work) {
  agreed(what, work);
}

std::vector<double> SlabHalo::gather_sum(std::span<const double> mine) {
  const std::size_t n = mine.size();
  std::vector<double> all(n * static_cast<std::size_t>(size()));
  MPI_Allgather(mine.data(), static_cast<int>(n), MPI_DOUBLE, all.data(), static_cast<int>(n),
                MPI_DOUBLE, comm_);
  std::vector<double> sum(n, 0.0);
  for (std::size_t r = 0; r < static_cast<std::size_t>(size()); ++r) {
    for (std::size_t k = 0; k < n; ++k)
      sum[k] += all[r * n + k];
  }
  return sum;
}

bool SlabHalo::distribute(Simulation& sim) {
  if (slabs_) {
    // Prepared again (the lists were invalidated): the decomposition stays, the particles move.
    exchange_for_rebuild(sim);
    return false;
  }
  const GlobalFigures figures = global_figures(sim);
  decompose(sim, figures);
  spread(sim);
  agreed("prepare", [&] {
    if (restored_clock_)
      sim.set_clock(*restored_clock_);
    sim.set_wet_range(figures.wet_range_m);
  });
  // A restored run keeps the saved forces: they are the last step's, bit for bit.
  return std::exchange(forces_from_state_, false);
}

SlabHalo::GlobalFigures SlabHalo::global_figures(const Simulation& sim) {
  // The largest radius, the wet range (the rupture distance of the largest possible bridge
  // between the smallest wet particles, as Simulation::wet_range), the extent along the axis.
  const SimulationParameters& params = sim.parameters();
  const ParticleStore& mine = domain_.particles();
  constexpr double inf = std::numeric_limits<double>::infinity();
  // {max radius, max wet liquid, -min wet radius, -min coordinate, max coordinate}
  double f[5] = {0.0, 0.0, -inf, inf, -inf};
  for (std::size_t i = 0; i < domain_.owned(); ++i) {
    f[0] = std::max(f[0], mine.radius()[i]);
    if (mine.wet()[i]) {
      f[1] = std::max(f[1], mine.liquid_volume()[i]);
      f[2] = std::max(f[2], -mine.radius()[i]);
    }
    const double x = axis_coordinate(mine.position()[i], settings_.axis);
    f[3] = std::min(f[3], x);
    f[4] = std::max(f[4], x);
  }
  f[3] = -f[3];
  MPI_Allreduce(MPI_IN_PLACE, f, 5, MPI_DOUBLE, MPI_MAX, comm_);
  GlobalFigures g;
  g.max_radius_m = f[0];
  if (params.liquid.enabled && f[1] > 0.0) {
    const double r_min = -f[2];
    g.wet_range_m = rupture_distance(params.liquid.capillary, 2.0 * f[1], r_min, r_min);
  }
  g.lo_m = -f[3];
  g.hi_m = f[4];
  return g;
}

void SlabHalo::decompose(const Simulation& sim, const GlobalFigures& figures) {
  NeighborRange range;
  range.skin = sim.parameters().skin;
  range.wet_range = figures.wet_range_m;
  halo_m_ = halo_width_for(figures.max_radius_m, range);
  if (!(figures.lo_m <= figures.hi_m))
    throw Error("the distributed simulation has no particles");
  SlabSettings s;
  s.ranks = size();
  s.halo_width_m = halo_m_;
  s.axis = settings_.axis;
  s.rebalance_threshold = settings_.rebalance_threshold;
  // No particle may interact across both cuts of its slab (the cross pairs of the sweep).
  s.min_slab_width_m = 2.0 * halo_m_;
  if (settings_.initial_cuts_m.empty())
    slabs_ = SlabDecomposition::uniform(s, figures.lo_m, figures.hi_m);
  else
    slabs_ = SlabDecomposition(s, settings_.initial_cuts_m);
}

void SlabHalo::spread(Simulation& sim) {
  // The particles live in the simulation from here on; the domain borrows them for messages.
  std::swap(domain_.particles(), sim.particles());
  with_domain(sim, [&] {
    CommTimer timer(stats_.comm_seconds);
    if (settings_.initial_cuts_m.empty())
      exchange_.balance(*slabs_, domain_);
    stats_.sent += exchange_.migrate(domain_, *slabs_).sent;
    if (restored_clock_) {
      // A run continued from a portable state keeps its owned particles in id order, whatever
      // order they came in: the same start whether the state was gathered on rank 0 (a resumed
      // run) or left on the ranks (the canonical restart of an uninterrupted run).
      domain_.particles().sort_by_id();
    }
    stats_.imbalance = stats_.max_imbalance = exchange_.imbalance(domain_);
    exchange_.exchange_ghosts(domain_, *slabs_);
    exchange_.exchange_ghost_records(domain_);
  });
}

void SlabHalo::exchange_for_rebuild(Simulation& sim) {
  sim.collect_history(domain_.pair_history(), domain_.wall_history());
  with_domain(sim, [&] {
    CommTimer timer(stats_.comm_seconds);
    stats_.sent += exchange_.migrate(domain_, *slabs_).sent;
    const RebalanceReport r = exchange_.rebalance_if_needed(*slabs_, domain_);
    stats_.max_imbalance = std::max(stats_.max_imbalance, r.imbalance_before);
    stats_.imbalance = r.imbalance_after;
    stats_.rebalances += r.rebalanced ? 1 : 0;
    exchange_.exchange_ghosts(domain_, *slabs_);
    exchange_.exchange_ghost_records(domain_);
  });
}

void SlabHalo::rebuild_lists(Simulation& sim, bool migrate) {
  if (migrate)
    exchange_for_rebuild(sim);
  agreed(migrate ? "rebuild" : "prepare", [&] {
    sim.rebuild_lists_from(domain_.pair_history(), domain_.ghost_pair_history(),
                           domain_.wall_history());
  });
  domain_.pair_history().clear();
  domain_.wall_history().clear();
  if (migrate)
    ++stats_.rebuilds;
}

void SlabHalo::migrate_all(Simulation& sim) {
  sim.collect_history(domain_.pair_history(), domain_.wall_history());
  with_domain(sim, [&] {
    CommTimer timer(stats_.comm_seconds);
    stats_.sent += exchange_.migrate(domain_, *slabs_).sent;
  });
}

StabilityReport SlabHalo::stability(const Simulation& sim) {
  StabilityInputs in = sim.stability_inputs();
  constexpr double inf = std::numeric_limits<double>::infinity();
  // {-min mass, -min radius, lubrication max, capillary stiffness max}; an empty rank adds nothing.
  const bool empty = sim.particles().empty();
  double figures[4] = {empty ? -inf : -in.min_mass, empty ? -inf : -in.min_radius,
                       in.lubrication_gamma_max, in.capillary_stiffness_max};
  MPI_Allreduce(MPI_IN_PLACE, figures, 4, MPI_DOUBLE, MPI_MAX, comm_);
  in.min_mass = -figures[0];
  in.min_radius = -figures[1];
  in.lubrication_gamma_max = figures[2];
  in.capillary_stiffness_max = figures[3];
  return stability_report(in);
}

bool SlabHalo::after_drift(Simulation& sim, bool rebuild_here) {
  CommTimer timer(stats_.comm_seconds);
  // The ghosts' positions and velocities after their owners' first half-kick and drift.
  with_domain(sim, [&] { exchange_.update_ghosts(domain_); });
  // Every owned particle's displacement counts, on whatever rank: one decision for all.
  int rebuild = rebuild_here ? 1 : 0;
  MPI_Allreduce(MPI_IN_PLACE, &rebuild, 1, MPI_INT, MPI_MAX, comm_);
  return rebuild != 0;
}

void SlabHalo::after_second_kick(Simulation& sim) {
  CommTimer timer(stats_.comm_seconds);
  // The sweep of an owned-ghost pair needs the ghost's velocity after its second half-kick,
  // and its whole force and number of contacts (the exact pair step, docs/models.md).
  with_domain(sim, [&] { exchange_.update_ghost_velocities(domain_); });
  const auto counts = sim.contact_counts();
  values_.assign(counts.begin(), counts.end());
  with_domain(sim, [&] { exchange_.update_ghost_values(domain_, values_); });
  sim.set_ghost_contact_counts(values_);
}

void SlabHalo::between_sweep_halves(Simulation& sim) {
  CommTimer timer(stats_.comm_seconds);
  // The owned-ghost pairs' two passes need the ghosts' velocities after their owners' reverse
  // half over the owned pairs (ContactForces::dissipate_reverse_owned).
  with_domain(sim, [&] { exchange_.update_ghost_velocities(domain_); });
}

void SlabHalo::end_step(Simulation& sim) {
  std::exception_ptr failure;
  try {
    sim.check_state();
  } catch (...) {
    failure = std::current_exception();
  }
  // One reduction for both: the lowest failing rank (as size - rank, 0 for none) and whether a
  // bridge formed or broke anywhere (then every rank's bridge volumes change).
  int flags[2] = {failure ? size() - rank() : 0, sim.liquid_pending() ? 1 : 0};
  {
    CommTimer timer(stats_.comm_seconds);
    MPI_Allreduce(MPI_IN_PLACE, flags, 2, MPI_INT, MPI_MAX, comm_);
  }
  if (failure)
    std::rethrow_exception(failure);
  if (flags[0] > 0) {
    throw SimulationError(
        fmt::format("step {}: the run stopped on rank {} (its own error says why)",
                    sim.step_count(), size() - flags[0]));
  }
  if (flags[1] != 0)
    redistribute_liquid(sim);
}

void SlabHalo::redistribute_liquid(Simulation& sim) {
  // The messages count as communication, the rest as the liquid phase (Simulation's timers).
  const LiquidShare share = sim.liquid_share();
  if (sim.parameters().liquid.mode == LiquidMode::Global) {
    // V_b = the liquid of every wet particle holding a bridge / the number of bridges, both over
    // all ranks (each bridge counted by the rank owning its owner particle).
    const double mine[2] = {share.pool_m3, static_cast<double>(share.bridges)};
    std::vector<double> total;
    {
      CommTimer timer(stats_.comm_seconds);
      total = gather_sum(mine);
    }
    sim.set_bridge_volume(total[1] > 0.0 ? total[0] / total[1] : 0.0);
    return;
  }
  // Local mode: V_b = V_li/n_i + V_lj/n_j with each particle's bridge count from its owner.
  const auto counts = sim.bridge_counts();
  values_.assign(counts.begin(), counts.end());
  {
    CommTimer timer(stats_.comm_seconds);
    with_domain(sim, [&] { exchange_.update_ghost_values(domain_, values_); });
  }
  sim.set_local_bridge_volumes(values_);
}

} // namespace granudrum
