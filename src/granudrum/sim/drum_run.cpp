// The dry drum run: set-up from the configuration, the sampling loop and the outputs.
#include "granudrum/sim/drum_run.hpp"

#include "granudrum/analysis/aggregation_kernel.hpp"
#include "granudrum/analysis/bed_measures.hpp"
#include "granudrum/analysis/granule_population.hpp"
#include "granudrum/analysis/granule_tracker.hpp"
#include "granudrum/core/binary_io.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/io/run_folder.hpp"
#include "granudrum/io/snapshot_csv.hpp"
#include "granudrum/io/vtk_writer.hpp"
#include "granudrum/liquid/spray.hpp"
#include "granudrum/liquid/wetting.hpp"
#include "granudrum/sim/drum_engine.hpp"
#include "granudrum/sim/run/checkpoint_writer.hpp"
#include "granudrum/sim/run/granule_analysis.hpp"
#include "granudrum/sim/run/liquid_addition.hpp"
#include "granudrum/sim/run/pictures.hpp"
#include "granudrum/sim/run/sampler.hpp"
#include "granudrum/sim/run/snapshot_writer.hpp"
#include "granudrum/sim/run/summary_writer.hpp"
#include "granudrum/sim/run/trigger.hpp"
#include "granudrum/sim/run/velocity_profile.hpp"
#include "granudrum/walls/drum_mesh.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fmt/format.h>
#include <fstream>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <sstream>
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

namespace {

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

class DrumRun {
public:
  DrumRun(const Config& config, const Bed& bed, const RunOptions& options, RunComm& comm)
      : config_(config), options_(options), comm_(comm), drum_(run_drum_geometry(config, bed)),
        params_(contained(simulation_parameters(config, bed.particles), drum_)), bed_(bed) {
    // Beyond 2^53 steps the step count is no longer exact in a double (and llround overflows).
    const double steps = config_.run.rotations * period_s_ / params_.dt;
    if (!(steps < max_run_steps)) {
      throw Error(fmt::format("run.rotations = {} takes {:.3g} steps of dt = {:.3g} s, more than "
                              "a run can count ({:.3g}); give fewer rotations",
                              config_.run.rotations, steps, params_.dt, max_run_steps));
    }
    check_bed_geometry(bed, options_.bed_name);
    if (comm_.ranks() == 1) {
      check_memory_fits(bed.particles.size(), available_memory_bytes(),
                        fmt::format("the bed of {} particles", bed.particles.size()));
    }
    engine_ = comm_.make_engine(bed.particles, params_, make_drum_wall(drum_));
    total_steps_ = static_cast<std::uint64_t>(std::llround(steps));
    samples_ = EveryNSteps(config_.run.sample_every_steps, total_steps_);
    sample_every_ = samples_.period();
    snapshots_.trigger = PeriodicTrigger(steps_for(config_.run.snapshot_every_rotations));
    checkpoints_.trigger = PeriodicTrigger(steps_for(config_.run.checkpoint_every_rotations));
    summary_.emplace(options_.outdir, config_, bed_, drum_, params_.dt, total_steps_,
                     comm_.ranks());
  }

  void start_fresh() {
    comm_.on_writer([&] {
      lock_ = prepare_outdir(options_.outdir, options_.force, options_.inputs);
      write_file_atomic(options_.outdir / "config.toml", to_toml(config_));
      write_file_atomic(options_.outdir / "bed.txt", format_bed(bed_)); // OutputError on failure
    });
    if (config_.granulation.enabled && config_.granulation.wet_after_rotations <= 0.0)
      wet_now();
    report_start();
    check_particles_inside(bed_.particles, drum_); // the engine's particles, on every process
    comm_.on_writer([&] {
      sampler_.open();
      granules_.open_files(false);
    });
    engine_->prepare();
    if (wetted_ && liquid_.active())
      liquid_.add(*engine_, params_.dt);
    sample(false);
    snapshot();
    // A checkpoint at step 0: a run whose output fails before its first periodic checkpoint
    // (a full disk) can still be resumed instead of started again.
    checkpoint();
  }

