// The throughput benchmark: cases, bed preparation (fill once, cache, tile), the timed loop,
// the per-phase breakdown and the result formats.
#include "granudrum/sim/bench.hpp"

#include "granudrum/analysis/bed_measures.hpp"
#include "granudrum/analysis/union_find.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/liquid/wetting.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sim/drum_setup.hpp"
#include "granudrum/sim/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fmt/format.h>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>
#include <sys/resource.h>
#include <thread>
#include <unistd.h>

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

Bed read_lammps_data_bed(const std::filesystem::path& path, double diameter_m, double length_m,
                         int n_facets, std::vector<ParticleId>* marked) {
  std::ifstream in(path);
  if (!in)
    throw Error(fmt::format("cannot read the peer bed '{}'", path.string()));
  std::string line;
  std::size_t line_no = 0, declared = 0;
  bool in_atoms = false;
  struct Row {
    long id;
    int type;
    double d, rho, x, y, z;
  };
  std::vector<Row> rows;
  const auto fail = [&](const std::string& what) {
    throw Error(fmt::format("{}:{}: {}", path.string(), line_no, what));
  };
  while (std::getline(in, line)) {
    ++line_no;
    if (line_no == 1)
      continue; // the title line
    const auto hash = line.find('#');
    const std::string body = line.substr(0, hash);
    std::istringstream ss(body);
    std::vector<std::string> words;
    for (std::string w; ss >> w;)
      words.push_back(w);
    if (words.empty())
      continue;
    if (words.size() == 2 && words[1] == "atoms") {
      declared = static_cast<std::size_t>(std::stoull(words[0]));
      continue;
    }
    if (std::isalpha(static_cast<unsigned char>(words[0][0]))) { // a section header
      in_atoms = words[0] == "Atoms";
      continue;
    }
    if (!in_atoms)
      continue;
    if (words.size() < 7)
      fail("an Atoms line needs 'id type diameter density x y z' (atom_style granular/sphere)");
    Row r{};
    try {
      r.id = std::stol(words[0]);
      r.type = std::stoi(words[1]);
      r.d = std::stod(words[2]);
      r.rho = std::stod(words[3]);
      r.x = std::stod(words[4]);
      r.y = std::stod(words[5]);
      r.z = std::stod(words[6]);
    } catch (const std::exception&) {
      fail("malformed number in an Atoms line");
    }
    if (!(r.d > 0.0) || !(r.rho > 0.0))
      fail("diameter and density must be positive");
    rows.push_back(r);
  }
  if (rows.empty())
    throw Error(fmt::format("'{}' holds no Atoms section", path.string()));
  if (declared != 0 && declared != rows.size()) {
    throw Error(
        fmt::format("'{}' declares {} atoms but lists {}", path.string(), declared, rows.size()));
  }
  std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.id < b.id; });
  Bed bed;
  bed.drum_diameter_m = diameter_m;
  bed.drum_length_m = length_m;
  bed.drum_n_facets = n_facets;
  bed.density_kg_m3 = rows.front().rho;
  bed.particles.reserve(rows.size());
  for (const Row& r : rows) {
    const ParticleId id = bed.particles.add({r.x, r.y, r.z + 0.5 * length_m}, 0.5 * r.d, r.rho);
    if (marked && r.type == 2)
      marked->push_back(id);
  }
  const double R = 0.5 * diameter_m;
  const auto x = bed.particles.position();
  const auto rad = bed.particles.radius();
  DrumGeometry g;
  g.diameter_m = diameter_m;
  g.length_m = length_m;
  g.n_facets = n_facets;
  check_particles_inside(bed.particles, g);
  bed.fill_level = fill_level(bed_height(x, rad, R), diameter_m);
  try {
    bed.packing_fraction = packing_fraction(x, rad, R, length_m, 0.5 * bed.fill_level * diameter_m,
                                            2.0 * bed.particles.max_radius());
  } catch (const Error&) {
    bed.packing_fraction = 0.0;
  }
  return bed;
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

