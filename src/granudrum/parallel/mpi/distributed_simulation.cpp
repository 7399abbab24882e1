// The distributed step (docs/mpi.md): Simulation's phases on each rank with, between them, the
// ghost updates, the collective rebuild (migration, rebalance, ghosts, history) and the liquid.
#include "granudrum/parallel/mpi/distributed_simulation.hpp"

#include "granudrum/core/error.hpp"

#include <algorithm>
#include <chrono>
#include <exception>
#include <fmt/format.h>
#include <limits>
#include <utility>

namespace granudrum {

namespace {

/// Times a scope into a seconds counter.
class CommTimer {
public:
  explicit CommTimer(double& seconds)
      : seconds_(seconds), start_(std::chrono::steady_clock::now()) {}
  ~CommTimer() {
    seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  CommTimer(const CommTimer&) = delete;
  CommTimer& operator=(const CommTimer&) = delete;

private:
  double& seconds_;
  std::chrono::steady_clock::time_point start_;
};

/// The lowest failing rank, or `size` when none failed.
int first_failed(MPI_Comm comm, int rank, int size, bool failed) {
  int first = failed ? rank : size;
  MPI_Allreduce(MPI_IN_PLACE, &first, 1, MPI_INT, MPI_MIN, comm);
  return first;
}

} // namespace

DistributedSimulation::DistributedSimulation(MPI_Comm comm, ParticleStore particles,
                                             SimulationParameters params,
                                             DistributedSettings settings)
    : comm_(comm), exchange_(comm), sim_(ParticleStore{}, params, true),
      domain_(std::move(particles)), settings_(settings) {
  if (params.scheme != DissipationScheme::Implicit)
    throw Error("the distributed step needs the implicit dissipative scheme");
}

const SlabDecomposition& DistributedSimulation::slabs() const {
  if (!slabs_)
    throw Error("the decomposition is made by prepare()");
  return *slabs_;
}

template <class F>
void DistributedSimulation::with_domain(F&& f) {
  std::swap(domain_.particles(), sim_.particles());
  struct GiveBack {
    LocalDomain& domain;
    Simulation& sim;
    ~GiveBack() { std::swap(domain.particles(), sim.particles()); }
  } give_back{domain_, sim_};
  f();
}

template <class F>
void DistributedSimulation::agreed(const char* what, F&& f) {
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

std::vector<double> DistributedSimulation::gather_sum(std::span<const double> mine) {
  // Every rank's values, summed in rank order on every rank: the same bits everywhere, whatever
  // reduction algorithm the MPI library picks.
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

void DistributedSimulation::prepare() {
  if (prepared_)
    return; // the decomposition is made once; rebuilds and rebalances keep it up
  const SimulationParameters& params = sim_.parameters();
  // The global figures every rank must share: the largest radius, the wet range (the rupture
  // distance of the largest possible bridge between the smallest wet particles, as
  // Simulation::wet_range), the extent along the axis.
  const ParticleStore& mine = domain_.particles();
  const SlabAxis axis = settings_.axis;
  constexpr double inf = std::numeric_limits<double>::infinity();
  // {max radius, max wet liquid, -min wet radius, -min coordinate, max coordinate}
  double figures[5] = {0.0, 0.0, -inf, inf, -inf};
  for (std::size_t i = 0; i < domain_.owned(); ++i) {
    figures[0] = std::max(figures[0], mine.radius()[i]);
    if (mine.wet()[i]) {
      figures[1] = std::max(figures[1], mine.liquid_volume()[i]);
      figures[2] = std::max(figures[2], -mine.radius()[i]);
    }
    const double x = axis_coordinate(mine.position()[i], axis);
    figures[3] = std::min(figures[3], x);
    figures[4] = std::max(figures[4], x);
  }
  figures[3] = -figures[3];
  MPI_Allreduce(MPI_IN_PLACE, figures, 5, MPI_DOUBLE, MPI_MAX, comm_);
  double wet_range = 0.0;
  if (params.liquid.enabled && figures[1] > 0.0) {
    const double r_min = -figures[2];
    wet_range = rupture_distance(params.liquid.capillary, 2.0 * figures[1], r_min, r_min);
  }
  NeighborRange range;
  range.skin = params.skin;
  range.wet_range = wet_range;
  halo_m_ = halo_width_for(figures[0], range);
  const double lo = -figures[3], hi = figures[4];
  if (!(lo <= hi))
    throw Error("the distributed simulation has no particles");
  SlabSettings s;
  s.ranks = size();
  s.halo_width_m = halo_m_;
  s.axis = axis;
  s.rebalance_threshold = settings_.rebalance_threshold;
  // No particle may interact across both cuts of its slab (the cross pairs of the sweep).
  s.min_slab_width_m = 2.0 * halo_m_;
  if (settings_.initial_cuts_m.empty())
    slabs_ = SlabDecomposition::uniform(s, lo, hi);
  else
    slabs_ = SlabDecomposition(s, settings_.initial_cuts_m);
  // The particles live in the simulation from here on; the domain borrows them for messages.
  std::swap(domain_.particles(), sim_.particles());
  with_domain([&] {
    CommTimer timer(stats_.comm_seconds);
    if (settings_.initial_cuts_m.empty())
      exchange_.balance(*slabs_, domain_);
    stats_.sent += exchange_.migrate(domain_, *slabs_).sent;
    stats_.imbalance = stats_.max_imbalance = exchange_.imbalance(domain_);
    exchange_.exchange_ghosts(domain_, *slabs_);
    exchange_.exchange_ghost_records(domain_);
  });
  agreed("prepare", [&] {
    sim_.set_owned_count(domain_.owned());
    sim_.set_wet_range(wet_range);
    sim_.stability().require_stable();
    sim_.rebuild_lists_from(domain_.pair_history(), domain_.ghost_pair_history(),
                            domain_.wall_history());
    sim_.compute_step_forces(0.0); // springs are not advanced by a force evaluation
  });
  domain_.pair_history().clear();
  domain_.wall_history().clear();
  finish_step();
  sim_.mark_prepared();
  prepared_ = true;
}

void DistributedSimulation::rebuild() {
  sim_.collect_history(domain_.pair_history(), domain_.wall_history());
  with_domain([&] {
    CommTimer timer(stats_.comm_seconds);
    stats_.sent += exchange_.migrate(domain_, *slabs_).sent;
    const RebalanceReport r = exchange_.rebalance_if_needed(*slabs_, domain_);
    stats_.max_imbalance = std::max(stats_.max_imbalance, r.imbalance_before);
    stats_.imbalance = r.imbalance_after;
    stats_.rebalances += r.rebalanced ? 1 : 0;
    exchange_.exchange_ghosts(domain_, *slabs_);
    exchange_.exchange_ghost_records(domain_);
  });
  agreed("rebuild", [&] {
    sim_.set_owned_count(domain_.owned());
    sim_.rebuild_lists_from(domain_.pair_history(), domain_.ghost_pair_history(),
                            domain_.wall_history());
  });
  domain_.pair_history().clear();
  domain_.wall_history().clear();
  ++stats_.rebuilds;
}

void DistributedSimulation::step() {
  if (!prepared_)
    prepare();
  const double max_displacement = sim_.kick_and_drift();
  int rebuild_needed = 0;
  {
    CommTimer timer(stats_.comm_seconds);
    // The ghosts' positions and velocities after their owners' first half-kick and drift.
    with_domain([&] { exchange_.update_ghosts(domain_); });
    // Every owned particle's displacement counts, on whatever rank: one decision for all.
    rebuild_needed = sim_.needs_rebuild(max_displacement) ? 1 : 0;
    MPI_Allreduce(MPI_IN_PLACE, &rebuild_needed, 1, MPI_INT, MPI_MAX, comm_);
  }
  if (rebuild_needed)
    rebuild();
  sim_.compute_step_forces(sim_.parameters().dt);
  sim_.second_kick();
  {
    CommTimer timer(stats_.comm_seconds);
    // The sweep of an owned-ghost pair needs the ghost's velocity after its second half-kick.
    with_domain([&] { exchange_.update_ghost_velocities(domain_); });
  }
  sim_.dissipate();
  finish_step();
}

void DistributedSimulation::run(std::uint64_t steps) {
  for (std::uint64_t s = 0; s < steps; ++s)
    step();
}

void DistributedSimulation::finish_step() {
  std::exception_ptr failure;
  try {
    sim_.check_state();
  } catch (...) {
    failure = std::current_exception();
  }
  // One reduction for both: the lowest failing rank (as size - rank, 0 for none) and whether a
  // bridge formed or broke anywhere (then every rank's bridge volumes change).
  int flags[2] = {failure ? size() - rank() : 0, sim_.liquid_pending() ? 1 : 0};
  {
    CommTimer timer(stats_.comm_seconds);
    MPI_Allreduce(MPI_IN_PLACE, flags, 2, MPI_INT, MPI_MAX, comm_);
  }
  if (failure)
    std::rethrow_exception(failure);
  if (flags[0] > 0) {
    throw SimulationError(
        fmt::format("step {}: the run stopped on rank {} (its own error says why)",
                    sim_.step_count(), size() - flags[0]));
  }
  if (flags[1] != 0)
    redistribute_liquid();
}

void DistributedSimulation::redistribute_liquid() {
  CommTimer timer(stats_.comm_seconds);
  const LiquidShare share = sim_.liquid_share();
  if (sim_.parameters().liquid.mode == LiquidMode::Global) {
    // V_b = the liquid of every wet particle holding a bridge / the number of bridges, both over
    // all ranks (each bridge counted by the rank owning its owner particle).
    const double mine[2] = {share.pool_m3, static_cast<double>(share.bridges)};
    const std::vector<double> total = gather_sum(mine);
    sim_.set_bridge_volume(total[1] > 0.0 ? total[0] / total[1] : 0.0);
    return;
  }
  // Local mode: V_b = V_li/n_i + V_lj/n_j with each particle's bridge count from its owner.
  const auto counts = sim_.bridge_counts();
  values_.assign(counts.begin(), counts.end());
  with_domain([&] { exchange_.update_ghost_values(domain_, values_); });
  sim_.set_local_bridge_volumes(values_);
}

std::size_t DistributedSimulation::global_count() {
  unsigned long long n = owned();
  MPI_Allreduce(MPI_IN_PLACE, &n, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm_);
  return static_cast<std::size_t>(n);
}

LiquidBalance DistributedSimulation::liquid_balance() {
  const LiquidBalance b = sim_.liquid_balance(); // this rank's share
  const double mine[3] = {b.in_bridges, b.on_particles, static_cast<double>(b.bridges)};
  const std::vector<double> total = gather_sum(mine);
  LiquidBalance sum;
  sum.in_bridges = total[0];
  sum.on_particles = total[1];
  sum.bridges = static_cast<std::size_t>(total[2]);
  return sum;
}

Energies DistributedSimulation::energies() {
  const Energies e = sim_.energies(); // this rank's share
  const double mine[4] = {e.translational, e.rotational, e.gravitational, e.elastic};
  const std::vector<double> total = gather_sum(mine);
  return {total[0], total[1], total[2], total[3]};
}

Vec3 DistributedSimulation::momentum() {
  const ParticleStore& p = sim_.particles();
  Vec3 mine{};
  for (std::size_t i = 0; i < owned(); ++i)
    mine += p.velocity()[i] * p.mass()[i];
  const double values[3] = {mine.x, mine.y, mine.z};
  const std::vector<double> total = gather_sum(values);
  return {total[0], total[1], total[2]};
}

std::size_t DistributedSimulation::pair_contacts() {
  unsigned long long n = sim_.pair_contacts();
  MPI_Allreduce(MPI_IN_PLACE, &n, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm_);
  return static_cast<std::size_t>(n);
}

} // namespace granudrum
