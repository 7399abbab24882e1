// The distributed bench (docs/benchmarks.md, docs/cluster.md): rank 0 prepares and sends the
// bed, every rank steps its slab, and the ranks' timings are reduced onto rank 0's result.
#include "harness/distributed_bench.hpp"

#include "granudrum/analysis/bed_measures.hpp"
#include "granudrum/core/binary_io.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/parallel/local_domain.hpp"
#include "granudrum/parallel/mpi/distributed_simulation.hpp"
#include "granudrum/parallel/mpi/mpi_context.hpp"
#include "granudrum/parallel/particle_pack.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sim/drum_setup.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <fmt/format.h>
#include <numeric>
#include <string>
#include <utility>

namespace granudrum::bench {

namespace {

int rank_in(MPI_Comm comm) {
  int r = 0;
  MPI_Comm_rank(comm, &r);
  return r;
}

int size_of(MPI_Comm comm) {
  int s = 1;
  MPI_Comm_size(comm, &s);
  return s;
}

// MPI counts are ints: large buffers (a 1e6-particle bed is 157 MB packed) go in pieces.
constexpr std::size_t max_piece_bytes = std::size_t{1} << 30;

void send_bytes(MPI_Comm comm, const std::string& bytes, int to) {
  unsigned long long n = bytes.size();
  MPI_Send(&n, 1, MPI_UNSIGNED_LONG_LONG, to, 0, comm);
  for (std::size_t at = 0; at < bytes.size(); at += max_piece_bytes) {
    const std::size_t piece = std::min(max_piece_bytes, bytes.size() - at);
    MPI_Send(bytes.data() + at, static_cast<int>(piece), MPI_BYTE, to, 0, comm);
  }
}

std::string receive_bytes(MPI_Comm comm, int from) {
  unsigned long long n = 0;
  MPI_Recv(&n, 1, MPI_UNSIGNED_LONG_LONG, from, 0, comm, MPI_STATUS_IGNORE);
  std::string bytes(static_cast<std::size_t>(n), '\0');
  for (std::size_t at = 0; at < bytes.size(); at += max_piece_bytes) {
    const std::size_t piece = std::min(max_piece_bytes, bytes.size() - at);
    MPI_Recv(bytes.data() + at, static_cast<int>(piece), MPI_BYTE, from, 0, comm,
             MPI_STATUS_IGNORE);
  }
  return bytes;
}

/// Every rank's message (empty: none) on every rank, as "rank k: message" joined by "; " in
/// rank order; empty when no rank has one. Collective.
std::string agree_messages(MPI_Comm comm, const std::string& mine) {
  const int size = size_of(comm);
  int length = static_cast<int>(mine.size());
  std::vector<int> lengths(static_cast<std::size_t>(size)), offsets(lengths.size(), 0);
  MPI_Allgather(&length, 1, MPI_INT, lengths.data(), 1, MPI_INT, comm);
  for (std::size_t r = 1; r < lengths.size(); ++r)
    offsets[r] = offsets[r - 1] + lengths[r - 1];
  std::string all(static_cast<std::size_t>(offsets.back() + lengths.back()), '\0');
  MPI_Allgatherv(mine.data(), length, MPI_CHAR, all.data(), lengths.data(), offsets.data(),
                 MPI_CHAR, comm);
  std::string joined;
  for (std::size_t r = 0; r < lengths.size(); ++r) {
    if (lengths[r] == 0)
      continue;
    joined += fmt::format(
        "{}rank {}: {}", joined.empty() ? "" : "; ", r,
        all.substr(static_cast<std::size_t>(offsets[r]), static_cast<std::size_t>(lengths[r])));
  }
  return joined;
}

/// Rank 0's particles (the whole bed; the other ranks pass an empty store) cut along the axis
/// into equal counts, each rank's share sent as a migration buffer (particle_pack: every field
/// bit for bit). DistributedSimulation::prepare then balances and migrates the few that its
/// histogram cuts place otherwise. Collective.
ParticleStore scatter_along_axis(MPI_Comm comm, const ParticleStore& all) {
  const int rank = rank_in(comm), size = size_of(comm);
  std::string mine;
  if (rank == 0) {
    const std::size_t n = all.size();
    std::vector<std::size_t> order(n);
    std::iota(order.begin(), order.end(), std::size_t{0});
    const auto z = all.position();
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return z[a].z < z[b].z; });
    const auto share = static_cast<std::size_t>(size);
    for (std::size_t r = 0; r < share; ++r) {
      const std::size_t begin = r * n / share, end = (r + 1) * n / share;
      BinaryWriter out;
      put_pack_header(out, PackKind::migration);
      put_pack_count(out, end - begin);
      for (std::size_t k = begin; k < end; ++k)
        pack_particle(out, all, order[k]);
      put_pack_count(out, 0); // no pair records
      put_pack_count(out, 0); // no facet records
      if (r == 0)
        mine = out.take();
      else
        send_bytes(comm, out.bytes(), static_cast<int>(r));
    }
  } else {
    mine = receive_bytes(comm, 0);
  }
  LocalDomain domain;
  domain.unpack_immigrants(mine);
  return std::move(domain.particles());
}