namespace {
constexpr std::array<Phase, 8> shown_phases = {
    Phase::Neighbor,  Phase::PairForces, Phase::WallForces, Phase::Dissipative,
    Phase::Integrate, Phase::Liquid,     Phase::Analysis,   Phase::Output};
} // namespace

namespace {
// "threads=T" on one process, "ranks=R threads=T" on MPI.
std::string layout(const BenchResult& r) {
  return r.mpi ? fmt::format("ranks={} threads={}", r.ranks, r.threads)
               : fmt::format("threads={}", r.threads);
}

std::string format_clusters(const BridgeClusters& c) {
  return fmt::format("{} bridges, {} clusters >= 2, {} >= 10, largest {}", c.bridges, c.at_least_2,
                     c.at_least_10, c.largest);
}
} // namespace

std::string format_result(const BenchResult& r) {
  if (!r.error.empty()) {
    return fmt::format("{}  params={}  {}  {} particles ({} wet): FAILED: {}\n", r.case_name,
                       r.params, layout(r), r.particles, r.wet_particles, r.error);
  }
  std::string s =
      fmt::format("{}  params={} (gamma {:g} N s/m, dt {:g} s)  {}  {} particles ({} wet), "
                  "drum {:g} mm long, {} steps after {} warm-up, bed: {}\n",
                  r.case_name, r.params, r.gamma_Ns_m, r.dt_s, layout(r), r.particles,
                  r.wet_particles, r.drum_length_m * 1e3, r.steps, r.warmup, r.bed_source);
  std::string samples;
  for (double w : r.wall_seconds_samples) {
    samples +=
        fmt::format("{}{:.1f}", samples.empty() ? "" : " ",
                    w * 1e9 / (static_cast<double>(r.steps) * static_cast<double>(r.particles)));
  }
  s += fmt::format("  {:.4g} particle-steps/s   {:.1f} ns/particle-step{}   {:.3g} rotations/hour  "
                   " peak RSS {:.1f} MiB\n",
                   r.particle_steps_per_second, r.ns_per_particle_step,
                   r.wall_seconds_samples.size() > 1
                       ? fmt::format(" (median of {}: {})", r.wall_seconds_samples.size(), samples)
                       : "",
                   r.rotations_per_hour, r.peak_rss_mib);
  s += "  phases, ns/particle-step (% of the timed loop):";
  const double per = 1e9 / (static_cast<double>(r.steps) * static_cast<double>(r.particles));
  for (Phase p : shown_phases) {
    const double sec = r.phase_seconds[static_cast<std::size_t>(p)];
    s += fmt::format(" {} {:.1f} ({:.0f}%)", phase_names[static_cast<std::size_t>(p)], sec * per,
                     100.0 * sec / r.wall_seconds);
  }
  s += fmt::format(" other {:.1f} ({:.0f}%)\n", r.other_seconds * per,
                   100.0 * r.other_seconds / r.wall_seconds);
  s += fmt::format("  neighbour builds {} (every {:.0f} steps), list slots {} ({:.1f} per "
                   "particle), wall slots {}, "
                   "contacts {}, wall contacts {}, bridges {}, "
                   "max speed {:.3g} m/s, CPU/wall {:.2f} (CPU time {:.1f} ns/particle-step)\n",
                   r.neighbor_builds,
                   r.neighbor_builds
                       ? static_cast<double>(r.steps) / static_cast<double>(r.neighbor_builds)
                       : 0.0,
                   r.neighbor_slots,
                   static_cast<double>(r.neighbor_slots) /
                       static_cast<double>(std::max<std::size_t>(1, r.particles)),
                   r.wall_slots, r.contacts, r.wall_contacts, r.bridges, r.max_speed_m_s,
                   r.cpu_seconds / r.wall_seconds, r.cpu_ns_per_particle_step);
  if (r.wet_particles > 0) {
    s += fmt::format("  bridge clusters: start {}; end {}\n", format_clusters(r.clusters_start),
                     format_clusters(r.clusters_end));
  }
  if (r.mpi) {
    std::string owned;
    for (const RankFigures& f : r.per_rank)
      owned += fmt::format("{}{}+{}", owned.empty() ? "" : " ", f.owned, f.ghosts);
    s += fmt::format(
        "  MPI: {:.1f} core-ns/particle-step ({} ranks x {} threads), comm max {:.3g} s "
        "mean {:.3g} s ({:.0f}% of the wall time), imbalance {:.3f} (max {:.3f}), "
        "{} rebalances, {} particles migrated, halo {:.3g} um, owned+ghosts per rank {}, "
        "peak RSS max {:.1f} MiB sum {:.1f} MiB\n",
        r.core_ns_per_particle_step, r.ranks, r.threads, r.comm_seconds_max, r.comm_seconds_mean,
        100.0 * r.comm_seconds_max / r.wall_seconds, r.imbalance, r.max_imbalance, r.rebalances,
        r.migrated, r.halo_width_m * 1e6, owned, r.peak_rss_mib, r.peak_rss_sum_mib);
  }
  return s;
}