  // inspect_only: the state alone, for reading (SteppedDrumRun::inspect): no lock, and nothing in
  // the folder is touched.
  void start_resumed(bool inspect_only = false) {
    const std::filesystem::path path = options_.outdir / "checkpoint.bin";
    std::string payload;
    std::optional<SeriesText> series;
    comm_.on_writer([&] {
      if (!inspect_only)
        lock_ = RunFolderLock(options_.outdir);
      payload = read_checkpoint_file(path, nullptr);
      series = checkpoints_.check_folder(FolderIdentity::split_from(payload, describe(path)));
    });
    comm_.broadcast(payload);
    BinaryReader r(payload, describe(path));
    engine_->load_state(r);
    snapshots_.load_counters(r);
    checkpoints_.trigger.set_next(r.get<std::uint64_t>());
    wetted_ = r.get<std::uint8_t>() != 0;
    sampler_.load_means(r);
    snapshots_.load_times(r);
    // The granule analysis's restart text (granule_restart_text()).
    const std::string granule_text = r.get_string();
    sampler_.load_profile(r);
    liquid_.load(r);
    if (!r.at_end())
      r.fail("trailing data");
    granules_.restore(granule_text);
    last_checkpoint_step_ = engine_->step_count();
    last_checkpoint_rotations_ = rotations(drum_.omega_rad_s, engine_->time());
    if (inspect_only)
      return;
    comm_.on_writer([&] {
      snapshots_.restore_series();
      sampler_.resume(std::move(series), engine_->step_count());
      granules_.resume_files(engine_->step_count());
      wall_before_ = checkpoints_.read_wall_time();
    });
    log(fmt::format("resumed from step {} (N_r = {:.4f}){}", engine_->step_count(),
                    rotations(drum_.omega_rad_s, engine_->time()),
                    comm_.ranks() > 1 ? fmt::format(" on {} ranks", comm_.ranks()) : ""));
    report_start();
  }

  // Runs to the end, a stop request or --stop-at-rotations; or, for SteppedDrumRun, returns at
  // step `pause_at` (completed false, stopped() false) and goes on at the next call as if it had
  // not paused: the chunk boundaries, and with them every output, are those of one call.
  RunResult run(std::uint64_t pause_at = std::numeric_limits<std::uint64_t>::max()) {
    const auto wall_start = std::chrono::steady_clock::now();
    if (entered_)
      return run_on(pause_at, wall_start);
    entered_ = true;
    segment_start_ = wall_start;
    const double stop_at = options_.stop_at_rotations;
    if (stop_at > 0.0 && rotations(drum_.omega_rad_s, engine_->time()) >= stop_at) {
      throw Error(fmt::format("the run is already at N_r = {:.4f} rotations, not short of "
                              "--stop-at-rotations {}; give a later stop or none",
                              rotations(drum_.omega_rad_s, engine_->time()), stop_at));
    }
    return run_on(pause_at, wall_start);
  }

  bool stopped() const { return stopped_; }
  const DrumEngine& engine() const { return *engine_; }
  std::uint64_t total_steps() const { return total_steps_; }
  std::uint64_t sample_every() const { return sample_every_; }
  const DrumGeometry& drum() const { return drum_; }
  const Config& config() const { return config_; }
  const std::filesystem::path& output_folder() const { return options_.outdir; }

  // The granule label of each particle by storage index, as the snapshots write it (from the
  // granule analysis of the last sample).
  std::vector<std::int32_t> labels_of(const ParticleStore& particles) const {
    return granules_.labels_of(particles);
  }

private:
  RunResult run_on(std::uint64_t pause_at, std::chrono::steady_clock::time_point wall_start) {
    auto last_report = wall_start;
    RunResult result;
    while (engine_->step_count() < total_steps_) {
      // Every process stops at the same chunk: a signal may reach them at different moments;
      // the simulated time is the same on all of them.
      const bool signalled = comm_.any(options_.stop_requested && options_.stop_requested->load());
      if (signalled || at_stop_rotations()) {
        stop_here(signalled, result);
        break;
      }
      if (engine_->step_count() >= pause_at) {
        result.completed = false;
        result.steps = engine_->step_count();
        result.simulated_rotations = rotations(drum_.omega_rad_s, engine_->time());
        return result;
      }
      const std::uint64_t chunk =
          std::min({samples_.steps_to_next(engine_->step_count()),
                    total_steps_ - engine_->step_count(), pause_at - engine_->step_count()});
      if (run_chunk_checked(chunk) < chunk) { // a stop request within the chunk (one process)
        stop_here(true, result);
        break;
      }
      // A pause inside a sample interval: what follows happens at the interval's end only.
      chunk_ended_ = samples_(engine_->step_count());
      if (!chunk_ended_)
        continue;
      at_chunk_end();
      report_progress(last_report, wall_start);
    }
    if (result.completed)
      finish(result);
    else
      write_summary(true);
    result.steps = engine_->step_count();
    result.simulated_rotations = rotations(drum_.omega_rad_s, engine_->time());
    result.wall_seconds = wall_seconds();
    result.ns_per_particle_step = ns_per_particle_step();
    return result;
  }