/// The run's per-sample analysis of run_case (energies, mean speed, free-surface angle,
/// liquid balance), each reduced over the ranks. Collective.
struct DistributedSampler {
  double beta_sum = 0.0, speed_sum = 0.0;
  std::uint64_t samples = 0;
  void sample(MPI_Comm comm, DistributedSimulation& sim) {
    (void)sim.energies();
    const ParticleStore& p = sim.simulation().particles();
    const auto v = p.velocity();
    const auto x = p.position();
    const auto r = p.radius();
    // {sum |v|, the volume-weighted centroid (x, y, z) and the volume (the 4/3 pi cancels), count}
    double sums[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    for (std::size_t i = 0; i < sim.owned(); ++i) {
      const double volume = r[i] * r[i] * r[i];
      sums[0] += norm(v[i]);
      sums[1] += x[i].x * volume;
      sums[2] += x[i].y * volume;
      sums[3] += x[i].z * volume;
      sums[4] += volume;
      sums[5] += 1.0;
    }
    MPI_Allreduce(MPI_IN_PLACE, sums, 6, MPI_DOUBLE, MPI_SUM, comm);
    speed_sum += sums[0] / std::max(1.0, sums[5]);
    // The angle of the whole bed's centroid is free_surface_angle of that one point.
    const double volume = std::max(sums[4], 1e-300);
    const Vec3 centroid{sums[1] / volume, sums[2] / volume, sums[3] / volume};
    const double one = 1.0;
    beta_sum +=
        free_surface_angle(std::span<const Vec3>(&centroid, 1), std::span<const double>(&one, 1));
    (void)sim.liquid_balance();
    ++samples;
  }
};

/// One timed run as one rank saw it.
struct RankRun {
  double wall = 0.0, cpu = 0.0;
  std::array<double, static_cast<std::size_t>(Phase::Count)> phases{};
  double comm = 0.0;
  std::uint64_t builds = 0, sent = 0, rebalances = 0;
  double imbalance = 1.0, max_imbalance = 1.0, halo_m = 0.0;
  std::size_t owned = 0, ghosts = 0;
  std::size_t contacts = 0, wall_contacts = 0, bridges = 0, list_slots = 0, wall_slots = 0;
  double max_speed = 0.0;
  BridgeClusters clusters_start, clusters_end; // on rank 0, wet cases
};

RankRun run_once(MPI_Comm comm, ParticleStore mine, const SimulationParameters& params,
                 const DrumGeometry& drum, const BenchOptions& options, bool wet) {
  DistributedSimulation sim(comm, std::move(mine), params);
  sim.add_wall(make_drum_wall(drum));
  sim.prepare();
  sim.run(options.warmup);
  RankRun one;
  if (wet) // untimed, as on one process
    one.clusters_start = bridge_clusters(gather_bridged_pairs(sim));
  const PhaseTimers before = sim.simulation().timers();
  const DistributedStats stats_before = sim.stats();
  DistributedSampler sampler;
  MPI_Barrier(comm);
  const TimedSteps timed = time_steps(
      options.steps, options.sample_every, [&](std::uint64_t n) { sim.run(n); },
      [&] { sampler.sample(comm, sim); }, [comm] { MPI_Barrier(comm); });
  one.cpu = timed.cpu_s;
  one.wall = timed.wall_s;
  const Simulation& s = sim.simulation();
  for (std::size_t k = 0; k < one.phases.size(); ++k) {
    const auto ph = static_cast<Phase>(k);
    one.phases[k] = s.timers().seconds(ph) - before.seconds(ph);
  }
  one.phases[static_cast<std::size_t>(Phase::Output)] += timed.sampling_s;
  const DistributedStats& stats = sim.stats();
  one.comm = stats.comm_seconds - stats_before.comm_seconds;
  one.builds = stats.rebuilds - stats_before.rebuilds;
  one.sent = stats.sent - stats_before.sent;
  one.rebalances = stats.rebalances - stats_before.rebalances;
  one.imbalance = stats.imbalance;
  one.max_imbalance = stats.max_imbalance;
  one.halo_m = sim.halo_width_m();
  one.owned = sim.owned();
  one.ghosts = s.particles().size() - sim.owned();
  one.contacts = s.pair_contacts();
  one.wall_contacts = s.wall_contacts();
  one.bridges = s.liquid_balance().bridges; // the bridges owned here: each bridge on one rank
  one.list_slots = s.neighbor_list().size();
  one.wall_slots = s.wall_slots().size();
  const auto v = s.particles().velocity();
  for (std::size_t i = 0; i < sim.owned(); ++i)
    one.max_speed = std::max(one.max_speed, norm(v[i]));
  if (wet)
    one.clusters_end = bridge_clusters(gather_bridged_pairs(sim));
  check_particles_inside(s.particles(), drum); // local: the caller agrees over the ranks
  return one;
}

// The figures of one rank that rank 0 gathers, as doubles (the counts are far below 2^53).
enum Slot : std::size_t {
  wall_slot,
  cpu_slot,
  comm_slot,
  sent_slot,
  owned_slot,
  ghosts_slot,
  contacts_slot,
  wall_contacts_slot,
  bridges_slot,
  list_slots_slot,
  wall_slots_slot,
  max_speed_slot,
  rss_slot,
  phases_slot, // Phase::Count entries from here
  slot_count = phases_slot + static_cast<std::size_t>(Phase::Count)
};

std::vector<double> rank_figures(const RankRun& one) {
  std::vector<double> f(slot_count, 0.0);
  f[wall_slot] = one.wall;
  f[cpu_slot] = one.cpu;
  f[comm_slot] = one.comm;
  f[sent_slot] = static_cast<double>(one.sent);
  f[owned_slot] = static_cast<double>(one.owned);
  f[ghosts_slot] = static_cast<double>(one.ghosts);
  f[contacts_slot] = static_cast<double>(one.contacts);
  f[wall_contacts_slot] = static_cast<double>(one.wall_contacts);
  f[bridges_slot] = static_cast<double>(one.bridges);
  f[list_slots_slot] = static_cast<double>(one.list_slots);
  f[wall_slots_slot] = static_cast<double>(one.wall_slots);
  f[max_speed_slot] = one.max_speed;
  f[rss_slot] = peak_rss_mib();
  for (std::size_t k = 0; k < one.phases.size(); ++k)
    f[phases_slot + k] = one.phases[k];
  return f;
}

/// Every rank's figures on rank 0 (rank-major); empty elsewhere. Collective.
std::vector<double> gather_figures(MPI_Comm comm, const std::vector<double>& mine) {
  const bool root = rank_in(comm) == 0;
  std::vector<double> all(root ? mine.size() * static_cast<std::size_t>(size_of(comm)) : 0);
  MPI_Gather(mine.data(), static_cast<int>(mine.size()), MPI_DOUBLE, all.data(),
             static_cast<int>(mine.size()), MPI_DOUBLE, 0, comm);
  return all;
}

/// The peak RSS of every rank into a failed result (max and sum). Collective.
void set_peak_rss(MPI_Comm comm, BenchResult& r) {
  const std::vector<double> all = gather_figures(comm, {peak_rss_mib()});
  for (double rss : all) {
    r.peak_rss_mib = std::max(r.peak_rss_mib, rss);
    r.peak_rss_sum_mib += rss;
  }
}

// What rank 0 prepared of a case: its particles (wetted) and the result's set-up fields, and
// what every rank needs of its bed.
struct RootBed {
  BenchResult r;
  ParticleStore all;
  // {dt, drum diameter, drum length, facets}
  double shared[4] = {0.0, 0.0, 0.0, 0.0};
};

// Rank 0 alone prepares the bed (fill, cache, peer file), wets it and derives the time step; a
// failure there is thrown on every rank. Collective.
RootBed prepare_on_root(MPI_Comm comm, const BenchCase& c, const Config& config,
                        const BenchOptions& options) {
  RootBed out;
  out.r.case_name = std::string(c.name);
  out.r.params = std::string(to_string(options.params));
  out.r.threads = options.threads;
  std::string failure;
  if (rank_in(comm) == 0) {
    try {
      PreparedBed prepared = prepare_bed(c, options);
      out.all = std::move(prepared.bed.particles);
      wet_case(c, config, prepared.marked, out.all);
      const SimulationParameters whole = simulation_parameters(config, out.all);
      out.r = result_setup(c, options, prepared, out.all, whole, case_drum(prepared.bed, config));
      out.shared[0] = whole.dt; // an automatic dt depends on the lightest particle of the whole bed
      out.shared[1] = prepared.bed.drum_diameter_m;
      out.shared[2] = prepared.bed.drum_length_m;
      out.shared[3] = static_cast<double>(prepared.bed.drum_n_facets);
    } catch (const std::exception& e) {
      failure = e.what();
    }
  }
  broadcast_bytes(comm, failure);
  if (!failure.empty())
    throw Error(failure);
  MPI_Bcast(out.shared, 4, MPI_DOUBLE, 0, comm);
  out.r.ranks = size_of(comm);
  out.r.mpi = true;
  return out;
}

// Rank 0's result from the figures of every rank (gather_figures) of the median repeat `mid`.
void reduce_figures(BenchResult& r, const RankRun& mid, const std::vector<double>& all_figures,
                    int size) {
  r.wall_seconds = mid.wall;
  r.neighbor_builds = mid.builds; // collective rebuilds: the same on every rank
  r.rebalances = mid.rebalances;
  r.imbalance = mid.imbalance;
  r.max_imbalance = mid.max_imbalance;
  r.halo_width_m = mid.halo_m;
  r.clusters_start = mid.clusters_start;
  r.clusters_end = mid.clusters_end;
  r.other_seconds = 0.0;
  for (int k = 0; k < size; ++k) {
    const double* f = all_figures.data() + static_cast<std::size_t>(k) * slot_count;
    RankFigures rf;
    rf.owned = static_cast<std::size_t>(f[owned_slot]);
    rf.ghosts = static_cast<std::size_t>(f[ghosts_slot]);
    rf.wall_seconds = f[wall_slot];
    rf.comm_seconds = f[comm_slot];
    rf.sent = static_cast<std::uint64_t>(f[sent_slot]);
    rf.peak_rss_mib = f[rss_slot];
    for (std::size_t p = 0; p < r.phase_seconds.size(); ++p) {
      rf.compute_seconds += f[phases_slot + p];
      r.phase_seconds[p] = std::max(r.phase_seconds[p], f[phases_slot + p]);
    }
    r.per_rank.push_back(rf);
    r.cpu_seconds += f[cpu_slot];
    r.comm_seconds_max = std::max(r.comm_seconds_max, rf.comm_seconds);
    r.comm_seconds_mean += rf.comm_seconds / static_cast<double>(size);
    r.other_seconds =
        std::max(r.other_seconds, rf.wall_seconds - rf.compute_seconds - rf.comm_seconds);
    r.migrated += rf.sent;
    r.contacts += static_cast<std::size_t>(f[contacts_slot]);
    r.wall_contacts += static_cast<std::size_t>(f[wall_contacts_slot]);
    r.bridges += static_cast<std::size_t>(f[bridges_slot]);
    r.neighbor_slots += static_cast<std::size_t>(f[list_slots_slot]);
    r.wall_slots += static_cast<std::size_t>(f[wall_slots_slot]);
    r.max_speed_m_s = std::max(r.max_speed_m_s, f[max_speed_slot]);
    r.peak_rss_mib = std::max(r.peak_rss_mib, rf.peak_rss_mib);
    r.peak_rss_sum_mib += rf.peak_rss_mib;
  }
  set_rates(r);
}

// The repeats of a case on every rank; false when the engine stopped one (r.error is set then,
// on every rank). Collective.
bool run_repeats(MPI_Comm comm, const BenchCase& c, ParticleStore mine,
                 const SimulationParameters& params, const DrumGeometry& drum,
                 const BenchOptions& options, BenchResult& r, std::vector<RankRun>& runs) {
  const bool root = rank_in(comm) == 0;
  const auto log = [&](const std::string& s) {
    if (root && options.log)
      options.log(s);
  };
  for (int rep = 0; rep < options.repeats; ++rep) {
    std::string stopped, broken;
    try {
      // The last repeat takes the particles themselves, as run_case does.
      runs.push_back(rep + 1 < options.repeats
                         ? run_once(comm, mine, params, drum, options, c.wet)
                         : run_once(comm, std::move(mine), params, drum, options, c.wet));
    } catch (const SimulationError& e) {
      stopped = e.what();
    } catch (const std::exception& e) {
      broken = e.what();
    }
    // Every rank reaches these two collectives: DistributedSimulation throws on all ranks at
    // the same step, and the check after the steps is local.
    const std::string broken_all = agree_messages(comm, broken);
    if (!broken_all.empty())
      throw Error(broken_all);
    const std::string stopped_all = agree_messages(comm, stopped);
    if (!stopped_all.empty()) {
      r.error = stopped_all;
      set_peak_rss(comm, r);
      log(fmt::format("bench: {} stopped: {}", c.name, r.error));
      return false;
    }
    if (root) {
      log(fmt::format("bench: {} repeat {}/{} on {} ranks: {:.1f} ns/particle-step", c.name,
                      rep + 1, options.repeats, size_of(comm),
                      runs.back().wall * 1e9 /
                          (static_cast<double>(options.steps) * static_cast<double>(r.particles))));
    }
  }
  return true;
}

BenchResult run_case_distributed(MPI_Comm comm, const BenchCase& c, const BenchOptions& options) {
  if (options.steps < 1)
    throw Error("bench: --steps must be at least 1");
  if (options.repeats < 1)
    throw Error("bench: --repeat must be at least 1");
  const bool root = rank_in(comm) == 0;
  // The same text on every rank, so the same configuration (or the same Error on all).
  const Config config = case_config(c, options.params, options.threads, options.overrides);
  RootBed prepared = prepare_on_root(comm, c, config, options);
  BenchResult& r = prepared.r;
  Bed frame; // the drum of the bed, on every rank
  frame.drum_diameter_m = prepared.shared[1];
  frame.drum_length_m = prepared.shared[2];
  frame.drum_n_facets = static_cast<int>(prepared.shared[3]);
  const DrumGeometry drum = case_drum(frame, config);
  ParticleStore mine = scatter_along_axis(comm, prepared.all);
  prepared.all = ParticleStore{}; // rank 0 keeps its share only
  SimulationParameters params = simulation_parameters(config, mine);
  params.dt = prepared.shared[0];

  std::vector<RankRun> runs;
  if (!run_repeats(comm, c, std::move(mine), params, drum, options, r, runs))
    return r;
  // The median repeat by rank 0's wall times, the same one on every rank.
  int mid_index = 0;
  if (root) {
    for (const RankRun& one : runs)
      r.wall_seconds_samples.push_back(one.wall);
    mid_index = static_cast<int>(median_index(r.wall_seconds_samples));
  }
  MPI_Bcast(&mid_index, 1, MPI_INT, 0, comm);
  const RankRun& mid = runs[static_cast<std::size_t>(mid_index)];
  const std::vector<double> all_figures = gather_figures(comm, rank_figures(mid));
  if (root)
    reduce_figures(r, mid, all_figures, size_of(comm));
  return r;
}

} // namespace

std::vector<BridgedPair> gather_bridged_pairs(DistributedSimulation& sim) {
  std::vector<std::pair<ParticleId, ParticleId>> pairs;
  sim.gather_bridged_pairs(pairs);
  std::vector<BridgedPair> all;
  all.reserve(pairs.size());
  for (const auto& [a, b] : pairs)
    all.push_back({a, b});
  return all;
}

std::vector<BenchResult>
run_bench_distributed(MPI_Comm comm, const BenchOptions& options,
                      const std::function<void(const BenchResult&)>& on_result) {
  std::vector<BenchResult> results;
  for (const BenchCase* c : selected_cases(options)) {
    results.push_back(run_case_distributed(comm, *c, options));
    if (rank_in(comm) == 0 && on_result)
      on_result(results.back());
  }
  return results;
}

} // namespace granudrum::bench