std::string format_table(std::span<const BenchResult> results) {
  std::string s = fmt::format("{:<14} {:<6} {:>5} {:>3} {:>9} {:>9} {:>7} {:>11} {:>8} {:>8}",
                              "case", "params", "ranks", "thr", "particles", "ns/p-step", "CPU ns",
                              "p-steps/s", "rot/h", "RSS MiB");
  for (Phase p : shown_phases) {
    if (p == Phase::Analysis)
      continue;
    s += fmt::format(" {:>7.7}", phase_names[static_cast<std::size_t>(p)]);
  }
  s += fmt::format(" {:>7}\n", "other");
  for (const BenchResult& r : results) {
    if (!r.error.empty()) {
      s += fmt::format("{:<14} {:<6} {:>5} {:>3} {:>9} FAILED (see above)\n", r.case_name, r.params,
                       r.ranks, r.threads, r.particles);
      continue;
    }
    s += fmt::format("{:<14} {:<6} {:>5} {:>3} {:>9} {:>9.1f} {:>7.1f} {:>11.4g} {:>8.3g} {:>8.1f}",
                     r.case_name, r.params, r.ranks, r.threads, r.particles, r.ns_per_particle_step,
                     r.cpu_ns_per_particle_step, r.particle_steps_per_second, r.rotations_per_hour,
                     r.peak_rss_mib);
    const double per = 1e9 / (static_cast<double>(r.steps) * static_cast<double>(r.particles));
    for (Phase p : shown_phases) {
      if (p == Phase::Analysis)
        continue;
      s += fmt::format(" {:>7.1f}", r.phase_seconds[static_cast<std::size_t>(p)] * per);
    }
    s += fmt::format(" {:>7.1f}\n", r.other_seconds * per);
  }
  s += "(phase columns: wall-clock ns per particle-step; 'CPU ns': CPU time of all threads per "
       "particle-step; "
       "'output' is the per-sample analysis of a run";
  if (std::any_of(results.begin(), results.end(),
                  [](const BenchResult& r) { return r.mpi && r.ranks > 1; })) {
    s += "; on several ranks: CPU ns and RSS of all ranks together, each phase the slowest rank's";
  }
  s += ")\n";
  return s;
}