  // The schedule at each chunk end (a sample step, or the last), in this fixed order, which is
  // the order of the bytes in the files: (1) the wetting, once, at
  // granulation.wet_after_rotations; (2) the liquid addition (spray, drops) and the sample: the
  // time series row, the granule analysis, the late means and the velocity profile; (3) the
  // snapshot, every run.snapshot_every_rotations; (4) the checkpoint, every
  // run.checkpoint_every_rotations short of the last step (the run's end writes its own).
  // Each is collective: every process calls it, the writer alone writes (comm_.on_writer).
  void at_chunk_end() {
    const std::uint64_t step = engine_->step_count();
    if (config_.granulation.enabled && !wetted_ &&
        rotations(drum_.omega_rad_s, engine_->time()) >= config_.granulation.wet_after_rotations)
      wet_now();
    if (wetted_ && liquid_.active())
      liquid_.add(*engine_, params_.dt);
    sample(true);
    if (snapshots_.trigger.due(step)) {
      snapshot();
      snapshots_.trigger.advance();
    }
    if (checkpoints_.trigger.due(step) && step < total_steps_) {
      checkpoints_.trigger.advance(); // before the checkpoint, which saves it
      checkpoint();
    }
  }

  // The run's end, collective: the last snapshot (unless the trigger just wrote it), the
  // velocity profile, the checkpoint, the summary, then on the writer the fit and pictures.
  void finish(RunResult& result) {
    end_segment();
    if (!snapshots_.trigger.enabled() || snapshots_.frame_times().empty() ||
        snapshots_.frame_times().back() != engine_->time())
      snapshot();
    comm_.on_writer([&] { sampler_.write_profile(); });
    checkpoint();
    write_summary(true);
    comm_.on_writer([&] {
      // Without the population followed there are no files to estimate its rates from.
      if (granules_.follows_granules()) {
        const KineticFit fit = fit_outdir(options_.outdir);
        (void)fit;
      }
      result.picture_written = make_pictures();
    });
  }

  // At a chunk's end: the simulated rotations reached --stop-at-rotations.
  bool at_stop_rotations() const {
    const double stop_at = options_.stop_at_rotations;
    return chunk_ended_ && stop_at > 0.0 &&
           rotations(drum_.omega_rad_s, engine_->time()) >= stop_at;
  }

  // Collective: a stop on request or at --stop-at-rotations, with a checkpoint.
  void stop_here(bool signalled, RunResult& result) {
    end_segment();
    checkpoint();
    log(fmt::format("stopped {} at step {} (N_r = {:.4f}); continue with: granudrum run "
                    "--resume {}",
                    signalled ? "on request" : "at --stop-at-rotations", engine_->step_count(),
                    rotations(drum_.omega_rad_s, engine_->time()), options_.outdir.string()));
    result.completed = false;
    stopped_ = true;
  }

  // run_chunk, and after a SimulationError the diagnostic and failed state (record_failure).
  std::uint64_t run_chunk_checked(std::uint64_t chunk) {
    try {
      return run_chunk(chunk);
    } catch (const SimulationError& e) {
      end_segment();
      record_failure(e);
      throw;
    }
  }

  void report_progress(std::chrono::steady_clock::time_point& last_report,
                       std::chrono::steady_clock::time_point wall_start) {
    const auto now = std::chrono::steady_clock::now();
    if (!options_.progress || (now - last_report <= std::chrono::milliseconds(250) &&
                               engine_->step_count() != total_steps_))
      return;
    last_report = now;
    const double wall = seconds_since(wall_start);
    const double done = rotations(drum_.omega_rad_s, engine_->time());
    const double start_rot = rotations(drum_.omega_rad_s, start_time_);
    const double rate = wall > 0.0 ? (done - start_rot) / wall * 3600.0 : 0.0;
    options_.progress({"run", done, config_.run.rotations, rate,
                       rate > 0.0 ? (config_.run.rotations - done) / rate * 3600.0 : 0.0});
  }

public:
  // An output could not be written (disk full, read-only or vanished file system): the run stops
  // at once and writes nothing more. Every file it wrote before is complete (atomic writes, whole
  // rows), and the checkpoint on disk is the last good state, so the message says how to go on.
  OutputError stopped_by_output(const OutputError& e) const {
    const std::string dir = options_.outdir.string();
    const int err = e.error_code();
    const std::string cause =
        err == ENOSPC || err == EDQUOT  ? fmt::format("free space on the disk of '{}'", dir)
        : err == EROFS                  ? fmt::format("make the file system of '{}' writable", dir)
        : err == EACCES || err == EPERM ? fmt::format("make '{}' writable", dir)
                                        : std::string("fix the cause above");
    std::string next;
    if (last_checkpoint_step_) {
      next = fmt::format("Nothing written before is lost: the last good checkpoint is '{}' "
                         "(step {}, N_r = {:.4f}) and timeseries.csv holds whole rows up to the "
                         "failure. To go on, {}, then continue with: granudrum run --resume {}",
                         (options_.outdir / "checkpoint.bin").string(), *last_checkpoint_step_,
                         last_checkpoint_rotations_, cause, dir);
    } else {
      next = fmt::format("No checkpoint was written yet, so there is nothing to resume: {}, then "
                         "start the run again (--force replaces the folder)",
                         cause);
    }
    return OutputError(
        fmt::format("{}\nthe run stopped at step {} because an output could not be written. {}",
                    e.what(), engine_->step_count(), next),
        e.path(), err);
  }

private:
  static SimulationParameters contained(SimulationParameters p, const DrumGeometry& drum) {
    p.container = SimulationParameters::Container{0.5 * drum.diameter_m, 0.0, drum.length_m};
    return p;
  }

