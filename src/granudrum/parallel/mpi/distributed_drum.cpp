// MpiRunComm and DistributedDrumEngine: the drum run's processes and engine on MPI ranks.
#include "granudrum/parallel/mpi/distributed_drum.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/io/simulation_state.hpp"
#include "granudrum/parallel/mpi/mpi_context.hpp"

#include <algorithm>
#include <cstdlib>
#include <exception>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <numeric>
#include <thread>

namespace granudrum {

MpiRunComm::MpiRunComm(MPI_Comm comm, DistributedSettings settings)
    : comm_(comm), settings_(std::move(settings)) {
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &size_);
}

void MpiRunComm::on_writer(const std::function<void()>& work) {
  std::exception_ptr failure;
  if (rank_ == 0) {
    try {
      work();
    } catch (...) {
      failure = std::current_exception();
    }
  }
  int failed = failure ? 1 : 0;
  MPI_Bcast(&failed, 1, MPI_INT, 0, comm_);
  if (failure)
    std::rethrow_exception(failure);
  if (failed)
    throw PeerStopped("rank 0 stopped the run (it reports why)");
}

void MpiRunComm::broadcast(std::string& bytes) {
  broadcast_bytes(comm_, bytes);
}

bool MpiRunComm::any(bool flag) {
  int value = flag ? 1 : 0;
  MPI_Allreduce(MPI_IN_PLACE, &value, 1, MPI_INT, MPI_MAX, comm_);
  return value != 0;
}

std::unique_ptr<DrumEngine> MpiRunComm::make_engine(ParticleStore particles,
                                                    const SimulationParameters& params, Wall drum) {
  SimulationParameters mine = params;
  if (mine.threads == 0 && std::getenv("OMP_NUM_THREADS") == nullptr) {
    // "All cores" on one process means this node's cores shared by its ranks: each rank taking
    // every core would oversubscribe the node, and a rank waiting for a descheduled one spins.
    MPI_Comm node;
    MPI_Comm_split_type(comm_, MPI_COMM_TYPE_SHARED, rank_, MPI_INFO_NULL, &node);
    int ranks_here = 1;
    MPI_Comm_size(node, &ranks_here);
    MPI_Comm_free(&node);
    const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
    mine.threads = std::max(1, cores / std::max(1, ranks_here));
  }
  return std::make_unique<DistributedDrumEngine>(*this, comm_, std::move(particles), mine,
                                                 std::move(drum), settings_);
}

DistributedDrumEngine::DistributedDrumEngine(MpiRunComm& processes, MPI_Comm comm,
                                             ParticleStore particles,
                                             const SimulationParameters& params, Wall drum,
                                             DistributedSettings settings)
    : processes_(processes), comm_(comm), params_(params), drum_(std::move(drum)),
      settings_(std::move(settings)), particle_count_(particles.size()),
      whole_bed_(std::move(particles)) {
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &size_);
  if (params_.scheme != DissipationScheme::Implicit) {
    throw Error("a run on several MPI ranks needs the implicit dissipative scheme "
                "(run.scheme = \"implicit\"), or run it on one process");
  }
  require_no_sweep_substeps(params_); // before the bed is cut, not at the first step
}

void DistributedDrumEngine::modify_particles(const std::function<void(ParticleStore&)>& change) {
  if (!sim_) {
    change(*whole_bed_); // every rank, the same bed: the same result
    return;
  }
  PortableState state = sim_->export_state();
  processes_.on_writer([&] { change(state.particles); });
  restart_from(std::move(state), false); // the changed particles need new forces
  canonical_ = false;
}

void DistributedDrumEngine::prepare() {
  if (sim_)
    return;
  // Each rank starts with a contiguous block of the bed; the decomposition then moves every
  // particle to its slab.
  ParticleStore mine = std::move(*whole_bed_);
  whole_bed_.reset();
  const std::size_t n = mine.size();
  const std::size_t begin = n * static_cast<std::size_t>(rank_) / static_cast<std::size_t>(size_);
  const std::size_t end = n * static_cast<std::size_t>(rank_ + 1) / static_cast<std::size_t>(size_);
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::rotate(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(begin),
              order.begin() + static_cast<std::ptrdiff_t>(end));
  mine.permute(order);
  mine.truncate(end - begin);
  sim_ = std::make_unique<DistributedSimulation>(comm_, std::move(mine), params_, settings_);
  sim_->add_wall(drum_);
  sim_->prepare();
}

namespace {

/// Adds the counters of `more` (a later simulation of the same run) to `total`.
void accumulate(DistributedStats& total, const DistributedStats& more) {
  total.rebuilds += more.rebuilds;
  total.sent += more.sent;
  total.rebalances += more.rebalances;
  total.max_imbalance = std::max(total.max_imbalance, more.max_imbalance);
  total.comm_seconds += more.comm_seconds;
  total.imbalance = more.imbalance;
}

} // namespace

void DistributedDrumEngine::continue_from(PortableState share, bool forces_from_state) {
  if (sim_) {
    const Simulation& s = sim_->simulation();
    for (std::size_t k = 0; k < retired_phase_seconds_.size(); ++k)
      retired_phase_seconds_[k] += s.timers().seconds(static_cast<Phase>(k));
    retired_builds_ += s.neighbor_list().builds();
    accumulate(retired_stats_, sim_->stats());
    sim_.reset();
  }
  sim_ = std::make_unique<DistributedSimulation>(comm_, std::move(share), params_,
                                                 forces_from_state, settings_);
  sim_->add_wall(drum_);
  sim_->prepare();
  ++restarts_;
}

