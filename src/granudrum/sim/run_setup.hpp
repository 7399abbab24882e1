// The set-up of a drum run, what it is built from: the engine's parameters and the drum of a
// configuration, the filled bed, and the checks of a run's inputs and output folder.
#pragma once

#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/run_folder.hpp"
#include "granudrum/sim/drum_setup.hpp"

#include <atomic>
#include <cstddef>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace granudrum {

/// Engine parameters of a configuration (contact laws, dt, gravity, skin). dt = "auto" is
/// resolved from the lightest particle of `particles`.
SimulationParameters simulation_parameters(const Config& config, const ParticleStore& particles);

/// The drum geometry of a configuration; the diameter comes from the config or, when the drum
/// is sized from the fill level, from the particle volume.
DrumGeometry drum_geometry(const Config& config, double solid_volume_m3);

struct Progress {
  std::string stage; ///< "fill" or "run"
  double done = 0.0; ///< rotations done (run) or simulated time (fill)
  double total = 0.0;
  double rate_per_hour = 0.0; ///< simulated rotations per wall-clock hour (run)
  double eta_s = 0.0;
};
using ProgressCallback = std::function<void(const Progress&)>;

/// Samples the size distribution, sizes the drum, fills it and returns the settled bed. Refuses
/// (Error) a particle count whose memory the machine does not have, before allocating it; throws
/// FillStopped when *stop_requested is set during the fill.
Bed make_bed(const Config& config, const ProgressCallback& progress = {},
             const std::atomic<bool>* stop_requested = nullptr);

/// The memory a run of `particles` particles needs at least (bytes): a lower estimate, so
/// that a refusal is never wrong.
double estimated_run_bytes(std::size_t particles);
/// The memory this process may use: the machine's physical memory, or the control group's
/// limit when it is lower (bytes; 0 when unknown).
double available_memory_bytes();
/// Throws Error before the allocation when `particles` particles cannot fit into
/// `available_bytes` (0: unknown, no check), with the estimate, the memory and what to do.
/// `what` names the count ("particles.count = 1e9").
void check_memory_fits(std::size_t particles, double available_bytes, const std::string& what);
/// Checks that a run may write into `dir`: it does not exist, or `force` is given and it is a run
/// folder that --force may replace (io/run_folder.hpp) with no process working in it. Throws
/// Error saying what is wrong and what to do. run_drum checks it too; the program calls it
/// before a fill, so that a bad -o is refused before minutes of filling.
void check_output_folder(const std::filesystem::path& dir, bool force,
                         std::span<const std::filesystem::path> inputs);

/// Throws Error listing every configuration value that the bed fixes but the configuration
/// gives otherwise (particles.count, density_kg_m3, d_min_m/alpha, drum.diameter_m and length_m
/// when given, n_facets): a run with --bed simulates the bed's values, so a configuration that
/// says otherwise would be recorded in config.toml and summary.json but not used.
void check_config_matches_bed(const Config& config, const Bed& bed, std::string_view name);
/// Checks that every particle is inside the drum (with a tolerance of a radius); throws
/// SimulationError naming the first particle outside, its id and position.
void check_particles_inside(const ParticleStore& particles, const DrumGeometry& drum);

/// The drum of a run with a bed: the bed's size and facets, the configuration's rotation and
/// mesh file.
DrumGeometry run_drum_geometry(const Config& config, const Bed& bed);

/// Makes the run folder `dir`, with its marker, and locks it (the writer's lock of a run);
/// --force replaces an existing one only as check_output_folder allows.
RunFolderLock prepare_outdir(const std::filesystem::path& dir, bool force,
                             std::span<const std::filesystem::path> inputs);

/// The configuration and bed of the run folder `dir` (its config.toml and bed.txt), for a
/// resume; throws Error when it holds neither.
void read_run_inputs(const std::filesystem::path& dir, std::optional<Config>& config,
                     std::optional<Bed>& bed);

} // namespace granudrum