  // One process runs a chunk in pieces of about a fifth of a second, so that a stop request is
  // honoured within a second even when a chunk takes minutes (a large bed); the pieces give
  // the same bits as one call. Returns the steps done: fewer than `chunk` when a stop was
  // requested. MPI ranks run the chunk whole and stop at its end: each call of the distributed
  // engine starts with a canonical restart, so pieces would change the results there.
  std::uint64_t run_chunk(std::uint64_t chunk) {
    if (comm_.ranks() > 1 || options_.stop_requested == nullptr) {
      engine_->run(chunk);
      return chunk;
    }
    std::uint64_t done = 0;
    while (done < chunk) {
      if (options_.stop_requested->load())
        return done;
      const std::uint64_t piece = std::min(chunk - done, piece_steps_);
      const auto start = std::chrono::steady_clock::now();
      engine_->run(piece);
      done += piece;
      const double took = seconds_since(start);
      if (piece == piece_steps_) {
        const double scale = took > 0.0 ? std::clamp(0.2 / took, 0.5, 2.0) : 2.0;
        piece_steps_ = std::max<std::uint64_t>(
            1, static_cast<std::uint64_t>(static_cast<double>(piece_steps_) * scale));
      }
    }
    return done;
  }

  // The run left its valid state: keep the last good checkpoint, add the failed state and the
  // diagnostic next to it, and let the error (which says what to change) reach the user. Every
  // process of a distributed run gets here together, but no collective call is made (the
  // writer writes what it has: the diagnostic is the failing rank's, printed by that rank).
  void record_failure(const SimulationError& e) {
    if (!comm_.writer())
      return;
    const std::optional<Diagnostic>& d = engine_->diagnostic();
    std::string text = d ? d->to_json_text() : fmt::format("{{\"detail\": \"{}\"}}\n", e.what());
    // The simulation error is the one to report: a write that fails here (a full disk) is only
    // noted, so that it does not hide why the run stopped.
    const auto noted = [&](auto&& write) {
      try {
        write();
      } catch (const OutputError& oe) {
        log(fmt::format("note: {}", oe.what()));
      }
    };
    noted([&] { write_file_atomic(options_.outdir / "diagnostic.json", text); });
    noted([&] {
      BinaryWriter w;
      if (engine_->save_failed_state(w))
        write_file_atomic(options_.outdir / "failed_state.bin", w.bytes());
    });
    noted([&] { write_summary(false); });
    log(fmt::format("the run stopped: diagnostic in {}; the last good checkpoint is {}",
                    (options_.outdir / "diagnostic.json").string(),
                    (options_.outdir / "checkpoint.bin").string()));
  }

  std::uint64_t steps_for(double rotations_count) const {
    return steps_for_rotations(rotations_count, period_s_, params_.dt);
  }
  static double seconds_since(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  }
  void log(const std::string& s) const {
    if (options_.log && comm_.writer())
      options_.log(s);
  }
  // The wall-clock seconds of this segment (since the start or resume) and of the whole run
  // (the segments before, up to the checkpoint resumed from, as saved next to it).
  double segment_seconds() const {
    return segment_seconds_ ? *segment_seconds_ : seconds_since(segment_start_);
  }
  void end_segment() { segment_seconds_ = seconds_since(segment_start_); }
  double wall_seconds() const { return wall_before_ + segment_seconds(); }
  static std::string describe(const std::filesystem::path& checkpoint) {
    return fmt::format("checkpoint '{}'", checkpoint.string());
  }

