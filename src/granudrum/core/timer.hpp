// PhaseTimers: named wall-clock accumulators, one per phase of the step loop.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <string_view>

namespace granudrum {

enum class Phase : std::size_t { Neighbor, PairForces, WallForces, Dissipative, Integrate, Liquid, Analysis, Output, Count };

inline constexpr std::array<std::string_view, static_cast<std::size_t>(Phase::Count)> phase_names = {
    "neighbor", "pair_forces", "wall_forces", "dissipative", "integrate", "liquid", "analysis", "output"};

class PhaseTimers {
public:
  class Scope {
  public:
    Scope(PhaseTimers& t, Phase p) : timers_(t), phase_(p), start_(std::chrono::steady_clock::now()) {}
    ~Scope() {
      timers_.seconds_[static_cast<std::size_t>(phase_)] +=
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    }
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;

  private:
    PhaseTimers& timers_;
    Phase phase_;
    std::chrono::steady_clock::time_point start_;
  };

  Scope scope(Phase p) { return Scope(*this, p); }
  double seconds(Phase p) const { return seconds_[static_cast<std::size_t>(p)]; }
  double total() const {
    double s = 0;
    for (double v : seconds_) s += v;
    return s;
  }
  void reset() { seconds_.fill(0.0); }

private:
  std::array<double, static_cast<std::size_t>(Phase::Count)> seconds_{};
};

} // namespace granudrum
