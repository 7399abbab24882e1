// When the drum run's analyzers and writers act: a periodic trigger in steps (as HOOMD-blue's
// hoomd.trigger.Periodic), its period given in steps or in rotations converted once.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace granudrum {

/// The largest step count a run can count exactly in a double (2^53).
inline constexpr double max_run_steps = 9007199254740992.0;

/// The steps of `rotations` drum rotations of period `period_s` at step `dt_s`, rounded to the
/// nearest step and at least one; 0 (never) for rotations <= 0.
inline std::uint64_t steps_for_rotations(double rotations, double period_s, double dt_s) {
  if (!(rotations > 0.0))
    return 0;
  const double steps = std::min(rotations * period_s / dt_s, max_run_steps);
  return std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::llround(steps)));
}

/// Fires at the first chunk end at or after each multiple of its period: the run's steps come
/// in chunks (run.sample_every_steps), so a period that is not a multiple of the chunk fires at
/// the chunk end after it. Its next step is part of a checkpoint (a resumed run fires where an
/// uninterrupted one would). A period of 0 never fires.
class PeriodicTrigger {
public:
  PeriodicTrigger() = default;
  explicit PeriodicTrigger(std::uint64_t period_steps)
      : period_(period_steps), next_(period_steps) {}

  bool enabled() const { return period_ > 0; }
  bool due(std::uint64_t step) const { return period_ > 0 && step >= next_; }
  /// After firing: the next multiple of the period.
  void advance() { next_ += period_; }
  std::uint64_t period() const { return period_; }
  std::uint64_t next() const { return next_; }
  void set_next(std::uint64_t step) { next_ = step; } ///< from a checkpoint

private:
  std::uint64_t period_ = 0;
  std::uint64_t next_ = 0;
};

/// Fires at every multiple of its period (at least 1) and at the run's last step: the samples.
class EveryNSteps {
public:
  EveryNSteps(std::uint64_t period_steps, std::uint64_t last_step)
      : period_(std::max<std::uint64_t>(1, period_steps)), last_(last_step) {}
  bool operator()(std::uint64_t step) const { return step % period_ == 0 || step == last_; }
  std::uint64_t period() const { return period_; }
  /// Steps from `step` to the next multiple of the period.
  std::uint64_t steps_to_next(std::uint64_t step) const { return period_ - step % period_; }

private:
  std::uint64_t period_ = 1;
  std::uint64_t last_ = 0;
};

} // namespace granudrum