  double ns_per_particle_step() const {
    const double steps = static_cast<double>(engine_->step_count() - start_step_);
    return steps > 0
               ? segment_seconds() * 1e9 / (steps * static_cast<double>(engine_->particle_count()))
               : 0.0;
  }

  void report_start() {
    start_step_ = engine_->step_count();
    start_time_ = engine_->time();
    stability_ = engine_->stability();
    log(stability_.to_string());
    stability_.require_stable();
    log(fmt::format(
        "drum: d_c = {:.6g} m, L = {:.6g} m, {} facets, omega = {:.6g} rad/s (period {:.6g} s); "
        "{} particles; dt = {:.4g} s; {} steps for {} rotations{}",
        drum_.diameter_m, drum_.length_m, drum_.n_facets, drum_.omega_rad_s, period_s_,
        engine_->particle_count(), params_.dt, total_steps_, config_.run.rotations,
        comm_.ranks() > 1 ? fmt::format("; {} MPI ranks", comm_.ranks()) : ""));
    for (const std::string& line : liquid_.report(sample_every_, params_.dt))
      log(line);
  }

  // Collective. Before the first step every process wets its own copy of the whole bed (the
  // same set: wet_particles depends on ids, positions and the seed only); later the writer
  // wets the gathered particles. The tracker lives where the wetting ran (the writer at least).
  void wet_now() {
    std::optional<WettingResult> wetting;
    // Mode "population": no seed granule, the wet particles drawn at random among all.
    const std::size_t n_granule = granules_.seed_size();
    const std::size_t n_wet = granules_.wet_count(engine_->particle_count());
    engine_->modify_particles([&](ParticleStore& particles) {
      wetting = wet_particles(particles, n_granule, n_wet, config_.liquid.liquid_content,
                              config_.run.seed);
    });
    wetted_ = true;
    if (wetting)
      log(granules_.start(*wetting));
  }

  // Collective: the sums and the gathered particles and bridges, then the writer's analysis.
  void sample(bool check_inside) {
    const ParticleStore* all = engine_->gather_particles();
    const EngineSums sums{engine_->energies(), engine_->liquid_balance(), engine_->pair_contacts(),
                          engine_->wall_contacts()};
    // The population analysis's time: the bridges gathered for it, then the writer's part.
    const auto analysis_start = std::chrono::steady_clock::now();
    if (wetted_ && granules_.follows_granules())
      engine_->gather_bonds(granules_.bonds());
    if (granules_.population_mode())
      population_seconds_ += seconds_since(analysis_start);
    comm_.on_writer([&] { analyse_sample(*all, sums, check_inside); });
  }

  // The writer's part of a sample, in this order: the check that every particle is inside, the
  // seed granule, the time series row, the population, the late means and profile.
  void analyse_sample(const ParticleStore& p, const EngineSums& sums, bool check_inside) {
    if (check_inside)
      check_particles_inside(p, drum_);
    SampleRow row;
    row.speed_m_s = mean_speed(p.velocity());
    row.beta_rad = free_surface_angle(p.position(), p.radius());
    row.granule = granules_.sample_seed(p);
    row.step = engine_->step_count();
    row.time_s = engine_->time();
    row.n_r = rotations(drum_.omega_rad_s, row.time_s);
    row.liquid_added_m3 = liquid_.added_m3();
    sampler_.write_row(sums, row);
    if (granules_.has_population()) {
      const auto start = std::chrono::steady_clock::now();
      granules_.sample_population(p, row.time_s, row.step, row.n_r);
      population_seconds_ += seconds_since(start);
    }
    sampler_.add_late(p, row, 0.25 * drum_.diameter_m * 0.5);
  }

  // Collective.
  void snapshot() {
    const ParticleStore* all = engine_->gather_particles();
    comm_.on_writer(
        [&] { snapshots_.write(*all, labels_of(*all), engine_->drum_wall(), engine_->time()); });
    snapshots_.count(engine_->time());
  }

  // Collective.
  void checkpoint() {
    auto scope_start = std::chrono::steady_clock::now();
    BinaryWriter w;
    engine_->save_state(w);
    comm_.on_writer([&] {
      snapshots_.save_counters(w);
      w.put(checkpoints_.trigger.next());
      w.put<std::uint8_t>(wetted_ ? 1 : 0);
      sampler_.save_means(w);
      snapshots_.save_times(w);
      w.put_string(granules_.restart_text());
      sampler_.save_profile(w);
      liquid_.save(w);
      checkpoints_.write(w, engine_->step_count(), wall_seconds());
    });
    last_checkpoint_step_ = engine_->step_count();
    last_checkpoint_rotations_ = rotations(drum_.omega_rad_s, engine_->time());
    checkpoint_seconds_ += seconds_since(scope_start);
  }

