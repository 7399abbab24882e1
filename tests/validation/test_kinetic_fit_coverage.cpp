// Validation of the kinetic fit's standard errors (docs/study.md §7, docs/outputs.md fit.json):
// over 200 random records of the model's birth-death process per parameter set, with the
// tracker's first-sample jump, k+ and k- fall within their stated errors as often as a standard
// error promises, neither much less (errors too small, issue #17) nor much more (too large).
#include "granudrum/analysis/kinetic_fit.hpp"
#include "support/kinetic_draws.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace granudrum {
namespace {

using testing::draw_kinetic;
using testing::KineticCase;
using testing::KineticNoise;

struct Coverage {
  int draws = 0, converged = 0;
  int plus_1 = 0, plus_2 = 0;   // |k+ - true| < 1 and < 2 errors
  int minus_1 = 0, minus_2 = 0; // likewise for k-
  double r2_accreted = 0.0;     // mean R^2 of N_g+
};

Coverage coverage(const KineticCase& c, bool clusters) {
  Coverage cov;
  cov.draws = 200;
  for (int k = 0; k < cov.draws; ++k) {
    const auto seed = static_cast<std::uint64_t>(1000 * (clusters ? 2 : 1) + k);
    // Every record has the first-sample jump, of 1 to 12 detached seed particles.
    const KineticNoise noise{clusters, 1 + k % 12, 0};
    const KineticFit f = fit_kinetic_model(draw_kinetic(c, noise, seed));
    if (!f.converged) {
      continue;
    }
    ++cov.converged;
    const double z_plus = std::abs(f.k_plus - c.k_plus) / f.k_plus_err;
    // k- = 0 is on the bound: the fit gives 0 with the error of one event, which covers it.
    const double z_minus = std::abs(f.k_minus - c.k_minus) / f.k_minus_err;
    cov.plus_1 += z_plus < 1.0 ? 1 : 0;
    cov.plus_2 += z_plus < 2.0 ? 1 : 0;
    cov.minus_1 += z_minus < 1.0 ? 1 : 0;
    cov.minus_2 += z_minus < 2.0 ? 1 : 0;
    cov.r2_accreted += f.r2_accreted / cov.draws;
  }
  return cov;
}

struct CoverageCase {
  const char* name;
  KineticCase model;
  bool minus_two_sided; // enough erosion events (>= ~40) for the 1-sigma band of k-
  double r2_min;        // mean R^2 of N_g+ at least: a staircase of few steps scores lower
};

// Growth, death, saturation within the record, issue #17's baseline (about 20 accretions and one
// erosion in three rotations) and no erosion at all. Two-sided checks need enough events: a Wald
// error from a handful of events is itself too uncertain for a band.
const std::vector<CoverageCase> cases{
    {"growing", {5.0, 1.0, 300.0, 100.0, 50.0, 500}, true, 0.95},
    {"dying", {3.0, 4.0, 300.0, 100.0, 20.0, 400}, true, 0.85},
    {"saturating", {40.0, 4.0, 300.0, 100.0, 10.0, 1000}, true, 0.95},
    {"baseline", {11.0, 0.3, 300.0, 100.0, 3.0, 1500}, false, 0.7},
    {"no erosion", {20.0, 0.0, 1000.0, 50.0, 5.0, 500}, false, 0.9},
};

void check(bool clusters) {
  for (const CoverageCase& cc : cases) {
    SCOPED_TRACE(std::string(cc.name) + (clusters ? ", clusters of 1-3" : ", single events"));
    const Coverage cov = coverage(cc.model, clusters);
    EXPECT_EQ(cov.converged, cov.draws);
    // A standard error covers the truth in 95.4 % of draws at 2 sigma (191 of 200, scatter 3)
    // and in 68.3 % at 1 sigma (137, scatter 7).
    EXPECT_GE(cov.plus_2, 180) << "k+ within 2 sigma in " << cov.plus_2 << " of 200";
    EXPECT_GE(cov.minus_2, 180) << "k- within 2 sigma in " << cov.minus_2 << " of 200";
    EXPECT_GE(cov.plus_1, 110) << "k+ within 1 sigma in " << cov.plus_1 << " of 200";
    EXPECT_LE(cov.plus_1, 160) << "k+ within 1 sigma in " << cov.plus_1 << " of 200";
    if (cc.minus_two_sided) {
      EXPECT_GE(cov.minus_1, 110) << "k- within 1 sigma in " << cov.minus_1 << " of 200";
      EXPECT_LE(cov.minus_1, 160) << "k- within 1 sigma in " << cov.minus_1 << " of 200";
    }
    EXPECT_GT(cov.r2_accreted, cc.r2_min);
  }
}

TEST(KineticFitCoverage, SingleEvents) {
  check(false);
}

TEST(KineticFitCoverage, ClustersOfEvents) {
  check(true);
}

} // namespace
} // namespace granudrum
