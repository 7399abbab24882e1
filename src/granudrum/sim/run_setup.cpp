// The set-up of a drum run from a configuration and a bed: the engine's parameters, the drum, the
// filled bed, and the checks of a run's inputs and output folder before anything is simulated.
#include "granudrum/sim/run_setup.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/io/run_folder.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <fstream>
#include <optional>
#include <unistd.h>

namespace granudrum {

namespace {
ContactLaw contact_law(const ContactLawConfig& c) {
  ContactLaw law;
  law.normal.k_n = c.k_n_N_m;
  law.tangential.k_t = c.k_t_N_m;
  law.tangential.mu = c.friction;
  law.gamma_n = c.gamma_n_Ns_m;
  law.gamma_t = c.gamma_t_Ns_m;
  law.rolling_friction = c.rolling_friction;
  return law;
}

double solid_volume(const std::vector<double>& diameters) {
  double v = 0.0;
  for (double d : diameters)
    v += pi / 6.0 * d * d * d;
  return v;
}
} // namespace

SimulationParameters simulation_parameters(const Config& config, const ParticleStore& particles) {
  SimulationParameters p;
  p.gravity = {0.0, -config.drum.gravity_m_s2, 0.0};
  p.particle = contact_law(config.contact.particle);
  p.wall = contact_law(config.contact.wall);
  p.skin = config.run.skin_fraction * config.particles.d_min_m;
  p.threads = config.run.threads;
  p.sweep_substeps = config.run.sweep_substeps;
  const LiquidConfig& lc = config.liquid;
  p.liquid.enabled = config.granulation.enabled;
  const double theta = lc.contact_angle_rad();
  if (lc.capillary_law == CapillaryLaw::willett) {
    p.liquid.capillary = WillettCapillary{lc.surface_tension_N_m, theta};
  } else {
    p.liquid.capillary = RichefeuCapillary{lc.surface_tension_N_m, theta};
  }
  p.liquid.lubrication = NormalLubrication{lc.viscosity_Pa_s, lc.asperity_m};
  p.liquid.mode =
      lc.distribution == LiquidDistribution::local ? LiquidMode::Local : LiquidMode::Global;
  p.liquid.coulomb_includes_capillary = lc.coulomb_includes_capillary;
  if (config.run.dt_s) {
    p.dt = *config.run.dt_s;
  } else {
    StabilityInputs in;
    in.min_mass =
        particles.empty()
            ? config.particles.density_kg_m3 * pi / 6.0 * std::pow(config.particles.d_min_m, 3)
            : *std::min_element(particles.mass().begin(), particles.mass().end());
    in.min_radius = 0.5 * config.particles.d_min_m;
    in.particle = {p.particle.normal.k_n, p.particle.tangential.k_t, p.particle.gamma_n,
                   p.particle.gamma_t};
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
    const bool length_given =
        config.drum.length_m > 0.0 && config.drum.length_m != config.drum.diameter_m;
    const std::optional<double> length =
        length_given ? std::optional<double>(config.drum.length_m) : std::nullopt;
    d.diameter_m = drum_diameter_for_fill(solid_volume_m3, config.drum.fill_level,
                                          config.fill.packing_fraction_guess, length);
    d.length_m = length ? *length : d.diameter_m;
  }
  d.omega_rad_s =
      config.drum.rotation_input == RotationInput::omega
          ? config.drum.omega_rad_s
          : omega_from_froude(config.drum.froude, d.diameter_m, config.drum.gravity_m_s2);
  return d;
}

double estimated_run_bytes(std::size_t particles) {
  // Measured from the peak resident size of quick-drum fills and runs of 200 and 600 particles:
  // about 2 kB a particle (the store, the neighbour list with its history, the wall list, the
  // analysis). Half of it is the bound, so that a refusal is never wrong.
  constexpr double bytes_per_particle = 1000.0;
  return bytes_per_particle * static_cast<double>(particles);
}

double available_memory_bytes() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  double bytes = pages > 0 && page > 0 ? static_cast<double>(pages) * static_cast<double>(page) : 0;
  // A container's limit (cgroup v2, then v1) is what the kernel enforces with its OOM killer.
  for (const char* limit_file :
       {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"}) {
    std::ifstream in(limit_file);
    double limit = 0.0;
    if (in >> limit && limit > 0.0 && (bytes == 0.0 || limit < bytes))
      bytes = limit;
  }
  return bytes;
}

void check_memory_fits(std::size_t particles, double available_bytes, const std::string& what) {
  const double need = estimated_run_bytes(particles);
  if (available_bytes > 0.0 && need > available_bytes) {
    constexpr double gib = 1024.0 * 1024.0 * 1024.0;
    throw Error(fmt::format(
        "{} needs at least {:.3g} GiB of memory ({} particles at about {:.0f} bytes each), and "
        "this machine has {:.3g} GiB; use fewer particles or a machine with more memory (or "
        "MPI ranks on several nodes, docs/mpi.md)",
        what, need / gib, particles, need / static_cast<double>(particles), available_bytes / gib));
  }
}

Bed make_bed(const Config& config, const ProgressCallback& progress,
             const std::atomic<bool>* stop_requested) {
  const auto& pc = config.particles;
  check_memory_fits(pc.count, available_memory_bytes(),
                    fmt::format("particles.count = {}", pc.count));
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
  fp.stop_requested = stop_requested;
  const auto cb = [&](const FillProgress& f) {
    if (progress)
      progress({"fill", f.time_s, static_cast<double>(f.inserted), 0.0, f.ke_per_particle_J});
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
      throw SimulationError(fmt::format("particle {} left the drum: position ({:.6g}, {:.6g}, "
                                        "{:.6g}) m, distance from the axis {:.6g} m "
                                        "(drum radius {:.6g} m, length {:.6g} m). Reduce dt "
                                        "(run.dt_s) or check the stiffness and damping.",
                                        particles.id()[i], x[i].x, x[i].y, x[i].z, rho, R,
                                        drum.length_m));
    }
  }
}