nlohmann::json to_json(const BenchResult& r) {
  nlohmann::json phases;
  for (std::size_t k = 0; k < phase_names.size(); ++k)
    phases[std::string(phase_names[k])] = r.phase_seconds[k];
  phases["other"] = r.other_seconds;
  const auto clusters = [](const BridgeClusters& c) {
    return nlohmann::json{{"bridges", c.bridges},
                          {"at_least_2", c.at_least_2},
                          {"at_least_10", c.at_least_10},
                          {"largest", c.largest}};
  };
  nlohmann::json ranks = nlohmann::json::array();
  for (const RankFigures& f : r.per_rank) {
    ranks.push_back({{"owned", f.owned},
                     {"ghosts", f.ghosts},
                     {"wall_seconds", f.wall_seconds},
                     {"compute_seconds", f.compute_seconds},
                     {"comm_seconds", f.comm_seconds},
                     {"sent", f.sent},
                     {"peak_rss_mib", f.peak_rss_mib}});
  }
  return {{"case", r.case_name},
          {"params", r.params},
          {"ranks", r.ranks},
          {"mpi", r.mpi},
          {"threads", r.threads},
          {"particles", r.particles},
          {"wet_particles", r.wet_particles},
          {"drum_length_m", r.drum_length_m},
          {"dt_s", r.dt_s},
          {"gamma_Ns_m", r.gamma_Ns_m},
          {"omega_rad_s", r.omega_rad_s},
          {"steps", r.steps},
          {"warmup", r.warmup},
          {"bed_source", r.bed_source},
          {"bed_prepare_seconds", r.bed_prepare_seconds},
          {"wall_seconds_samples", r.wall_seconds_samples},
          {"wall_seconds", r.wall_seconds},
          {"cpu_seconds", r.cpu_seconds},
          {"particle_steps_per_second", r.particle_steps_per_second},
          {"ns_per_particle_step", r.ns_per_particle_step},
          {"cpu_ns_per_particle_step", r.cpu_ns_per_particle_step},
          {"rotations_per_hour", r.rotations_per_hour},
          {"phase_seconds", phases},
          {"neighbor_builds", r.neighbor_builds},
          {"contacts", r.contacts},
          {"wall_contacts", r.wall_contacts},
          {"bridges", r.bridges},
          {"neighbor_slots", r.neighbor_slots},
          {"wall_slots", r.wall_slots},
          {"max_speed_m_s", r.max_speed_m_s},
          {"peak_rss_mib", r.peak_rss_mib},
          {"peak_rss_sum_mib", r.peak_rss_sum_mib},
          {"core_ns_per_particle_step", r.core_ns_per_particle_step},
          {"clusters_start", clusters(r.clusters_start)},
          {"clusters_end", clusters(r.clusters_end)},
          {"comm_seconds_max", r.comm_seconds_max},
          {"comm_seconds_mean", r.comm_seconds_mean},
          {"imbalance", r.imbalance},
          {"max_imbalance", r.max_imbalance},
          {"rebalances", r.rebalances},
          {"migrated", r.migrated},
          {"halo_width_m", r.halo_width_m},
          {"per_rank", ranks},
          {"error", r.error}};
}

nlohmann::json results_json(std::span<const BenchResult> results, const BenchOptions& options) {
  char host[256] = {};
  gethostname(host, sizeof(host) - 1);
  double load[3] = {0, 0, 0};
  getloadavg(load, 3);
  nlohmann::json list = nlohmann::json::array();
  for (const BenchResult& r : results)
    list.push_back(to_json(r));
  std::vector<std::string> names;
  for (const BenchCase* c : selected_cases(options))
    names.emplace_back(c->name);
  return {{"version", GRANUDRUM_VERSION},
          {"machine",
           {{"host", host},
            {"hardware_threads", std::thread::hardware_concurrency()},
            {"load_average", {load[0], load[1], load[2]}}}},
          {"options",
           {{"cases", names},
            {"params", std::string(to_string(options.params))},
            {"threads", options.threads},
            {"steps", options.steps},
            {"warmup", options.warmup},
            {"repeats", options.repeats},
            {"sample_every", options.sample_every},
            {"beds_dir", options.beds_dir.string()},
            {"peer_bed", options.peer_bed.string()},
            {"overrides", options.overrides}}},
          {"results", list}};
}

} // namespace granudrum::bench
