// The drum run: DrumRun's loop over its schedule (drum_run_loop.hpp), run_drum and resume_drum.
#include "granudrum/sim/drum_run.hpp"

#include "granudrum/analysis/bed_measures.hpp"
#include "granudrum/core/binary_io.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/io/run_folder.hpp"
#include "granudrum/liquid/wetting.hpp"
#include "granudrum/sim/drum_run_loop.hpp"
#include "granudrum/sim/run/pictures.hpp"
#include "granudrum/walls/drum_mesh.hpp"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace granudrum {

DrumRun::DrumRun(const Config& config, const Bed& bed, const RunOptions& options, RunComm& comm)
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
  summary_.emplace(options_.outdir, config_, bed_, drum_, params_.dt, total_steps_, comm_.ranks());
}

void DrumRun::start_fresh() {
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

void DrumRun::start_resumed(bool inspect_only) {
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

RunResult DrumRun::run(std::uint64_t pause_at) {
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

std::vector<std::int32_t> DrumRun::labels_of(const ParticleStore& particles) const {
  return granules_.labels_of(particles);
}

RunResult DrumRun::run_on(std::uint64_t pause_at,
                          std::chrono::steady_clock::time_point wall_start) {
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

void DrumRun::at_chunk_end() {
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

void DrumRun::finish(RunResult& result) {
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

bool DrumRun::at_stop_rotations() const {
  const double stop_at = options_.stop_at_rotations;
  return chunk_ended_ && stop_at > 0.0 && rotations(drum_.omega_rad_s, engine_->time()) >= stop_at;
}

void DrumRun::stop_here(bool signalled, RunResult& result) {
  end_segment();
  checkpoint();
  log(fmt::format("stopped {} at step {} (N_r = {:.4f}); continue with: granudrum run "
                  "--resume {}",
                  signalled ? "on request" : "at --stop-at-rotations", engine_->step_count(),
                  rotations(drum_.omega_rad_s, engine_->time()), options_.outdir.string()));
  result.completed = false;
  stopped_ = true;
}

std::uint64_t DrumRun::run_chunk_checked(std::uint64_t chunk) {
  try {
    return run_chunk(chunk);
  } catch (const SimulationError& e) {
    end_segment();
    record_failure(e);
    throw;
  }
}

void DrumRun::report_progress(std::chrono::steady_clock::time_point& last_report,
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

OutputError DrumRun::stopped_by_output(const OutputError& e) const {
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

SimulationParameters DrumRun::contained(SimulationParameters p, const DrumGeometry& drum) {
  p.container = SimulationParameters::Container{0.5 * drum.diameter_m, 0.0, drum.length_m};
  return p;
}

std::uint64_t DrumRun::run_chunk(std::uint64_t chunk) {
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

void DrumRun::record_failure(const SimulationError& e) {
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

std::uint64_t DrumRun::steps_for(double rotations_count) const {
  return steps_for_rotations(rotations_count, period_s_, params_.dt);
}

double DrumRun::seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

void DrumRun::log(const std::string& s) const {
  if (options_.log && comm_.writer())
    options_.log(s);
}

double DrumRun::segment_seconds() const {
  return segment_seconds_ ? *segment_seconds_ : seconds_since(segment_start_);
}

std::string DrumRun::describe(const std::filesystem::path& checkpoint) {
  return fmt::format("checkpoint '{}'", checkpoint.string());
}

double DrumRun::ns_per_particle_step() const {
  const double steps = static_cast<double>(engine_->step_count() - start_step_);
  return steps > 0
             ? segment_seconds() * 1e9 / (steps * static_cast<double>(engine_->particle_count()))
             : 0.0;
}

void DrumRun::report_start() {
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

void DrumRun::wet_now() {
  std::optional<WettingResult> wetting;
  // Mode "population": no seed granule, the wet particles drawn at random among all.
  const std::size_t n_granule = granules_.seed_size();
  const std::size_t n_wet = granules_.wet_count(engine_->particle_count());
  engine_->modify_particles([&](ParticleStore& particles) {
    wetting =
        wet_particles(particles, n_granule, n_wet, config_.liquid.liquid_content, config_.run.seed);
  });
  wetted_ = true;
  if (wetting)
    log(granules_.start(*wetting));
}

void DrumRun::sample(bool check_inside) {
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

void DrumRun::analyse_sample(const ParticleStore& p, const EngineSums& sums, bool check_inside) {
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

void DrumRun::snapshot() {
  const ParticleStore* all = engine_->gather_particles();
  comm_.on_writer(
      [&] { snapshots_.write(*all, labels_of(*all), engine_->drum_wall(), engine_->time()); });
  snapshots_.count(engine_->time());
}

void DrumRun::checkpoint() {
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

void DrumRun::write_summary(bool refresh_stability) {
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

bool DrumRun::make_pictures() {
  if (!config_.output.picture || options_.tools_dir.empty() ||
      !std::filesystem::exists(plot_script(options_.tools_dir)))
    return false;
  const bool ok = draw_pictures(options_.tools_dir, options_.outdir);
  if (!ok)
    log(fmt::format("note: the pictures were not made; see {}",
                    (options_.outdir / "plot.log").string()));
  return ok;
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

} // namespace granudrum
