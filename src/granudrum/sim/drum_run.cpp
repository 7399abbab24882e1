// The dry drum run: set-up from the configuration, the sampling loop and the outputs.
#include "granudrum/sim/drum_run.hpp"

#include "granudrum/analysis/bed_measures.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/io/snapshot_csv.hpp"
#include "granudrum/io/vtk_writer.hpp"
#include "granudrum/liquid/wetting.hpp"
#include "granudrum/walls/drum_mesh.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fmt/format.h>
#include <fstream>

namespace granudrum {

namespace {
ContactLaw contact_law(const ContactLawConfig& c) {
  ContactLaw law;
  law.normal.k_n = c.k_n_N_m;
  law.tangential.k_t = c.k_t_N_m;
  law.tangential.mu = c.friction;
  law.gamma_n = c.gamma_n_Ns_m;
  law.gamma_t = c.gamma_t_Ns_m;
  return law;
}

double solid_volume(const std::vector<double>& diameters) {
  double v = 0.0;
  for (double d : diameters) v += pi / 6.0 * d * d * d;
  return v;
}
} // namespace

SimulationParameters simulation_parameters(const Config& config, const ParticleStore& particles) {
  SimulationParameters p;
  p.gravity = {0.0, -config.drum.gravity_m_s2, 0.0};
  p.particle = contact_law(config.contact.particle);
  p.wall = contact_law(config.contact.wall);
  p.skin = config.run.skin_fraction * config.particles.d_min_m;
  const LiquidConfig& lc = config.liquid;
  p.liquid.enabled = config.granulation.enabled;
  const double theta = lc.contact_angle_rad();
  if (lc.capillary_law == CapillaryLaw::willett) {
    p.liquid.capillary = WillettCapillary{lc.surface_tension_N_m, theta};
  } else {
    p.liquid.capillary = RichefeuCapillary{lc.surface_tension_N_m, theta};
  }
  p.liquid.lubrication = NormalLubrication{lc.viscosity_Pa_s, lc.asperity_m};
  p.liquid.mode = lc.distribution == LiquidDistribution::local ? LiquidMode::Local : LiquidMode::Global;
  p.liquid.coulomb_includes_capillary = lc.coulomb_includes_capillary;
  if (config.run.dt_s) {
    p.dt = *config.run.dt_s;
  } else {
    StabilityInputs in;
    in.min_mass = particles.empty() ? config.particles.density_kg_m3 * pi / 6.0 * std::pow(config.particles.d_min_m, 3)
                                    : *std::min_element(particles.mass().begin(), particles.mass().end());
    in.min_radius = 0.5 * config.particles.d_min_m;
    in.particle = {p.particle.normal.k_n, p.particle.tangential.k_t, p.particle.gamma_n, p.particle.gamma_t};
    in.wall = {p.wall.normal.k_n, p.wall.tangential.k_t, p.wall.gamma_n, p.wall.gamma_t};
    p.dt = auto_time_step(in, config.run.dt_safety);
  }
  return p;
}

DrumGeometry drum_geometry(const Config& config, double solid_volume_m3) {
  DrumGeometry d;
  d.n_facets = static_cast<int>(config.drum.n_facets);
  d.stl_file = config.drum.stl_file;
  d.stl_scale_to_m = config.drum.stl_scale_to_m;
  if (config.drum.size_input == DrumSizeInput::diameter) {
    d.diameter_m = config.drum.diameter_m;
    d.length_m = config.drum.length_m > 0.0 ? config.drum.length_m : d.diameter_m;
  } else {
    // The configuration derives L = d_c from its own estimate of d_c; the drum is sized here
    // from the sampled particles, so a derived length follows the new diameter.
    const bool length_given = config.drum.length_m > 0.0 && config.drum.length_m != config.drum.diameter_m;
    const std::optional<double> length = length_given ? std::optional<double>(config.drum.length_m) : std::nullopt;
    d.diameter_m = drum_diameter_for_fill(solid_volume_m3, config.drum.fill_level,
                                          config.fill.packing_fraction_guess, length);
    d.length_m = length ? *length : d.diameter_m;
  }
  d.omega_rad_s = config.drum.rotation_input == RotationInput::omega
                      ? config.drum.omega_rad_s
                      : omega_from_froude(config.drum.froude, d.diameter_m, config.drum.gravity_m_s2);
  return d;
}

Bed make_bed(const Config& config, const ProgressCallback& progress) {
  const auto& pc = config.particles;
  const SizeDistribution dist(pc.d_min_m, pc.alpha, pc.distribution);
  Rng rng(pc.seed);
  const std::vector<double> diameters = dist.sample(pc.count, rng);
  FillParameters fp;
  fp.drum = drum_geometry(config, solid_volume(diameters));
  ParticleStore probe;
  probe.add({}, 0.5 * *std::min_element(diameters.begin(), diameters.end()), pc.density_kg_m3);
  fp.sim = simulation_parameters(config, probe);
  fp.density_kg_m3 = pc.density_kg_m3;
  fp.insertion_height_fraction = config.fill.insertion_height_fraction;
  fp.ke_per_particle_J = config.fill.ke_per_particle_J;
  fp.max_time_s = config.fill.max_time_s;
  fp.seed = pc.seed;
  const auto cb = [&](const FillProgress& f) {
    if (progress) progress({"fill", f.time_s, static_cast<double>(f.inserted), 0.0, f.ke_per_particle_J});
  };
  FillResult fr = fill_drum(fp, diameters, cb);
  Bed bed;
  bed.drum_diameter_m = fp.drum.diameter_m;
  bed.drum_length_m = fp.drum.length_m;
  bed.drum_n_facets = fp.drum.n_facets;
  bed.density_kg_m3 = pc.density_kg_m3;
  bed.fill_level = fr.fill_level;
  bed.packing_fraction = fr.packing_fraction;
  bed.seed = pc.seed;
  bed.particles = std::move(fr.particles);
  return bed;
}

void check_particles_inside(const ParticleStore& particles, const DrumGeometry& drum) {
  const double R = 0.5 * drum.diameter_m;
  const auto x = particles.position();
  const auto r = particles.radius();
  for (std::size_t i = 0; i < particles.size(); ++i) {
    const double rho = std::hypot(x[i].x, x[i].y);
    if (!is_finite(x[i]) || rho > R + r[i] || x[i].z < -r[i] || x[i].z > drum.length_m + r[i]) {
      throw SimulationError(fmt::format(
          "particle {} left the drum: position ({:.6g}, {:.6g}, {:.6g}) m, distance from the axis {:.6g} m "
          "(drum radius {:.6g} m, length {:.6g} m). Reduce dt (run.dt_s) or check the stiffness and damping.",
          particles.id()[i], x[i].x, x[i].y, x[i].z, rho, R, drum.length_m));
    }
  }
}

namespace {

struct Sample {
  double kinetic = 0.0, mean_speed = 0.0, beta_deg = 0.0;
};

Sample measure(const Simulation& sim) {
  const ParticleStore& p = sim.particles();
  const Energies e = sim.energies();
  double speed = 0.0;
  for (const Vec3& v : p.velocity()) speed += norm(v);
  Sample s;
  s.kinetic = e.translational + e.rotational;
  s.mean_speed = speed / static_cast<double>(std::max<std::size_t>(1, p.size()));
  s.beta_deg = free_surface_angle(p.position(), p.radius()) * 180.0 / pi;
  return s;
}

void prepare_outdir(const std::filesystem::path& dir, bool force) {
  namespace fs = std::filesystem;
  if (fs::exists(dir)) {
    if (!force) {
      throw Error(fmt::format("output folder '{}' already exists; choose another -o, or pass --force to overwrite it",
                              dir.string()));
    }
    fs::remove_all(dir);
  }
  std::error_code ec;
  fs::create_directories(dir / "snapshots", ec);
  if (ec) throw Error(fmt::format("cannot create output folder '{}': {}", dir.string(), ec.message()));
}

} // namespace

RunResult run_drum(const Config& config, const Bed& bed, const RunOptions& options) {
  namespace fs = std::filesystem;
  const auto log = [&](const std::string& s) {
    if (options.log) options.log(s);
  };
  DrumGeometry drum;
  drum.diameter_m = bed.drum_diameter_m;
  drum.length_m = bed.drum_length_m;
  drum.n_facets = bed.drum_n_facets;
  drum.stl_file = config.drum.stl_file;
  drum.stl_scale_to_m = config.drum.stl_scale_to_m;
  drum.omega_rad_s = config.drum.rotation_input == RotationInput::omega
                         ? config.drum.omega_rad_s
                         : omega_from_froude(config.drum.froude, drum.diameter_m, config.drum.gravity_m_s2);
  const SimulationParameters params = simulation_parameters(config, bed.particles);
  Simulation sim(bed.particles, params);
  sim.add_wall(make_drum_wall(drum));
  const GranulationConfig& gc = config.granulation;
  bool wetted = false;
  const auto wet_now = [&] {
    const WettingResult w = wet_particles(sim.particles(), gc.n_granule, gc.n_wet, config.liquid.liquid_content,
                                          config.run.seed);
    sim.invalidate_lists();
    wetted = true;
    log(fmt::format("wetting: {} granule particles (probe radius {:.4g} m) and {} free wet particles, "
                    "{:.4g} m^3 of liquid",
                    w.granule.size(), w.probe_radius_m, w.free_wet.size(), w.total_liquid_m3));
  };
  if (gc.enabled && gc.wet_after_rotations <= 0.0) wet_now();
  const StabilityReport stability = sim.stability();
  log(stability.to_string());
  stability.require_stable();
  check_particles_inside(sim.particles(), drum);

  prepare_outdir(options.outdir, options.force);
  write_file_atomic(options.outdir / "config.toml", to_toml(config));

  const double period_s = 2.0 * pi / std::abs(drum.omega_rad_s);
  const auto total_steps = static_cast<std::uint64_t>(std::llround(config.run.rotations * period_s / params.dt));
  const std::uint64_t sample_every = std::max<std::size_t>(1, config.run.sample_every_steps);
  const std::uint64_t snapshot_every =
      config.run.snapshot_every_rotations > 0.0
          ? std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::llround(config.run.snapshot_every_rotations * period_s / params.dt)))
          : 0;
  log(fmt::format("drum: d_c = {:.6g} m, L = {:.6g} m, {} facets, omega = {:.6g} rad/s (period {:.6g} s); "
                  "{} particles; dt = {:.4g} s; {} steps for {} rotations",
                  drum.diameter_m, drum.length_m, drum.n_facets, drum.omega_rad_s, period_s, sim.particles().size(),
                  params.dt, total_steps, config.run.rotations));

  CsvWriter series(options.outdir / "timeseries.csv",
                   {"step", "t_s", "N_r", "kinetic_energy_J", "mean_speed_m_s", "beta_deg", "contacts", "wall_contacts",
                    "bridges", "liquid_total_m3"});
  PvdWriter particles_pvd(options.outdir / "particles.pvd");
  PvdWriter drum_pvd(options.outdir / "drum.pvd");
  int frame = 0;
  const auto snapshot = [&] {
    const std::string stem = fmt::format("frame_{:06d}", frame++);
    write_snapshot_csv(options.outdir / "snapshots" / (stem + ".csv"), sim.particles());
    if (config.output.vtk) {
      write_particles_vtu(options.outdir / "snapshots" / (stem + ".vtu"), sim.particles());
      write_mesh_vtu(options.outdir / "snapshots" / ("drum_" + stem + ".vtu"), sim.walls()[0].mesh, sim.walls()[0].motion);
      particles_pvd.add(sim.time(), fs::path("snapshots") / (stem + ".vtu"));
      drum_pvd.add(sim.time(), fs::path("snapshots") / ("drum_" + stem + ".vtu"));
    }
  };
  const auto sample = [&] {
    const Sample s = measure(sim);
    const LiquidBalance liquid = sim.liquid_balance();
    const double row[] = {static_cast<double>(sim.step_count()), sim.time(), rotations(drum.omega_rad_s, sim.time()),
                          s.kinetic, s.mean_speed, s.beta_deg, static_cast<double>(sim.pair_contacts()),
                          static_cast<double>(sim.wall_contacts()), static_cast<double>(liquid.bridges),
                          liquid.total()};
    series.row(row);
    series.flush();
    return s;
  };

  const auto wall_start = std::chrono::steady_clock::now();
  sim.prepare();
  sample();
  snapshot();
  std::uint64_t next_snapshot = snapshot_every;
  double beta_sum = 0.0, speed_sum = 0.0;
  std::size_t late_samples = 0;
  auto last_report = wall_start;
  while (sim.step_count() < total_steps) {
    const std::uint64_t chunk = std::min(sample_every - sim.step_count() % sample_every, total_steps - sim.step_count());
    sim.run(chunk);
    if (gc.enabled && !wetted && rotations(drum.omega_rad_s, sim.time()) >= gc.wet_after_rotations) wet_now();
    if (sim.step_count() % sample_every == 0 || sim.step_count() == total_steps) {
      check_particles_inside(sim.particles(), drum);
      const Sample s = sample();
      if (rotations(drum.omega_rad_s, sim.time()) >= 0.5 * config.run.rotations) {
        beta_sum += s.beta_deg;
        speed_sum += s.mean_speed;
        ++late_samples;
      }
    }
    if (snapshot_every > 0 && sim.step_count() >= next_snapshot) {
      snapshot();
      next_snapshot += snapshot_every;
    }
    const auto now = std::chrono::steady_clock::now();
    if (options.progress && (now - last_report > std::chrono::milliseconds(250) || sim.step_count() == total_steps)) {
      last_report = now;
      const double wall = std::chrono::duration<double>(now - wall_start).count();
      const double done = rotations(drum.omega_rad_s, sim.time());
      const double rate = wall > 0.0 ? done / wall * 3600.0 : 0.0;
      options.progress({"run", done, config.run.rotations, rate, rate > 0.0 ? (config.run.rotations - done) / rate * 3600.0 : 0.0});
    }
  }
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  if (snapshot_every == 0 || next_snapshot - snapshot_every != sim.step_count()) snapshot(); // the final state

  RunResult result;
  result.steps = sim.step_count();
  result.simulated_rotations = rotations(drum.omega_rad_s, sim.time());
  result.wall_seconds = wall_s;
  result.ns_per_particle_step =
      result.steps > 0 ? wall_s * 1e9 / (static_cast<double>(result.steps) * static_cast<double>(sim.particles().size())) : 0.0;

  nlohmann::json summary;
  summary["version"] = GRANUDRUM_VERSION;
  summary["config"] = to_json(config);
  summary["seed"] = config.run.seed;
  summary["bed"] = {{"fill_level", bed.fill_level}, {"packing_fraction", bed.packing_fraction}, {"seed", bed.seed},
                    {"particles", bed.particles.size()}};
  summary["drum"] = {{"diameter_m", drum.diameter_m}, {"length_m", drum.length_m}, {"n_facets", drum.n_facets},
                     {"omega_rad_s", drum.omega_rad_s}, {"angle_rad", sim.walls()[0].motion.angle()}};
  summary["steps"] = result.steps;
  summary["dt_s"] = params.dt;
  summary["rotations"] = result.simulated_rotations;
  summary["wall_time_s"] = wall_s;
  summary["ns_per_particle_step"] = result.ns_per_particle_step;
  summary["beta_deg"] = late_samples ? beta_sum / static_cast<double>(late_samples) : measure(sim).beta_deg;
  summary["mean_speed_m_s"] = late_samples ? speed_sum / static_cast<double>(late_samples) : measure(sim).mean_speed;
  nlohmann::json entries = nlohmann::json::array();
  for (const auto& e : stability.entries) entries.push_back({{"name", e.name}, {"measure", e.measure}, {"value", e.value}});
  summary["stability"] = {{"dt_s", stability.dt}, {"entries", entries}};
  nlohmann::json phases;
  for (std::size_t k = 0; k < phase_names.size(); ++k) phases[std::string(phase_names[k])] = sim.timers().seconds(static_cast<Phase>(k));
  summary["phase_seconds"] = phases;
  write_json_atomic(options.outdir / "summary.json", summary);

  if (config.output.picture && !options.tools_dir.empty()) {
    const fs::path script = options.tools_dir / "plot_drum.py";
    const std::string cmd = fmt::format("python3 '{}' '{}' > '{}' 2>&1", script.string(), options.outdir.string(),
                                        (options.outdir / "plot.log").string());
    result.picture_written = fs::exists(script) && std::system(cmd.c_str()) == 0;
    if (!result.picture_written) log(fmt::format("note: the picture was not made; see {}", (options.outdir / "plot.log").string()));
  }
  return result;
}

} // namespace granudrum