void check_output_folder(const std::filesystem::path& dir, bool force,
                         std::span<const std::filesystem::path> inputs) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(fs::symlink_status(dir, ec)))
    return;
  if (!force) {
    throw Error(fmt::format("output folder '{}' already exists; choose another -o, pass --force to "
                            "replace it, or --resume to continue the run in it",
                            dir.string()));
  }
  check_run_folder_replaceable(dir, inputs);
  if (RunFolderLock::held_elsewhere(dir)) {
    throw Error(fmt::format("--force will not replace '{}': another granudrum process is running "
                            "in it; wait for it to end or stop it first",
                            dir.string()));
  }
}

// Makes the run folder, with its marker, and locks it. --force deletes an existing folder only
// when granudrum made it and it holds neither the current folder nor an input of the run.
RunFolderLock prepare_outdir(const std::filesystem::path& dir, bool force,
                             std::span<const std::filesystem::path> inputs) {
  namespace fs = std::filesystem;
  std::error_code ec;
  check_output_folder(dir, force, inputs);
  if (fs::exists(fs::symlink_status(dir, ec))) {
    fs::remove_all(dir, ec);
    if (ec) {
      throw OutputError(fmt::format("cannot replace output folder '{}': {}; delete it yourself or "
                                    "choose another -o",
                                    dir.string(), ec.message()),
                        dir, ec.value());
    }
  }
  fs::create_directories(dir / "snapshots", ec);
  if (ec) {
    throw OutputError(
        fmt::format("cannot create output folder '{}': {}", dir.string(), ec.message()), dir,
        ec.value());
  }
  write_run_marker(dir);
  return RunFolderLock(dir);
}

