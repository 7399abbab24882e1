// The throughput benchmark behind `granudrum bench` (docs/benchmarks.md): fixed drum cases run
// from prepared, settled beds for a fixed number of steps, timed per phase of the step.
//
// The beds are made once (make_bed / fill_drum, or read from a peer's LAMMPS data file) and
// cached; nothing of the filling is timed. The long drums of the scaling series are the 5k bed
// tiled along the axis. The same cases over MPI ranks: distributed_bench.hpp.
#pragma once

#include "granudrum/core/timer.hpp"
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/sim/drum_setup.hpp"
#include "harness/lammps_data_bed.hpp"

#include <nlohmann/json_fwd.hpp>

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace granudrum::bench {

/// The contact damping and time step of a run (the rest of the case is the same):
/// Study = the study's gamma 5e-5 N s/m at dt 1e-7 s (where the peer codes blow up),
/// Peer = gamma 5e-6 N s/m at dt 2e-8 s (where every code is stable: the comparison set).
enum class ParamSet { Study, Peer };
std::string_view to_string(ParamSet p);
/// "study" or "peer"; throws Error otherwise.
ParamSet parse_param_set(std::string_view name);
double param_gamma(ParamSet p); ///< N s/m, normal and tangential, particles and walls
double param_dt(ParamSet p);    ///< s

/// The peer drum (docs/benchmarks.md, the peer comparison): 400 um across, 400 um long per tile, 96
/// facets, 156.6 rad/s about +z (Fr = 0.5); 5000 particles 4785/177/38 of 10/30/50 um, density
/// 3500.
inline constexpr double drum_diameter_m = 400e-6;
inline constexpr double tile_length_m = 400e-6;
inline constexpr int drum_facets = 96;
inline constexpr double drum_omega_rad_s = 156.6;
inline constexpr std::size_t tile_particles = 5000;
/// The wet case: a seed granule of 100 particles and 200 free wet ones (docs/study.md §7 baseline).
inline constexpr std::size_t wet_granule = 100;
inline constexpr std::size_t wet_total = 300;

struct BenchCase {
  std::string_view name;
  std::string_view summary;
  std::size_t tiles = 1; ///< drum length = tiles x 400 um; the bed is `tiles` copies of the 5k bed
  bool wet = false;
  bool in_default = true; ///< run when no --case is given
  /// Wet cases: wet particles per 5k tile (granulation.n_wet = tiles x this).
  std::size_t wet_per_tile = wet_total;
  /// Wet cases: the wet particles include the seed granule (granulation.n_granule particles
  /// nearest the bed's centre of mass; a peer bed's type-2 particles instead). Without it every
  /// wet particle is drawn at random with run.seed, from granudrum's bed or a peer bed alike.
  bool seed_granule = true;
};

/// Every case, smallest first.
std::span<const BenchCase> cases();
/// The case of that name; throws Error listing the known names otherwise.
const BenchCase& find_case(std::string_view name);

struct BenchOptions {
  std::vector<std::string> cases; ///< empty: every case with in_default
  ParamSet params = ParamSet::Study;
  int threads = 1;
  std::uint64_t steps = 5000;
  std::uint64_t warmup = 500;
  int repeats = 1; ///< each case is run this many times from its bed; medians are reported
  /// A run's per-sample analysis (energies, speed, beta) every N steps; 0 = never.
  std::uint64_t sample_every = 2000;
  std::filesystem::path beds_dir = "bench-beds";
  /// A LAMMPS data file (id type diameter density x y z, drum centred on z) used as the 5k bed
  /// instead of granudrum's own fill; type-2 particles are the ones the wet case wets.
  std::filesystem::path peer_bed;
  std::vector<std::string> overrides; ///< --set section.key=value on the case configuration
  std::function<void(const std::string&)> log; ///< bed preparation and progress notices
  /// A prepared bed used as the 5k bed instead of the fill, the cache and peer_bed (tiled for
  /// the long drums like them; its drum's diameter, length and facets are kept): for tests and
  /// programs that make their own bed. No command-line option sets it.
  std::shared_ptr<const Bed> base_bed;
};

/// The bench configuration of a case (the drum, particles and contact law of the peer case,
/// the parameter set and thread count), with `overrides` applied.
Config case_config(const BenchCase& c, ParamSet params, int threads,
                   std::span<const std::string> overrides = {});

/// `copies` copies of the bed shifted by k x its length along z, with fresh ids (copy k of id i
/// gets k x max_id + i), in a drum `copies` times longer.
Bed tile_bed(const Bed& bed, std::size_t copies);

struct PreparedBed {
  Bed bed;
  std::vector<ParticleId> marked; ///< the peer bed's type-2 particles (tiled), if any
  std::string source;             ///< "filled", "cache", "peer" (+ " x N tiles")
  std::filesystem::path path;     ///< the cached or peer file the 5k bed came from
  double prepare_seconds = 0.0;   ///< filling or reading (never part of the timing)
};

/// The case's bed: the 5k bed (peer file, cache, or filled now and cached in beds_dir), tiled
/// for the long drums.
PreparedBed prepare_bed(const BenchCase& c, const BenchOptions& options);

/// An active liquid bridge between two particles, by id.
struct BridgedPair {
  ParticleId a = invalid_particle_id;
  ParticleId b = invalid_particle_id;
};

/// The clusters of wet particles joined by active liquid bridges (nucleation: how many
/// clusters, how large). A wet particle without a bridge is a cluster of one and is not counted.
struct BridgeClusters {
  std::size_t bridges = 0;     ///< active bridges
  std::size_t at_least_2 = 0;  ///< clusters of 2 or more members (every cluster with a bridge)
  std::size_t at_least_10 = 0; ///< clusters of 10 or more members
  std::size_t largest = 0;     ///< members of the largest cluster (0 without any bridge)
  bool operator==(const BridgeClusters&) const = default;
};

/// The clusters of the bridge graph (union-find over the ids); any order, duplicates harmless.
BridgeClusters bridge_clusters(std::span<const BridgedPair> bridges);
/// The bridged pairs that `sim` owns (Simulation::collect_history): all of them on one
/// process; on an MPI rank those whose owner particle is owned there, so that over the ranks
/// every bridge is listed once.
std::vector<BridgedPair> bridged_pairs(const Simulation& sim);

/// What one MPI rank did in a distributed case (the median repeat's timed steps).
struct RankFigures {
  std::size_t owned = 0, ghosts = 0; ///< at the end
  double wall_seconds = 0.0;         ///< this rank's wall time between the two barriers
  /// The sum of its phases (its Simulation's timers and the sampling).
  double compute_seconds = 0.0;
  double comm_seconds = 0.0; ///< DistributedStats::comm_seconds: messages, collectives, waits
  std::uint64_t sent = 0;    ///< particles it sent in migrations
  double peak_rss_mib = 0.0;
};

struct BenchResult {
  std::string case_name;
  std::string params;
  int ranks = 1;    ///< MPI ranks (1: one process)
  bool mpi = false; ///< stepped by DistributedSimulation (run_bench_distributed), even on one rank
  int threads = 1;  ///< OpenMP threads per rank
  std::size_t particles = 0, wet_particles = 0;
  double drum_length_m = 0.0;
  double dt_s = 0.0, gamma_Ns_m = 0.0, omega_rad_s = 0.0;
  std::uint64_t steps = 0, warmup = 0;
  std::string bed_source;
  double bed_prepare_seconds = 0.0;
  // The median repeat (the lower of the two middle ones for an even count): its wall time,
  // phases and counters; every repeat's wall time is in wall_seconds_samples.
  std::vector<double> wall_seconds_samples;
  double wall_seconds = 0.0;
  double cpu_seconds = 0.0; ///< process user+system CPU time of the timed steps
  double particle_steps_per_second = 0.0;
  double ns_per_particle_step = 0.0;
  /// CPU time (all threads) per particle-step: on a loaded machine much steadier than the wall
  /// clock.
  double cpu_ns_per_particle_step = 0.0;
  double rotations_per_hour = 0.0; ///< simulated drum rotations per wall-clock hour
  /// Seconds per phase; Output = the sampling.
  std::array<double, static_cast<std::size_t>(Phase::Count)> phase_seconds{};
  double other_seconds = 0.0;        ///< wall time in no phase (force reduction, barriers, set-up)
  std::uint64_t neighbor_builds = 0; ///< during the timed steps
  std::size_t contacts = 0, wall_contacts = 0, bridges = 0; ///< at the end
  std::size_t neighbor_slots = 0, wall_slots = 0; ///< list sizes at the end (pairs, particle-facet)
  double max_speed_m_s = 0.0;                     ///< at the end: a blow-up shows here
  double peak_rss_mib = 0.0; ///< getrusage ru_maxrss of the process after the case (max over ranks)
  double peak_rss_sum_mib = 0.0; ///< the sum over the ranks (the process's own on one process)
  /// Cores held per particle-step: wall x ranks x threads / (N steps), in ns.
  double core_ns_per_particle_step = 0.0;
  /// Wet cases: the bridge clusters after the warm-up (start of the timed steps) and at the end.
  BridgeClusters clusters_start, clusters_end;
  // MPI (mpi = true), over the timed steps of the median repeat. On several ranks the phases
  // above are the largest of each phase over the ranks, cpu_seconds the sum over the ranks,
  // contacts, bridges and list sizes the sums (a pair across a cut is in the lists of both
  // ranks), other_seconds the largest over the ranks of wall - its phases - its comm time.
  double comm_seconds_max = 0.0, comm_seconds_mean = 0.0; ///< DistributedStats::comm_seconds
  double imbalance = 1.0;     ///< max / mean owned after the last rebuild
  double max_imbalance = 1.0; ///< the largest met at a rebuild, before rebalancing
  std::uint64_t rebalances = 0;
  std::uint64_t migrated = 0; ///< particles sent in migrations, all ranks
  double halo_width_m = 0.0;
  std::vector<RankFigures> per_rank;
  /// Empty on success; else why the case stopped (a SimulationError of the engine's guards):
  /// the other fields then hold only the set-up.
  std::string error;
};

/// Runs one case `options.repeats` times from its bed (taken by value: the last repeat runs on
/// the bed's own particles, so that the peak memory holds no spare copy with --repeat 1).
BenchResult run_case(const BenchCase& c, PreparedBed bed, const BenchOptions& options);

/// Prepares and runs every selected case, in the order of cases(); `on_result` sees each result
/// as soon as its case is done. A case that the engine stops (SimulationError) is reported in
/// its result's `error` and the others still run.
std::vector<BenchResult> run_bench(const BenchOptions& options,
                                   const std::function<void(const BenchResult&)>& on_result = {});

/// The cases selected by the options (every in_default case when none is named).
std::vector<const BenchCase*> selected_cases(const BenchOptions& options);

// ---- The pieces run_case shares with run_bench_distributed ----------------------------------
/// The drum of the bed, turning at the configuration's speed.
DrumGeometry case_drum(const Bed& bed, const Config& config);
/// Wets the case's particles as a granulation run is wetted (nothing for a dry case): the peer
/// bed's marked particles when the case has the seed granule and marks were given, else
/// wet_particles with granulation.n_granule (0 without the seed granule) and n_wet, seed run.seed.
void wet_case(const BenchCase& c, const Config& config, std::span<const ParticleId> marked,
              ParticleStore& particles);
/// The set-up fields of a result (case, parameters, particles, drum, dt, steps, bed).
BenchResult result_setup(const BenchCase& c, const BenchOptions& options, const PreparedBed& bed,
                         const ParticleStore& particles, const SimulationParameters& params,
                         const DrumGeometry& drum);
/// Fills the rates from wall_seconds and cpu_seconds: particle-steps/s, ns, CPU ns and core ns
/// per particle-step, rotations/hour.
void set_rates(BenchResult& r);
/// The median of these wall times (the lower middle one for an even count): its index.
std::size_t median_index(std::span<const double> wall_seconds);

/// A few human-readable lines for one result.
std::string format_result(const BenchResult& r);
/// One table over all results.
std::string format_table(std::span<const BenchResult> results);

nlohmann::json to_json(const BenchResult& r);
/// The whole run: machine (host, cores, load average), options and results.
nlohmann::json results_json(std::span<const BenchResult> results, const BenchOptions& options);

/// The seconds of a bench's timed steps: wall and process CPU time, and the part of the wall
/// time spent sampling.
struct TimedSteps {
  double wall_s = 0.0, cpu_s = 0.0, sampling_s = 0.0;
};

/// The timed part of a bench run, as a drum run steps: `steps` steps in chunks of `sample_every`
/// (`step(n)` runs n steps), `sample()` after each full chunk (sample_every = 0: one chunk, no
/// samples), then `finish()` (e.g. a barrier of the ranks), all inside the timing.
TimedSteps time_steps(std::uint64_t steps, std::uint64_t sample_every,
                      const std::function<void(std::uint64_t)>& step,
                      const std::function<void()>& sample,
                      const std::function<void()>& finish = {});

/// Seconds from a to b.
double seconds_between(std::chrono::steady_clock::time_point a,
                       std::chrono::steady_clock::time_point b);

/// Peak resident set of the process (MiB), from getrusage ru_maxrss.
double peak_rss_mib();
/// User + system CPU time of the process so far (s), from getrusage.
double process_cpu_seconds();

} // namespace granudrum::bench
