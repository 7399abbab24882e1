// DistributedSimulation (docs/mpi.md): Simulation::step with a SlabHalo on each rank, and the
// gathers of the whole run (particles, bridges, portable state, sums over the ranks).
#include "granudrum/parallel/mpi/distributed_simulation.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/parallel/particle_pack.hpp"

#include <limits>
#include <utility>

#include <fmt/format.h>

namespace granudrum {

void require_no_sweep_substeps(const SimulationParameters& params) {
  if (params.sweep_substeps != 1)
    throw Error(fmt::format("run.sweep_substeps = {}: a run on several MPI ranks has no substeps "
                            "of the sweep yet; set run.sweep_substeps = 1, or run it on one "
                            "process",
                            params.sweep_substeps));
}

namespace {

void require_implicit(const SimulationParameters& params) {
  if (params.scheme != DissipationScheme::Implicit)
    throw Error("the distributed step needs the implicit dissipative scheme");
  require_no_sweep_substeps(params);
}

/// The saved decomposition, when it was made for this many ranks (else balanced afresh).
DistributedSettings with_saved_cuts(MPI_Comm comm, DistributedSettings settings,
                                    std::vector<double> cuts_m) {
  int ranks = 1;
  MPI_Comm_size(comm, &ranks);
  if (cuts_m.size() + 1 == static_cast<std::size_t>(ranks))
    settings.initial_cuts_m = std::move(cuts_m);
  return settings;
}

} // namespace

DistributedSimulation::DistributedSimulation(MPI_Comm comm, ParticleStore particles,
                                             SimulationParameters params,
                                             DistributedSettings settings)
    : comm_(comm), sim_(ParticleStore{}, params, true),
      halo_(sim_.emplace_halo<SlabHalo>(comm, LocalDomain(std::move(particles)),
                                        std::move(settings))) {
  require_implicit(params);
}

DistributedSimulation::DistributedSimulation(MPI_Comm comm, PortableState share,
                                             SimulationParameters params, bool forces_from_state,
                                             DistributedSettings settings)
    : comm_(comm), sim_(ParticleStore{}, params, true),
      halo_(sim_.emplace_halo<SlabHalo>(
          comm,
          LocalDomain(std::move(share.particles), std::move(share.pairs), std::move(share.walls)),
          with_saved_cuts(comm, std::move(settings), std::move(share.cuts_m)),
          std::move(share.clock), forces_from_state)) {
  require_implicit(params);
}

void DistributedSimulation::prepare() {
  if (!sim_.ready())
    sim_.prepare();
}

void DistributedSimulation::step() {
  if (released_)
    throw Error("the distributed simulation was released; continue from its shares");
  sim_.step();
}

void DistributedSimulation::run(std::uint64_t steps) {
  for (std::uint64_t s = 0; s < steps; ++s)
    step();
}

std::string DistributedSimulation::gather_bytes(const std::string& mine) {
  CommTimer timer(halo_.comm_seconds());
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
  state.cuts_m.assign(slabs().cuts().begin(), slabs().cuts().end());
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
  if (released_)
    throw Error("release_local_state: the simulation was already released");
  prepare();
  halo_.migrate_all(sim_);
  released_ = true;
  PortableState share;
  share.clock = sim_.clock();
  share.cuts_m.assign(slabs().cuts().begin(), slabs().cuts().end());
  std::swap(share.particles, sim_.particles());
  share.particles.truncate(halo_.domain().owned());
  share.pairs = std::move(halo_.domain().pair_history());
  share.walls = std::move(halo_.domain().wall_history());
  return share;
}

void DistributedSimulation::gather_particles(ParticleStore& all) {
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
  return halo_.stability(sim_);
}

std::size_t DistributedSimulation::global_count() {
  unsigned long long n = owned();
  MPI_Allreduce(MPI_IN_PLACE, &n, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm_);
  return static_cast<std::size_t>(n);
}

LiquidBalance DistributedSimulation::liquid_balance() {
  const LiquidBalance b = sim_.liquid_balance(); // this rank's share
  const double mine[3] = {b.in_bridges, b.on_particles, static_cast<double>(b.bridges)};
  const std::vector<double> total = halo_.gather_sum(mine);
  LiquidBalance sum;
  sum.in_bridges = total[0];
  sum.on_particles = total[1];
  sum.bridges = static_cast<std::size_t>(total[2]);
  return sum;
}

Energies DistributedSimulation::energies() {
  const Energies e = sim_.energies(); // this rank's share
  const double mine[4] = {e.translational, e.rotational, e.gravitational, e.elastic};
  const std::vector<double> total = halo_.gather_sum(mine);
  return {total[0], total[1], total[2], total[3]};
}

Vec3 DistributedSimulation::momentum() {
  const ParticleStore& p = sim_.particles();
  Vec3 mine{};
  for (std::size_t i = 0; i < owned(); ++i)
    mine += p.velocity()[i] * p.mass()[i];
  const double values[3] = {mine.x, mine.y, mine.z};
  const std::vector<double> total = halo_.gather_sum(values);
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