void DistributedDrumEngine::restart_from(PortableState state, bool forces_from_state) {
  if (rank_ != 0) {
    // Only rank 0's copy counts: every rank starts from the same bits, as a resumed run does.
    state.particles.clear();
    state.pairs.clear();
    state.walls.clear();
  }
  continue_from(std::move(state), forces_from_state);
}

void DistributedDrumEngine::restart_canonical() {
  continue_from(sim_->release_local_state(), true);
  canonical_ = true;
}

void DistributedDrumEngine::run(std::uint64_t steps) {
  prepare();
  if (!canonical_)
    restart_canonical();
  canonical_ = false;
  sim_->run(steps);
}

std::uint64_t DistributedDrumEngine::step_count() const {
  return sim_ ? sim_->simulation().step_count() : 0;
}

double DistributedDrumEngine::time() const {
  return sim_ ? sim_->simulation().time() : 0.0;
}

const ParticleStore* DistributedDrumEngine::gather_particles() {
  if (!sim_)
    return rank_ == 0 ? &*whole_bed_ : nullptr;
  sim_->gather_particles(gathered_);
  return rank_ == 0 ? &gathered_ : nullptr;
}

void DistributedDrumEngine::gather_bonds(std::vector<GranuleTracker::Bond>& bonds) {
  prepare();
  sim_->gather_bridged_pairs(pairs_);
  bonds.clear();
  for (const auto& [a, b] : pairs_)
    bonds.push_back({a, b});
}

Energies DistributedDrumEngine::energies() {
  prepare();
  return sim_->energies();
}

LiquidBalance DistributedDrumEngine::liquid_balance() {
  prepare();
  return sim_->liquid_balance();
}

std::size_t DistributedDrumEngine::pair_contacts() {
  prepare();
  return sim_->pair_contacts();
}

std::size_t DistributedDrumEngine::wall_contacts() {
  prepare();
  return sim_->wall_contacts();
}

StabilityReport DistributedDrumEngine::stability() {
  if (sim_)
    return sim_->stability();
  // Before the decomposition every rank holds the whole bed: the one-process report.
  Simulation whole(*whole_bed_, params_);
  whole.add_wall(drum_);
  return whole.stability();
}

const Wall& DistributedDrumEngine::drum_wall() const {
  return sim_ ? sim_->simulation().walls()[0] : drum_;
}

void DistributedDrumEngine::save_state(BinaryWriter& out) {
  prepare();
  const PortableState state = sim_->export_state();
  if (rank_ == 0)
    state.save(out);
  // The next run() starts with the canonical restart, as a run resumed from this state does.
}

void DistributedDrumEngine::load_state(BinaryReader& in) {
  // Every rank reads the same bytes (the writer broadcast them), so every rank knows the clock.
  PortableState state;
  if (PortableState::next_is_portable(in)) {
    state = PortableState::load(in);
  } else {
    // The exact state of a one-process run: loaded into a one-process simulation, then made
    // portable.
    Simulation one(ParticleStore{}, params_, true);
    one.add_wall(drum_);
    load_simulation_state(in, one);
    state = one.export_state();
  }
  particle_count_ = state.particles.size();
  whole_bed_.reset();
  restart_from(std::move(state), true);
  canonical_ = true;
}

bool DistributedDrumEngine::save_failed_state(BinaryWriter& out) const {
  (void)out; // the state of a failed distributed run would need a collective gather
  return false;
}

const std::optional<Diagnostic>& DistributedDrumEngine::diagnostic() const {
  return sim_ ? sim_->simulation().diagnostic() : no_diagnostic_;
}

double DistributedDrumEngine::phase_seconds(Phase phase) const {
  const double now = sim_ ? sim_->simulation().timers().seconds(phase) : 0.0;
  return retired_phase_seconds_[static_cast<std::size_t>(phase)] + now;
}

std::uint64_t DistributedDrumEngine::neighbor_builds() const {
  return retired_builds_ + (sim_ ? sim_->simulation().neighbor_list().builds() : 0);
}

const DistributedSimulation& DistributedDrumEngine::distributed() const {
  if (!sim_)
    throw Error("the distributed simulation is made by prepare()");
  return *sim_;
}

void DistributedDrumEngine::describe(nlohmann::json& summary) const {
  DistributedStats total = retired_stats_;
  if (sim_)
    accumulate(total, sim_->stats());
  summary["mpi"] = {{"ranks", size_},
                    {"threads_per_rank", params_.threads},
                    {"imbalance", total.imbalance},
                    {"max_imbalance", total.max_imbalance},
                    {"rebalances", total.rebalances},
                    {"collective_rebuilds", total.rebuilds},
                    {"particles_migrated_by_rank0", total.sent},
                    {"rank0_comm_seconds", total.comm_seconds},
                    {"redistributions", restarts_},
                    {"note", "phase_seconds and neighbor_builds are rank 0's"}};
}

} // namespace granudrum
