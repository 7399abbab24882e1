// Random records of the kinetic model (docs/study.md §7) for the fit's tests: the birth-death
// process whose mean is the model, drawn exactly (Gillespie), with the first-sample bookkeeping.
#pragma once

#include "granudrum/analysis/kinetic_fit.hpp"
#include "granudrum/core/rng.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace granudrum::testing {

/// One parameter set of the model and of the sampling.
struct KineticCase {
  double k_plus = 0.0, k_minus = 0.0; ///< per rotation
  double n_wet = 300.0, n_granule0 = 100.0;
  double rotations = 10.0; ///< length of the record
  int samples = 500;       ///< intervals; samples + 1 samples from N_r = 0
};

/// How the events come and what the first sample holds.
struct KineticNoise {
  /// false: particles join and leave one at a time (Poisson events); true: in clusters of 1, 2
  /// or 3 at half the event rate (the same mean, twice the variance of a Poisson count), as free
  /// wet pairs and triples do.
  bool clusters = false;
  /// The tracker's bookkeeping at the wetting: this many seed particles touch no other, count as
  /// eroded at the first sample (N_g there is N_g0 - detached) and rejoin by the next, so that
  /// N_g+ and N_g- carry the same extra count from then on and N_g is unchanged.
  int detached = 0;
  /// Instead, N_g+ and N_g- both start at this count at N_r = 0 (N_g unchanged throughout).
  int offset = 0;
};

/// The birth-death process of the model: from N_g0 at N_r = 0 particles join at the rate
/// k+ (1 - N_g / N_w) and leave at the rate k- (while the granule has members), drawn exactly
/// event by event. Its mean is the model's curves, N_g(N_r) and N_g+-(N_r).
inline KineticData draw_kinetic(const KineticCase& c, const KineticNoise& noise,
                                std::uint64_t seed) {
  Rng rng(seed);
  KineticData d;
  d.n_wet = c.n_wet;
  double g = c.n_granule0, plus = 0.0, minus = 0.0, t = 0.0;
  const double size_mean = noise.clusters ? 2.0 : 1.0;
  for (int i = 0; i <= c.samples; ++i) {
    const double r = c.rotations * i / c.samples;
    while (true) {
      const double join = c.k_plus * std::max(0.0, c.n_wet - g) / c.n_wet / size_mean;
      const double leave = g > 0.0 ? c.k_minus / size_mean : 0.0;
      const double total = join + leave;
      if (total <= 0.0) {
        t = r;
        break;
      }
      // 1 - uniform() is in (0, 1], so the log is finite.
      const double wait = -std::log(1.0 - rng.uniform()) / total;
      if (t + wait > r) {
        // Memoryless: the next event is drawn afresh from the sample time on.
        t = r;
        break;
      }
      t += wait;
      const double size = noise.clusters ? static_cast<double>(1 + rng.below(3)) : 1.0;
      if (rng.uniform() * total < join) {
        const double n = std::min(size, c.n_wet - g);
        g += n;
        plus += n;
      } else {
        const double n = std::min(size, g);
        g -= n;
        minus += n;
      }
    }
    const double extra = i == 0 ? 0.0 : noise.detached;
    const double out = i == 0 ? noise.detached : 0.0;
    d.rotations.push_back(r);
    d.granule_size.push_back(g - out);
    d.accreted.push_back(plus + extra + noise.offset);
    d.eroded.push_back(minus + noise.detached + noise.offset);
  }
  return d;
}

} // namespace granudrum::testing