  // Collective when refresh_stability (the stability report of the current state); else the
  // writer alone may call it (after a failure) with the report of the start.
  void write_summary(bool refresh_stability) {
    if (refresh_stability)
      stability_ = engine_->stability();
    const auto write = [&] {
      RunTimes times;
      times.wall_s = wall_seconds();
      times.ns_per_particle_step = ns_per_particle_step();
      times.checkpoint_s = checkpoint_seconds_;
      if (granules_.population_mode())
        times.population_s = population_seconds_;
      nlohmann::json parts = sampler_.summary();
      parts["snapshots"] = snapshots_.summary_frames(drum_.omega_rad_s);
      parts["liquid_added"] = liquid_.summary();
      summary_->write(*engine_, stability_, times, parts);
    };
    if (refresh_stability)
      comm_.on_writer(write);
    else if (comm_.writer())
      write();
  }

  bool make_pictures() {
    if (!config_.output.picture || options_.tools_dir.empty() ||
        !std::filesystem::exists(plot_script(options_.tools_dir)))
      return false;
    const bool ok = draw_pictures(options_.tools_dir, options_.outdir);
    if (!ok)
      log(fmt::format("note: the pictures were not made; see {}",
                      (options_.outdir / "plot.log").string()));
    return ok;
  }

  Config config_;
  RunOptions options_;
  RunComm& comm_;
  DrumGeometry drum_;
  SimulationParameters params_;
  std::unique_ptr<DrumEngine> engine_;
  Bed bed_;
  SnapshotWriter snapshots_{options_.outdir, config_.output};
  CheckpointWriter checkpoints_{options_.outdir, config_, bed_};
  std::optional<SummaryWriter> summary_; ///< made once the step count is known
  double period_s_ = 2.0 * pi / std::abs(drum_.omega_rad_s);
  LiquidAddition liquid_{config_, drum_, period_s_, bed_.particles.min_radius()};
  std::uint64_t total_steps_ = 0, sample_every_ = 1;
  EveryNSteps samples_{1, 0}; ///< the chunk ends: every run.sample_every_steps and the last step
  std::uint64_t start_step_ = 0;
  double start_time_ = 0.0;
  double checkpoint_seconds_ = 0.0;
  double population_seconds_ = 0.0; ///< this segment's, in the population analysis
  std::optional<std::uint64_t> last_checkpoint_step_; ///< of the checkpoint.bin on disk, if any
  double last_checkpoint_rotations_ = 0.0;
  StabilityReport stability_;
  bool wetted_ = false;
  std::optional<RunFolderLock> lock_; ///< held by the writer while it works in OUTDIR
  std::chrono::steady_clock::time_point segment_start_ = std::chrono::steady_clock::now();
  std::optional<double> segment_seconds_; ///< set when the segment ended
  std::uint64_t piece_steps_ = 16;        ///< steps between two looks at a stop request
  double wall_before_ = 0.0;
  bool entered_ = false;    ///< run() was called (SteppedDrumRun calls it again)
  bool chunk_ended_ = true; ///< the last step ends a chunk (or the run starts here)
  bool stopped_ = false;    ///< stopped on request or at --stop-at-rotations
  GranuleAnalysis granules_{config_, options_.outdir, options_.follow_population,
                            bed_.particles.size()};
  Sampler sampler_{options_.outdir, 0.5 * config_.run.rotations, 0.5 * drum_.diameter_m,
                   0.5 * config_.particles.d_min_m};
};

} // namespace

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

RunResult run_drum(const Config& config, const Bed& bed, const RunOptions& options) {
  check_config_matches_bed(config, bed, options.bed_name);
  RunComm one_process;
  DrumRun run(config, bed, options, options.comm ? *options.comm : one_process);
  try {
    run.start_fresh();
    return run.run();
  } catch (const OutputError& e) {
    throw run.stopped_by_output(e);
  }
}

namespace {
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
} // namespace

RunResult resume_drum(const RunOptions& options) {
  namespace fs = std::filesystem;
  RunComm one_process;
  RunComm& comm = options.comm ? *options.comm : one_process;
  const fs::path dir = options.outdir;
  // The writer reads the run's configuration and bed; the other processes parse the same text
  // (both formats round-trip exactly).
  std::optional<Config> config;
  std::optional<Bed> bed;
  std::string config_text, bed_text;
  comm.on_writer([&] {
    read_run_inputs(dir, config, bed);
    config_text = to_toml(*config);
    bed_text = format_bed(*bed);
  });
  comm.broadcast(config_text);
  comm.broadcast(bed_text);
  if (!config)
    config = parse_config(config_text, (dir / "config.toml").string());
  if (!bed)
    bed = parse_bed(bed_text, (dir / "bed.txt").string());
  RunOptions named = options;
  named.bed_name = (dir / "bed.txt").string();
  DrumRun run(*config, *bed, named, comm);
  try {
    run.start_resumed();
    return run.run();
  } catch (const OutputError& e) {
    throw run.stopped_by_output(e);
  }
}

