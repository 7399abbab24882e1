// PhaseTimers: named wall-clock accumulators, one per phase of the step loop.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <string_view>

namespace granudrum {

enum class Phase : std::size_t {
  Neighbor,
  PairForces,
  WallForces,
  Dissipative,
  Integrate,
  Liquid,
  Analysis,
  Output,
  Count
};

inline constexpr std::array<std::string_view, static_cast<std::size_t>(Phase::Count)> phase_names =
    {"neighbor",  "pair_forces", "wall_forces", "dissipative",
     "integrate", "liquid",      "analysis",    "output"};

class PhaseTimers {
public:
  class Scope {
  public:
    /// `active` = false makes a no-op scope (threads other than the one that keeps time).
    Scope(PhaseTimers& t, Phase p, bool active = true)
        : timers_(t), phase_(p), active_(active),
          start_(active ? std::chrono::steady_clock::now()
                        : std::chrono::steady_clock::time_point{}) {}
    ~Scope() {
      if (!active_)
        return;
      timers_.seconds_[static_cast<std::size_t>(phase_)] +=
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    }
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;

  private:
    PhaseTimers& timers_;
    Phase phase_;
    bool active_;
    std::chrono::steady_clock::time_point start_;
  };

  Scope scope(Phase p, bool active = true) { return Scope(*this, p, active); }
  double seconds(Phase p) const { return seconds_[static_cast<std::size_t>(p)]; }
  double total() const {
    double s = 0;
    for (double v : seconds_)
      s += v;
    return s;
  }
  void reset() { seconds_.fill(0.0); }

private:
  std::array<double, static_cast<std::size_t>(Phase::Count)> seconds_{};
};

} // namespace granudrum