DrumGeometry run_drum_geometry(const Config& config, const Bed& bed) {
  DrumGeometry drum;
  drum.diameter_m = bed.drum_diameter_m;
  drum.length_m = bed.drum_length_m;
  drum.n_facets = bed.drum_n_facets;
  drum.stl_file = config.drum.stl_file;
  drum.stl_scale_to_m = config.drum.stl_scale_to_m;
  drum.omega_rad_s =
      config.drum.rotation_input == RotationInput::omega
          ? config.drum.omega_rad_s
          : omega_from_froude(config.drum.froude, drum.diameter_m, config.drum.gravity_m_s2);
  return drum;
}

void check_config_matches_bed(const Config& config, const Bed& bed, std::string_view name) {
  std::vector<std::string> differ;
  const auto same = [](double a, double b) { return std::abs(a - b) <= 1e-9 * std::abs(b); };
  const ParticlesConfig& pc = config.particles;
  if (pc.count != bed.particles.size()) {
    differ.push_back(
        fmt::format("particles.count = {} (the bed has {})", pc.count, bed.particles.size()));
  }
  if (!same(pc.density_kg_m3, bed.density_kg_m3)) {
    differ.push_back(fmt::format("particles.density_kg_m3 = {} (the bed's is {})", pc.density_kg_m3,
                                 bed.density_kg_m3));
  }
  if (config.drum.n_facets != static_cast<std::size_t>(std::max(bed.drum_n_facets, 0))) {
    differ.push_back(fmt::format("drum.n_facets = {} (the bed's is {})", config.drum.n_facets,
                                 bed.drum_n_facets));
  }
  if (config.drum.size_input == DrumSizeInput::diameter) {
    if (!same(config.drum.diameter_m, bed.drum_diameter_m)) {
      differ.push_back(fmt::format("drum.diameter_m = {} (the bed's is {})", config.drum.diameter_m,
                                   bed.drum_diameter_m));
    }
    const double length =
        config.drum.length_m > 0.0 ? config.drum.length_m : config.drum.diameter_m;
    if (!same(length, bed.drum_length_m)) {
      differ.push_back(
          fmt::format("drum.length_m = {} (the bed's is {})", length, bed.drum_length_m));
    }
  }
  const auto radii = bed.particles.radius();
  if (!radii.empty()) {
    const auto [lo, hi] = std::minmax_element(radii.begin(), radii.end());
    const double d_max = pc.alpha * pc.d_min_m;
    if (2.0 * *lo < pc.d_min_m * (1.0 - 1e-9) || 2.0 * *hi > d_max * (1.0 + 1e-9)) {
      differ.push_back(fmt::format("particles.d_min_m = {} and alpha = {} (diameters {} to {} m; "
                                   "the bed's are {} to {} m)",
                                   pc.d_min_m, pc.alpha, pc.d_min_m, d_max, 2.0 * *lo, 2.0 * *hi));
    }
  }
  if (differ.empty())
    return;
  std::string list;
  for (const auto& d : differ)
    list += (list.empty() ? "" : "; ") + d;
  throw Error(fmt::format(
      "the configuration does not describe the bed '{}', which fixes these values: {}. Give the "
      "bed's values (--set, or in the configuration), or fill a new bed with this configuration "
      "(granudrum fill, or granudrum run without --bed)",
      name, list));
}

// The configuration and bed of the run folder `dir`, for a resume.
void read_run_inputs(const std::filesystem::path& dir, std::optional<Config>& config,
                     std::optional<Bed>& bed) {
  namespace fs = std::filesystem;
  if (!fs::exists(dir / "config.toml") || !fs::exists(dir / "bed.txt")) {
    throw Error(
        fmt::format("cannot resume '{}': it holds no config.toml and bed.txt of a granudrum run",
                    dir.string()));
  }
  config = load_config(dir / "config.toml", {});
  bed = read_bed(dir / "bed.txt");
}

} // namespace granudrum