struct SteppedDrumRun::Impl {
  RunComm comm; // one process
  std::optional<DrumRun> run;
  bool read_only = false;
  bool finished = false;
};

SteppedDrumRun::SteppedDrumRun(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SteppedDrumRun::SteppedDrumRun(SteppedDrumRun&&) noexcept = default;
SteppedDrumRun& SteppedDrumRun::operator=(SteppedDrumRun&&) noexcept = default;
SteppedDrumRun::~SteppedDrumRun() = default;

SteppedDrumRun SteppedDrumRun::start(const Config& config, const Bed& bed,
                                     const RunOptions& options) {
  check_config_matches_bed(config, bed, options.bed_name);
  auto impl = std::make_unique<Impl>();
  RunOptions one_process = options;
  one_process.comm = nullptr;
  impl->run.emplace(config, bed, one_process, impl->comm);
  try {
    impl->run->start_fresh();
  } catch (const OutputError& e) {
    throw impl->run->stopped_by_output(e);
  }
  return SteppedDrumRun(std::move(impl));
}

SteppedDrumRun SteppedDrumRun::resume(const RunOptions& options) {
  std::optional<Config> config;
  std::optional<Bed> bed;
  read_run_inputs(options.outdir, config, bed);
  RunOptions named = options;
  named.comm = nullptr;
  named.bed_name = (options.outdir / "bed.txt").string();
  auto impl = std::make_unique<Impl>();
  impl->run.emplace(*config, *bed, named, impl->comm);
  try {
    impl->run->start_resumed();
  } catch (const OutputError& e) {
    throw impl->run->stopped_by_output(e);
  }
  return SteppedDrumRun(std::move(impl));
}

SteppedDrumRun SteppedDrumRun::inspect(const std::filesystem::path& outdir) {
  std::optional<Config> config;
  std::optional<Bed> bed;
  read_run_inputs(outdir, config, bed);
  RunOptions options;
  options.outdir = outdir;
  options.bed_name = (outdir / "bed.txt").string();
  auto impl = std::make_unique<Impl>();
  impl->run.emplace(*config, *bed, options, impl->comm);
  impl->run->start_resumed(true);
  impl->read_only = true;
  return SteppedDrumRun(std::move(impl));
}

RunResult SteppedDrumRun::advance_to(std::uint64_t step) {
  const std::string dir = impl_->run->output_folder().string();
  if (impl_->read_only) {
    throw Error(fmt::format("the run in '{}' was opened for reading its checkpoint; resume it to "
                            "go on with it",
                            dir));
  }
  if (impl_->finished) {
    throw Error(fmt::format("the run in '{}' is {} at step {}; {}", dir,
                            impl_->run->stopped() ? "stopped" : "over", this->step(),
                            impl_->run->stopped() ? "resume it to go on"
                                                  : "start a new run to simulate more"));
  }
  try {
    RunResult r = impl_->run->run(step);
    impl_->finished = r.completed || impl_->run->stopped();
    return r;
  } catch (const OutputError& e) {
    impl_->finished = true;
    throw impl_->run->stopped_by_output(e);
  } catch (...) {
    impl_->finished = true; // a failed run resumes from its last checkpoint
    throw;
  }
}

bool SteppedDrumRun::finished() const {
  return impl_->finished;
}
bool SteppedDrumRun::stopped() const {
  return impl_->run->stopped();
}
bool SteppedDrumRun::read_only() const {
  return impl_->read_only;
}
std::uint64_t SteppedDrumRun::step() const {
  return impl_->run->engine().step_count();
}
std::uint64_t SteppedDrumRun::total_steps() const {
  return impl_->run->total_steps();
}
std::uint64_t SteppedDrumRun::sample_every() const {
  return impl_->run->sample_every();
}
double SteppedDrumRun::time_s() const {
  return impl_->run->engine().time();
}
double SteppedDrumRun::rotations() const {
  return granudrum::rotations(impl_->run->drum().omega_rad_s, time_s());
}
const Config& SteppedDrumRun::config() const {
  return impl_->run->config();
}
const DrumGeometry& SteppedDrumRun::drum() const {
  return impl_->run->drum();
}
const Simulation& SteppedDrumRun::simulation() const {
  return dynamic_cast<const LocalDrumEngine&>(impl_->run->engine()).simulation();
}
std::vector<std::int32_t> SteppedDrumRun::granule_labels() const {
  return impl_->run->labels_of(simulation().particles());
}

namespace {
// The population's fit: population.json from its files, and the seed model's message.
KineticFit fit_population_outdir(const std::filesystem::path& outdir, const Config& config,
                                 nlohmann::json& summary) {
  KineticFit fit;
  fit.message = "granulation.mode = \"population\": the kinetic model is that of the seed "
                "granule (mode \"seed\"); the population's rates are in population.json";
  const nlohmann::json population = population_estimate(
      outdir, population_classes(config.granulation.min_granule_size, config.particles.count));
  write_json_atomic(outdir / "population.json", population);
  summary["population"] = population;
  summary["fit"] = to_json(fit);
  write_json_atomic(outdir / "fit.json", to_json(fit));
  write_json_atomic(outdir / "summary.json", summary);
  return fit;
}

// The series from the wetting on, N_r counted from the wetting's sample and the counts as the
// tracker gave them: the fit starts after that sample (whose counts are the wetting's
// bookkeeping: a probe particle touching no other counts as eroded there and rejoins soon
// after) and fits only the changes of N_g+ and N_g-, so the offsets this leaves in both do not
// enter (fit_kinetic_model). The model holds while the granule exists: the series is cut where
// it disappears. Columns: N_r, N_g, N_g_plus, N_g_minus.
KineticData kinetic_data(const std::vector<std::vector<double>>& rows,
                         const std::array<std::size_t, 4>& c, const GranulationConfig& gc) {
  KineticData data;
  data.n_wet = static_cast<double>(gc.n_wet);
  const double wet_after = gc.wet_after_rotations;
  const std::vector<double>* first = nullptr;
  for (const auto& row : rows) {
    if (row[c[0]] < wet_after || (first == nullptr && row[c[1]] == 0.0 && row[c[2]] == 0.0 &&
                                  row[c[3]] == 0.0 && wet_after > 0.0)) {
      continue;
    }
    if (first == nullptr)
      first = &row;
    data.rotations.push_back(row[c[0]] - (*first)[c[0]]);
    data.granule_size.push_back(row[c[1]]);
    data.accreted.push_back(row[c[2]]);
    data.eroded.push_back(row[c[3]]);
    if (row[c[1]] <= static_cast<double>(gc.disappear_threshold))
      break;
  }
  return data;
}
} // namespace

KineticFit fit_outdir(const std::filesystem::path& outdir) {
  std::vector<std::string> header;
  const auto rows = read_csv_numeric(outdir / "timeseries.csv", &header);
  const auto column = [&](std::string_view name) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end())
      throw Error(
          fmt::format("'{}' has no column '{}'", (outdir / "timeseries.csv").string(), name));
    return static_cast<std::size_t>(it - header.begin());
  };
  const std::array<std::size_t, 4> columns = {column("N_r"), column("N_g"), column("N_g_plus"),
                                              column("N_g_minus")};
  const Config config = load_config(outdir / "config.toml", {});
  nlohmann::json summary = std::filesystem::exists(outdir / "summary.json")
                               ? read_json(outdir / "summary.json")
                               : nlohmann::json::object();
  if (config.granulation.enabled && config.granulation.mode == GranulationMode::population)
    return fit_population_outdir(outdir, config, summary);
  KineticFit fit;
  if (!config.granulation.enabled)
    fit.message = "granulation is disabled in this run: nothing to fit";
  else
    fit = fit_kinetic_model(kinetic_data(rows, columns, config.granulation));
  const double final_size = rows.empty() ? 0.0 : rows.back()[columns[1]];
  const bool survived = config.granulation.enabled &&
                        final_size > static_cast<double>(config.granulation.disappear_threshold);
  nlohmann::json j = to_json(fit);
  summary["fit"] = j;
  summary["k_plus"] = fit.k_plus;
  summary["k_minus"] = fit.k_minus;
  summary["k_plus_err"] = fit.k_plus_err;
  summary["k_minus_err"] = fit.k_minus_err;
  summary["N_g_final"] = final_size;
  summary["granule_survived"] = survived;
  j["N_g_final"] = final_size;
  j["granule_survived"] = survived;
  write_json_atomic(outdir / "fit.json", j);
  write_json_atomic(outdir / "summary.json", summary);
  return fit;
}

} // namespace granudrum
