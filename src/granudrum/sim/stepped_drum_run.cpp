// SteppedDrumRun: the drum run of run_drum / resume_drum on one process, paused at the steps its
// caller (the Python package, docs/python.md) asks for.
#include "granudrum/sim/drum_run.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/sim/drum_run_loop.hpp"

#include <fmt/format.h>
#include <optional>

namespace granudrum {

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

} // namespace granudrum
