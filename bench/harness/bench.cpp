// The throughput benchmark: cases, bed preparation (fill once, cache, tile), the timed loop
// and the per-phase breakdown; the result formats are bench_report.cpp.
#include "harness/bench.hpp"

#include "granudrum/analysis/bed_measures.hpp"
#include "granudrum/analysis/union_find.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/liquid/wetting.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sim/drum_setup.hpp"
#include "granudrum/sim/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fmt/format.h>
#include <numeric>
#include <sys/resource.h>
#include <thread>

namespace granudrum::bench {

namespace {

constexpr std::array<BenchCase, 5> all_cases = {{
    {"drum5k-dry",
     "the peer drum (400 um x 400 um, 96 facets), 5000 dry particles 4785/177/38 of 10/30/50 um", 1,
     false, true},
    {"drum5k-wet",
     "drum5k-dry with a seed granule of 100 wet particles and 200 free wet ones (w = 0.09)", 1,
     true, true},
    {"drum50k-dry",
     "the 5k bed tiled 10 times along the axis: 50 000 dry particles in a 4 mm long drum", 10,
     false, true},
    {"drum500k-dry", "the 5k bed tiled 100 times: 500 000 dry particles in a 40 mm long drum", 100,
     false, false},
    // Nucleation in a long drum: 10 % of the particles wet, drawn at random, no seed granule.
    {"drum1m-wet",
     "the 5k bed tiled 200 times: 1 000 000 particles in an 80 mm long drum, 100 000 of them wet "
     "(drawn at random, no seed granule, w = 0.09)",
     200, true, false, 500, false},
}};

void log_to(const BenchOptions& o, const std::string& s) {
  if (o.log)
    o.log(s);
}

// The fill of the 5k bed always uses the study's parameter set (granudrum is stable there and
// its dt is 5 times the peer one), so both parameter sets start from the same bed.
std::string base_toml(const BenchCase& c, ParamSet params) {
  const double gamma = param_gamma(params);
  return fmt::format(
      "[particles]\ncount = {}\nd_min_m = 10e-6\nalpha = 5.0\ndistribution = \"three_classes\"\n"
      "density_kg_m3 = 3500.0\nseed = 1\n"
      "[contact]\nk_n_N_m = 100.0\nk_t_N_m = 80.0\ngamma_n_Ns_m = {}\ngamma_t_Ns_m = {}\nfriction "
      "= 0.5\n"
      "[drum]\ndiameter_m = {}\nlength_m = {}\nn_facets = {}\nomega_rad_s = {}\n"
      "[granulation]\nenabled = {}\nn_granule = {}\nn_wet = {}\n"
      "[run]\ndt_s = {}\nseed = 1\n",
      tile_particles * c.tiles, gamma, gamma, drum_diameter_m,
      tile_length_m * static_cast<double>(c.tiles), drum_facets, drum_omega_rad_s,
      c.wet ? "true" : "false", wet_granule * c.tiles, c.wet_per_tile * c.tiles, param_dt(params));
}

std::string hex8(std::uint64_t h) {
  return fmt::format("{:08x}", static_cast<std::uint32_t>(h ^ (h >> 32)));
}

// Wet the peer bed's marked particles (V_l = w V_g), as the peers' type 2.
void wet_marked(ParticleStore& p, std::span<const ParticleId> marked, double liquid_content) {
  auto wet = p.wet();
  auto liquid = p.liquid_volume();
  const auto r = p.radius();
  for (ParticleId id : marked) {
    const std::size_t i = p.index_of(id);
    if (i >= p.size())
      continue;
    wet[i] = 1;
    liquid[i] = liquid_content * 4.0 / 3.0 * pi * r[i] * r[i] * r[i];
  }
}

struct Sampler {
  double beta_sum = 0.0, speed_sum = 0.0;
  std::uint64_t samples = 0;
  void sample(const Simulation& sim) {
    const ParticleStore& p = sim.particles();
    const Energies e = sim.energies();
    (void)e;
    speed_sum += mean_speed(p.velocity());
    beta_sum += free_surface_angle(p.position(), p.radius());
    (void)sim.liquid_balance();
    ++samples;
  }
};

struct OneRun {
  double wall = 0.0, cpu = 0.0;
  std::array<double, static_cast<std::size_t>(Phase::Count)> phases{};
  std::uint64_t builds = 0;
  std::size_t contacts = 0, wall_contacts = 0, bridges = 0, list_slots = 0, wall_slots = 0;
  double max_speed = 0.0;
  BridgeClusters clusters_start, clusters_end; // wet cases
};

// One timed run from the bed: prepare, warm up, then the timed steps with the run's sampling.
OneRun run_once(ParticleStore particles, const SimulationParameters& params,
                const DrumGeometry& drum, const BenchOptions& options, bool wet) {
  Simulation sim(std::move(particles), params);
  sim.add_wall(make_drum_wall(drum));
  sim.prepare();
  sim.run(options.warmup);
  OneRun one;
  if (wet)
    one.clusters_start = bridge_clusters(bridged_pairs(sim)); // untimed
  const PhaseTimers before = sim.timers();
  const std::uint64_t builds_before = sim.neighbor_list().builds();
  Sampler sampler;
  const TimedSteps timed = time_steps(
      options.steps, options.sample_every, [&](std::uint64_t n) { sim.run(n); },
      [&] { sampler.sample(sim); });
  one.cpu = timed.cpu_s;
  one.wall = timed.wall_s;
  for (std::size_t k = 0; k < one.phases.size(); ++k) {
    const auto ph = static_cast<Phase>(k);
    one.phases[k] = sim.timers().seconds(ph) - before.seconds(ph);
  }
  one.phases[static_cast<std::size_t>(Phase::Output)] += timed.sampling_s;
  one.builds = sim.neighbor_list().builds() - builds_before;
  one.contacts = sim.pair_contacts();
  one.wall_contacts = sim.wall_contacts();
  one.bridges = sim.liquid_balance().bridges;
  one.list_slots = sim.neighbor_list().size();
  one.wall_slots = sim.wall_slots().size();
  for (const Vec3& v : sim.particles().velocity())
    one.max_speed = std::max(one.max_speed, norm(v));
  if (wet)
    one.clusters_end = bridge_clusters(bridged_pairs(sim));
  check_particles_inside(sim.particles(), drum);
  return one;
}

} // namespace

double seconds_between(std::chrono::steady_clock::time_point a,
                       std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

TimedSteps time_steps(std::uint64_t steps, std::uint64_t sample_every,
                      const std::function<void(std::uint64_t)>& step,
                      const std::function<void()>& sample, const std::function<void()>& finish) {
  TimedSteps timed;
  const double cpu0 = process_cpu_seconds();
  const auto t0 = std::chrono::steady_clock::now();
  std::uint64_t done = 0;
  while (done < steps) {
    const std::uint64_t chunk =
        sample_every > 0 ? std::min(sample_every, steps - done) : steps - done;
    step(chunk);
    done += chunk;
    if (sample_every > 0 && done % sample_every == 0) {
      const auto s0 = std::chrono::steady_clock::now();
      sample();
      timed.sampling_s += seconds_between(s0, std::chrono::steady_clock::now());
    }
  }
  if (finish)
    finish();
  timed.wall_s = seconds_between(t0, std::chrono::steady_clock::now());
  timed.cpu_s = process_cpu_seconds() - cpu0;
  return timed;
}

std::string_view to_string(ParamSet p) {
  return p == ParamSet::Study ? "study" : "peer";
}

ParamSet parse_param_set(std::string_view name) {
  if (name == "study")
    return ParamSet::Study;
  if (name == "peer")
    return ParamSet::Peer;
  throw Error(
      fmt::format("unknown parameter set '{}': use 'study' (gamma 5e-5 N s/m, dt 1e-7 s) or 'peer' "
                  "(gamma 5e-6 N s/m, dt 2e-8 s)",
                  name));
}

double param_gamma(ParamSet p) {
  return p == ParamSet::Study ? 5e-5 : 5e-6;
}
double param_dt(ParamSet p) {
  return p == ParamSet::Study ? 1e-7 : 2e-8;
}

std::span<const BenchCase> cases() {
  return all_cases;
}

const BenchCase& find_case(std::string_view name) {
  for (const BenchCase& c : all_cases) {
    if (c.name == name)
      return c;
  }
  std::string known;
  for (const BenchCase& c : all_cases)
    known += fmt::format("{}{}", known.empty() ? "" : ", ", c.name);
  throw Error(fmt::format("unknown bench case '{}'; the cases are: {}", name, known));
}

std::vector<const BenchCase*> selected_cases(const BenchOptions& options) {
  std::vector<const BenchCase*> out;
  for (const BenchCase& c : all_cases) {
    const bool named =
        std::find(options.cases.begin(), options.cases.end(), c.name) != options.cases.end();
    if (options.cases.empty() ? c.in_default : named)
      out.push_back(&c);
  }
  for (const std::string& n : options.cases)
    (void)find_case(n); // unknown names are errors
  return out;
}

Config case_config(const BenchCase& c, ParamSet params, int threads,
                   std::span<const std::string> overrides) {
  const std::string toml = base_toml(c, params) + fmt::format("threads = {}\n", threads);
  return parse_config(toml, fmt::format("bench case {}", c.name), overrides);
}

Bed tile_bed(const Bed& bed, std::size_t copies) {
  if (copies < 1)
    throw Error("tile_bed: at least one copy");
  Bed out = bed;
  out.drum_length_m = bed.drum_length_m * static_cast<double>(copies);
  const ParticleStore& p = bed.particles;
  const std::size_t n = p.size();
  const std::size_t stride = p.max_id(); // copy k of particle id holds id k * stride + id
  ParticleStore t;
  t.reserve(n * copies);
  for (std::size_t k = 0; k < copies; ++k) {
    const Vec3 shift{0.0, 0.0, bed.drum_length_m * static_cast<double>(k)};
    for (std::size_t i = 0; i < n; ++i) {
      const auto id = static_cast<ParticleId>(k * stride + p.id()[i]);
      t.add_with_id(id, p.position()[i] + shift, p.radius()[i], p.mass()[i]);
      const std::size_t j = t.size() - 1;
      t.velocity()[j] = p.velocity()[i];
      t.angular_velocity()[j] = p.angular_velocity()[i];
      t.wet()[j] = p.wet()[i];
      t.liquid_volume()[j] = p.liquid_volume()[i];
    }
  }
  out.particles = std::move(t);
  return out;
}

PreparedBed prepare_bed(const BenchCase& c, const BenchOptions& options) {
  namespace fs = std::filesystem;
  const auto start = std::chrono::steady_clock::now();
  PreparedBed out;
  const BenchCase& base_case = all_cases[0]; // the 5k dry drum
  if (options.base_bed) {
    out.bed = *options.base_bed;
    out.source = "given";
  } else if (!options.peer_bed.empty()) {
    std::vector<ParticleId> marked;
    out.bed = read_lammps_data_bed(options.peer_bed, drum_diameter_m, tile_length_m, drum_facets,
                                   &marked);
    out.marked = marked;
    out.source = "peer";
    out.path = options.peer_bed;
  } else {
    // The cache name carries a hash of everything that makes the bed, so a changed fill makes a new
    // one.
    const std::string toml = base_toml(base_case, ParamSet::Study);
    const fs::path path = options.beds_dir / fmt::format("drum5k-{}.bed", hex8(fnv1a64(toml)));
    out.path = path;
    if (fs::exists(path)) {
      out.bed = read_bed(path);
      out.source = "cache";
    } else {
      log_to(options,
             fmt::format("bench: filling the 5k bed (once; cached as {}) ...", path.string()));
      const Config config = case_config(base_case, ParamSet::Study, options.threads);
      auto last = std::chrono::steady_clock::now();
      out.bed = make_bed(config, [&](const Progress& p) {
        const auto now = std::chrono::steady_clock::now();
        if (seconds_between(last, now) < 10.0)
          return;
        last = now;
        log_to(options,
               fmt::format("bench: fill t = {:.4g} s simulated, {:g} inserted, {:.3g} J/particle",
                           p.done, p.total, p.eta_s));
      });
      std::error_code ec;
      fs::create_directories(options.beds_dir, ec);
      if (ec)
        throw Error(fmt::format("cannot create the beds folder '{}': {}", options.beds_dir.string(),
                                ec.message()));
      write_bed(path, out.bed);
      out.source = "filled";
      log_to(
          options,
          fmt::format("bench: bed filled in {:.1f} s: s_f = {:.3f}, packing {:.3f}; written to {}",
                      seconds_between(start, std::chrono::steady_clock::now()), out.bed.fill_level,
                      out.bed.packing_fraction, path.string()));
    }
  }
  if (c.tiles > 1) {
    const std::size_t stride = out.bed.particles.max_id(); // as tile_bed numbers the copies
    out.bed = tile_bed(out.bed, c.tiles);
    std::vector<ParticleId> marked;
    for (std::size_t k = 0; k < c.tiles; ++k) {
      for (ParticleId id : out.marked)
        marked.push_back(static_cast<ParticleId>(k * stride + id));
    }
    out.marked = std::move(marked);
    out.source += fmt::format(" x {} tiles", c.tiles);
  }
  out.prepare_seconds = seconds_between(start, std::chrono::steady_clock::now());
  return out;
}

DrumGeometry case_drum(const Bed& bed, const Config& config) {
  DrumGeometry drum;
  drum.diameter_m = bed.drum_diameter_m;
  drum.length_m = bed.drum_length_m;
  drum.n_facets = bed.drum_n_facets;
  drum.omega_rad_s =
      config.drum.rotation_input == RotationInput::omega
          ? config.drum.omega_rad_s
          : omega_from_froude(config.drum.froude, drum.diameter_m, config.drum.gravity_m_s2);
  return drum;
}

void wet_case(const BenchCase& c, const Config& config, std::span<const ParticleId> marked,
              ParticleStore& particles) {
  if (!c.wet)
    return;
  if (c.seed_granule && !marked.empty()) {
    wet_marked(particles, marked, config.liquid.liquid_content);
    return;
  }
  // granulation.n_granule is at least 1 in a configuration: a case without the seed granule
  // passes 0 itself (wet_particles then draws every wet particle at random).
  (void)wet_particles(particles, c.seed_granule ? config.granulation.n_granule : 0,
                      config.granulation.n_wet, config.liquid.liquid_content, config.run.seed);
}

BenchResult result_setup(const BenchCase& c, const BenchOptions& options, const PreparedBed& bed,
                         const ParticleStore& particles, const SimulationParameters& params,
                         const DrumGeometry& drum) {
  BenchResult r;
  r.case_name = std::string(c.name);
  r.params = std::string(to_string(options.params));
  r.threads = options.threads;
  r.particles = particles.size();
  r.wet_particles =
      static_cast<std::size_t>(std::count(particles.wet().begin(), particles.wet().end(), 1));
  r.drum_length_m = drum.length_m;
  r.dt_s = params.dt;
  r.gamma_Ns_m = params.particle.gamma_n;
  r.omega_rad_s = drum.omega_rad_s;
  r.steps = options.steps;
  r.warmup = options.warmup;
  r.bed_source = bed.source;
  r.bed_prepare_seconds = bed.prepare_seconds;
  return r;
}

void set_rates(BenchResult& r) {
  const double particle_steps = static_cast<double>(r.steps) * static_cast<double>(r.particles);
  r.particle_steps_per_second = particle_steps / r.wall_seconds;
  r.ns_per_particle_step = r.wall_seconds * 1e9 / particle_steps;
  r.cpu_ns_per_particle_step = r.cpu_seconds * 1e9 / particle_steps;
  // threads = 0 runs the OpenMP default, every hardware thread.
  const double threads =
      r.threads > 0 ? static_cast<double>(r.threads)
                    : static_cast<double>(std::max(1u, std::thread::hardware_concurrency()));
  r.core_ns_per_particle_step = r.ns_per_particle_step * static_cast<double>(r.ranks) * threads;
  const double simulated_rotations =
      rotations(r.omega_rad_s, static_cast<double>(r.steps) * r.dt_s);
  r.rotations_per_hour = simulated_rotations / r.wall_seconds * 3600.0;
}

std::size_t median_index(std::span<const double> wall_seconds) {
  std::vector<std::size_t> order(wall_seconds.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return wall_seconds[a] < wall_seconds[b]; });
  return order.empty() ? 0 : order[(order.size() - 1) / 2];
}

BridgeClusters bridge_clusters(std::span<const BridgedPair> bridges) {
  BridgeClusters c;
  c.bridges = bridges.size();
  if (bridges.empty())
    return c;
  // The bridged particles, by id: compact indices for the union-find.
  std::vector<ParticleId> ids;
  ids.reserve(2 * bridges.size());
  for (const BridgedPair& b : bridges) {
    ids.push_back(b.a);
    ids.push_back(b.b);
  }
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  const auto index = [&](ParticleId id) {
    return static_cast<std::size_t>(std::lower_bound(ids.begin(), ids.end(), id) - ids.begin());
  };
  UnionFind forest(ids.size());
  for (const BridgedPair& b : bridges)
    forest.unite(index(b.a), index(b.b));
  for (std::size_t i = 0; i < ids.size(); ++i) {
    if (forest.find(i) != i)
      continue;
    const std::size_t members = forest.size_of(i);
    c.at_least_2 += members >= 2 ? 1 : 0;
    c.at_least_10 += members >= 10 ? 1 : 0;
    c.largest = std::max(c.largest, members);
  }
  return c;
}

std::vector<BridgedPair> bridged_pairs(const Simulation& sim) {
  std::vector<PairHistoryRecord> pairs;
  std::vector<WallHistoryRecord> walls;
  sim.collect_history(pairs, walls);
  std::vector<BridgedPair> out;
  for (const PairHistoryRecord& r : pairs) {
    if (r.state.bridged())
      out.push_back({r.owner, r.other});
  }
  return out;
}

BenchResult run_case(const BenchCase& c, PreparedBed prepared, const BenchOptions& options) {
  if (options.steps < 1)
    throw Error("bench: --steps must be at least 1");
  if (options.repeats < 1)
    throw Error("bench: --repeat must be at least 1");
  const Config config = case_config(c, options.params, options.threads, options.overrides);
  const DrumGeometry drum = case_drum(prepared.bed, config);
  ParticleStore particles = std::move(prepared.bed.particles); // one copy less in the peak memory
  wet_case(c, config, prepared.marked, particles);
  const SimulationParameters params = simulation_parameters(config, particles);
  BenchResult r = result_setup(c, options, prepared, particles, params, drum);

  std::vector<OneRun> runs;
  try {
    for (int rep = 0; rep < options.repeats; ++rep) {
      // The last repeat takes the particles themselves: with --repeat 1 the process holds one copy.
      runs.push_back(rep + 1 < options.repeats
                         ? run_once(particles, params, drum, options, c.wet)
                         : run_once(std::move(particles), params, drum, options, c.wet));
      log_to(options, fmt::format("bench: {} repeat {}/{}: {:.1f} ns/particle-step", c.name,
                                  rep + 1, options.repeats,
                                  runs.back().wall * 1e9 /
                                      (static_cast<double>(options.steps) *
                                       static_cast<double>(r.particles))));
    }
  } catch (const SimulationError& e) {
    r.error = e.what();
    r.peak_rss_mib = r.peak_rss_sum_mib = peak_rss_mib();
    log_to(options, fmt::format("bench: {} stopped: {}", c.name, r.error));
    return r;
  }
  for (const OneRun& one : runs)
    r.wall_seconds_samples.push_back(one.wall);
  // The median repeat (the lower middle one for an even count) gives the phases and counters.
  const OneRun& mid = runs[median_index(r.wall_seconds_samples)];
  r.wall_seconds = mid.wall; // the median run itself, so that its phases add up to it
  r.cpu_seconds = mid.cpu;
  r.phase_seconds = mid.phases;
  double in_phases = 0.0;
  for (double s : mid.phases)
    in_phases += s;
  r.other_seconds = std::max(0.0, mid.wall - in_phases);
  r.neighbor_builds = mid.builds;
  r.contacts = mid.contacts;
  r.wall_contacts = mid.wall_contacts;
  r.bridges = mid.bridges;
  r.neighbor_slots = mid.list_slots;
  r.wall_slots = mid.wall_slots;
  r.max_speed_m_s = mid.max_speed;
  r.clusters_start = mid.clusters_start;
  r.clusters_end = mid.clusters_end;
  set_rates(r);
  r.peak_rss_mib = r.peak_rss_sum_mib = peak_rss_mib();
  return r;
}

std::vector<BenchResult> run_bench(const BenchOptions& options,
                                   const std::function<void(const BenchResult&)>& on_result) {
  std::vector<BenchResult> results;
  for (const BenchCase* c : selected_cases(options)) {
    results.push_back(run_case(*c, prepare_bed(*c, options), options));
    if (on_result)
      on_result(results.back());
  }
  return results;
}

double peak_rss_mib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0; // KiB on Linux
}

double process_cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  const auto tv = [](const timeval& t) {
    return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec);
  };
  return tv(u.ru_utime) + tv(u.ru_stime);
}

} // namespace granudrum::bench
