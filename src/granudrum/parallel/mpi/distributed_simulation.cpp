// The distributed step (docs/mpi.md): Simulation's phases on each rank with, between them, the
// ghost updates, the collective rebuild (migration, rebalance, ghosts, history) and the liquid.
#include "granudrum/parallel/mpi/distributed_simulation.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/parallel/particle_pack.hpp"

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

DistributedSimulation::DistributedSimulation(MPI_Comm comm, PortableState share,
                                             SimulationParameters params, bool forces_from_state,
                                             DistributedSettings settings)
    : comm_(comm), exchange_(comm), sim_(ParticleStore{}, params, true),
      domain_(std::move(share.particles), std::move(share.pairs), std::move(share.walls)),
      settings_(settings), restored_clock_(std::move(share.clock)),
      forces_from_state_(forces_from_state) {
  if (params.scheme != DissipationScheme::Implicit)
    throw Error("the distributed step needs the implicit dissipative scheme");
  // The saved decomposition, when it was made for this many ranks (else balanced afresh).
  if (share.cuts_m.size() + 1 == static_cast<std::size_t>(exchange_.size()))
    settings_.initial_cuts_m = std::move(share.cuts_m);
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
  agreed("prepare", [&] {
    if (restored_clock_)
      sim_.set_clock(*restored_clock_);
    sim_.set_owned_count(domain_.owned());
    sim_.set_wet_range(wet_range);
  });
  // Collective: the same report on every rank, before any bridge of the new lists exists.
  stability().require_stable();
  agreed("prepare", [&] {
    sim_.rebuild_lists_from(domain_.pair_history(), domain_.ghost_pair_history(),
                            domain_.wall_history());
    // A restored run keeps the saved forces: they are the last step's, bit for bit.
    if (!forces_from_state_)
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
  if (released_)
    throw Error("the distributed simulation was released; continue from its shares");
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
    // The sweep of an owned-ghost pair needs the ghost's velocity after its second half-kick,
    // and its whole force and number of contacts (the exact pair step, docs/models.md).
    with_domain([&] { exchange_.update_ghost_velocities(domain_); });
    const auto counts = sim_.contact_counts();
    values_.assign(counts.begin(), counts.end());
    with_domain([&] { exchange_.update_ghost_values(domain_, values_); });
    sim_.set_ghost_contact_counts(values_);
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
  // The messages count as communication, the rest as the liquid phase (Simulation's timers).
  const LiquidShare share = sim_.liquid_share();
  if (sim_.parameters().liquid.mode == LiquidMode::Global) {
    // V_b = the liquid of every wet particle holding a bridge / the number of bridges, both over
    // all ranks (each bridge counted by the rank owning its owner particle).
    const double mine[2] = {share.pool_m3, static_cast<double>(share.bridges)};
    std::vector<double> total;
    {
      CommTimer timer(stats_.comm_seconds);
      total = gather_sum(mine);
    }
    sim_.set_bridge_volume(total[1] > 0.0 ? total[0] / total[1] : 0.0);
    return;
  }
  // Local mode: V_b = V_li/n_i + V_lj/n_j with each particle's bridge count from its owner.
  const auto counts = sim_.bridge_counts();
  values_.assign(counts.begin(), counts.end());
  {
    CommTimer timer(stats_.comm_seconds);
    with_domain([&] { exchange_.update_ghost_values(domain_, values_); });
  }
  sim_.set_local_bridge_volumes(values_);
}

std::string DistributedSimulation::gather_bytes(const std::string& mine) {
  CommTimer timer(stats_.comm_seconds);
  // Counts first, then the bytes; MPI counts are ints, so a rank's share is limited to 2 GiB.
  if (mine.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw Error("a rank's share of the gathered state exceeds 2 GiB; use more ranks");
  const int n = static_cast<int>(mine.size());
  std::vector<int> counts(static_cast<std::size_t>(size())), displs(counts.size());
  MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, comm_);
  std::string all;
  if (rank() == 0) {
    std::size_t total = 0;
    for (std::size_t r = 0; r < counts.size(); ++r) {
      if (total > static_cast<std::size_t>(std::numeric_limits<int>::max()))
        throw Error("the gathered state exceeds 2 GiB");
      displs[r] = static_cast<int>(total);
      total += static_cast<std::size_t>(counts[r]);
    }
    all.resize(total);
  }
  MPI_Gatherv(mine.data(), n, MPI_BYTE, all.data(), counts.data(), displs.data(), MPI_BYTE, 0,
              comm_);
  return all;
}

PortableState DistributedSimulation::export_state() {
  if (!prepared_)
    prepare();
  PortableState mine;
  sim_.collect_history(mine.pairs, mine.walls);
  BinaryWriter out;
  put_pack_count(out, owned());
  const ParticleStore& p = sim_.particles();
  for (std::size_t i = 0; i < owned(); ++i)
    pack_particle(out, p, i);
  put_pack_count(out, mine.pairs.size());
  for (const PairHistoryRecord& r : mine.pairs)
    pack_record(out, r);
  put_pack_count(out, mine.walls.size());
  for (const WallHistoryRecord& r : mine.walls)
    pack_record(out, r);
  const std::string all = gather_bytes(out.bytes());
  PortableState state;
  state.clock = sim_.clock();
  state.cuts_m.assign(slabs_->cuts().begin(), slabs_->cuts().end());
  if (rank() == 0) {
    BinaryReader in(all, "the gathered state");
    for (int r = 0; r < size(); ++r) {
      const std::size_t n = get_pack_count(in, packed_particle_bytes);
      for (std::size_t k = 0; k < n; ++k)
        unpack_particle(in, state.particles);
      const std::size_t n_pairs = get_pack_count(in, packed_pair_record_bytes);
      for (std::size_t k = 0; k < n_pairs; ++k)
        state.pairs.push_back(unpack_pair_record(in));
      const std::size_t n_walls = get_pack_count(in, packed_wall_record_bytes);
      for (std::size_t k = 0; k < n_walls; ++k)
        state.walls.push_back(unpack_wall_record(in));
    }
    state.sort();
  }
  return state;
}

PortableState DistributedSimulation::release_local_state() {
  if (!prepared_)
    prepare();
  if (released_)
    throw Error("release_local_state: the simulation was already released");
  sim_.collect_history(domain_.pair_history(), domain_.wall_history());
  with_domain([&] {
    CommTimer timer(stats_.comm_seconds);
    stats_.sent += exchange_.migrate(domain_, *slabs_).sent;
  });
  released_ = true;
  PortableState share;
  share.clock = sim_.clock();
  share.cuts_m.assign(slabs_->cuts().begin(), slabs_->cuts().end());
  std::swap(share.particles, sim_.particles());
  share.particles.truncate(domain_.owned());
  share.pairs = std::move(domain_.pair_history());
  share.walls = std::move(domain_.wall_history());
  return share;
}

void DistributedSimulation::gather_particles(ParticleStore& all) {
  if (!prepared_)
    prepare();
  BinaryWriter out;
  const ParticleStore& p = sim_.particles();
  for (std::size_t i = 0; i < owned(); ++i)
    pack_particle(out, p, i);
  const std::string bytes = gather_bytes(out.bytes());
  all.clear();
  if (rank() != 0)
    return;
  BinaryReader in(bytes, "the gathered particles");
  all.reserve(bytes.size() / packed_particle_bytes);
  while (!in.at_end())
    unpack_particle(in, all);
  all.sort_by_id();
}

void DistributedSimulation::gather_bridged_pairs(
    std::vector<std::pair<ParticleId, ParticleId>>& pairs) {
  // A cross pair is in the lists of both ranks: it is counted where its owner row is owned.
  BinaryWriter out;
  const auto ids = sim_.particles().id();
  const auto history = sim_.pair_history();
  for (const WetSlot& w : sim_.wet_slots()) {
    if (w.i < owned() && history[w.slot].bridged()) {
      out.put(ids[w.i]);
      out.put(ids[w.j]);
    }
  }
  const std::string bytes = gather_bytes(out.bytes());
  pairs.clear();
  if (rank() != 0)
    return;
  BinaryReader in(bytes, "the gathered bridges");
  while (!in.at_end()) {
    const auto a = in.get<ParticleId>();
    pairs.emplace_back(a, in.get<ParticleId>());
  }
}

StabilityReport DistributedSimulation::stability() {
  StabilityInputs in = sim_.stability_inputs();
  constexpr double inf = std::numeric_limits<double>::infinity();
  // {-min mass, -min radius, lubrication max, capillary stiffness max}; an empty rank adds nothing.
  const bool empty = sim_.particles().empty();
  double figures[4] = {empty ? -inf : -in.min_mass, empty ? -inf : -in.min_radius,
                       in.lubrication_gamma_max, in.capillary_stiffness_max};
  MPI_Allreduce(MPI_IN_PLACE, figures, 4, MPI_DOUBLE, MPI_MAX, comm_);
  in.min_mass = -figures[0];
  in.min_radius = -figures[1];
  in.lubrication_gamma_max = figures[2];
  in.capillary_stiffness_max = figures[3];
  return stability_report(in);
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

std::size_t DistributedSimulation::wall_contacts() {
  unsigned long long n = sim_.wall_contacts();
  MPI_Allreduce(MPI_IN_PLACE, &n, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm_);
  return static_cast<std::size_t>(n);
}

std::size_t DistributedSimulation::pair_contacts() {
  unsigned long long n = sim_.pair_contacts();
  MPI_Allreduce(MPI_IN_PLACE, &n, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm_);
  return static_cast<std::size_t>(n);
}

} // namespace granudrum
