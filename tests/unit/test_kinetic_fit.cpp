// Unit tests of the kinetic model fit (docs/study.md §7) on records made with the model itself:
// exact recovery without noise, the first-sample bookkeeping, errors of the size the events give,
// issue #17's symptom, degenerate inputs and the drum run's fit of a run folder. The coverage of
// the errors over many draws is in tests/validation/test_kinetic_fit_coverage.cpp.
#include "granudrum/analysis/kinetic_fit.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "support/kinetic_draws.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <string>
#include <unistd.h>
#include <utility>
#include <vector>

namespace granudrum {
namespace {

constexpr double n_wet = 300.0;
constexpr double n_g0 = 100.0;

struct Rates {
  double k_plus, k_minus;
};

// Growing, k- = 0, dying (k- > k+, N_g stays positive), dying fast (N_g near 0 at the end of the
// record), slow growth and fast growth. The model's curves themselves, so the fit must recover
// them exactly.
const std::vector<Rates> rate_pairs{{5.0, 1.0}, {2.0, 0.0}, {3.0, 4.0},
                                    {1.0, 2.5}, {0.5, 0.1}, {40.0, 2.0}};

// The study's form, written out independently of the library's numerically stable one.
double spec_size(double r, double kp, double km) {
  return n_g0 + (n_wet * (1.0 - km / kp) - n_g0) * (1.0 - std::exp(-kp * r / n_wet));
}
double spec_accreted(double r, double kp, double km) {
  return (n_wet * (1.0 - km / kp) - n_g0) * (1.0 - std::exp(-kp * r / n_wet)) + km * r;
}

// The model's curves at 200 samples over 0..50 rotations, N_w = 300, N_g0 = 100.
KineticData synthetic(Rates k) {
  KineticData d;
  d.n_wet = n_wet;
  constexpr int samples = 200;
  for (int i = 0; i < samples; ++i) {
    const double r = 50.0 * i / (samples - 1);
    d.rotations.push_back(r);
    d.granule_size.push_back(spec_size(r, k.k_plus, k.k_minus));
    d.accreted.push_back(spec_accreted(r, k.k_plus, k.k_minus));
    d.eroded.push_back(k.k_minus * r);
  }
  return d;
}

void expect_all_finite(const KineticFit& f) {
  for (double v : {f.k_plus, f.k_minus, f.k_plus_err, f.k_minus_err, f.r2_size, f.r2_accreted,
                   f.r2_eroded, f.asymptote}) {
    EXPECT_TRUE(std::isfinite(v)) << f.message;
  }
  EXPECT_FALSE(f.message.empty());
}

TEST(KineticModel, MatchesTheSpecFormAndBalances) {
  for (const Rates k : rate_pairs) {
    for (double r : {0.0, 0.3, 7.0, 50.0, 500.0}) {
      const double size = kinetic_granule_size(r, k.k_plus, k.k_minus, n_wet, n_g0);
      const double plus = kinetic_accreted(r, k.k_plus, k.k_minus, n_wet, n_g0);
      const double minus = kinetic_eroded(r, k.k_minus);
      EXPECT_NEAR(size, spec_size(r, k.k_plus, k.k_minus), 1e-10);
      EXPECT_NEAR(plus, spec_accreted(r, k.k_plus, k.k_minus), 1e-10);
      EXPECT_DOUBLE_EQ(minus, k.k_minus * r);
      EXPECT_NEAR(size, n_g0 + plus - minus, 1e-10);
    }
  }
  // As k+ -> 0 the granule only erodes: N_g+ -> 0, N_g -> N_g0 - k- N_r, with no 1/k+ blow-up.
  EXPECT_DOUBLE_EQ(kinetic_accreted(50.0, 0.0, 2.0, n_wet, n_g0), 0.0);
  EXPECT_DOUBLE_EQ(kinetic_granule_size(50.0, 0.0, 2.0, n_wet, n_g0), 0.0);
  EXPECT_NEAR(kinetic_granule_size(50.0, 1e-12, 2.0, n_wet, n_g0), 0.0, 1e-9);
  // For N_r -> infinity the granule tends to the asymptote N_w (1 - k-/k+).
  EXPECT_NEAR(kinetic_granule_size(1e5, 5.0, 1.0, n_wet, n_g0), 240.0, 1e-9);
}

TEST(KineticFit, RecoversExactParametersWithoutNoise) {
  for (const Rates k : rate_pairs) {
    SCOPED_TRACE("k+ = " + std::to_string(k.k_plus) + ", k- = " + std::to_string(k.k_minus));
    const KineticFit f = fit_kinetic_model(synthetic(k));
    EXPECT_TRUE(f.converged) << f.message;
    EXPECT_NEAR(f.k_plus, k.k_plus, 1e-6 * k.k_plus);
    EXPECT_NEAR(f.k_minus, k.k_minus, 1e-6 * std::max(k.k_minus, k.k_plus));
    EXPECT_GT(f.r2_size, 1.0 - 1e-10);
    EXPECT_GT(f.r2_accreted, 1.0 - 1e-10);
    EXPECT_GT(f.r2_eroded, 1.0 - 1e-10);
    EXPECT_NEAR(f.asymptote, n_wet * (1.0 - k.k_minus / k.k_plus), 1e-6 * n_wet);
    EXPECT_EQ(f.granule_survives, k.k_plus > k.k_minus);
    // The sample at N_r = 0 is the wetting's: the fit starts at the next one.
    EXPECT_EQ(f.points, 199U);
    EXPECT_DOUBLE_EQ(f.start_rotations, 50.0 / 199.0);
    EXPECT_DOUBLE_EQ(f.start_size, spec_size(50.0 / 199.0, k.k_plus, k.k_minus));
    // No scatter, no error, except k-'s error when nothing left: one event over the record.
    EXPECT_LT(f.k_plus_err, 1e-6 * k.k_plus);
    if (k.k_minus > 0.0) {
      EXPECT_LT(f.k_minus_err, 1e-6 * k.k_plus);
    } else {
      EXPECT_DOUBLE_EQ(f.k_minus_err, 1.0 / (50.0 - f.start_rotations));
    }
    expect_all_finite(f);
  }
}

using testing::draw_kinetic;
using testing::KineticCase;
using testing::KineticNoise;

// The study's baseline as issue #17 saw it: N_w = 300, N_g0 = 100, three rotations at 500
// samples per rotation, about 7 particles joining per rotation and almost none leaving.
const KineticCase baseline{11.0, 0.05, 300.0, 100.0, 3.0, 1500};

std::string describe(const KineticFit& f) {
  return "k+ = " + std::to_string(f.k_plus) + " +- " + std::to_string(f.k_plus_err) +
         ", k- = " + std::to_string(f.k_minus) + " +- " + std::to_string(f.k_minus_err) +
         ", R^2 = " + std::to_string(f.r2_size) + " / " + std::to_string(f.r2_accreted) + " / " +
         std::to_string(f.r2_eroded) + ": " + f.message;
}

// The tracker's first sample: seed particles that touch no other count as eroded there and rejoin
// by the next sample, so N_g+ and N_g- carry the same extra count. The fit must not see it: it
// gives the same numbers as on the same record without the jump, or with both counts offset
// from N_r = 0, and reports the start it took.
TEST(KineticFit, FirstSampleJumpDropsOut) {
  for (const KineticCase& c : {baseline, KineticCase{5.0, 1.0, 300.0, 100.0, 50.0, 500}}) {
    for (std::uint64_t seed = 1; seed <= 5; ++seed) {
      const KineticFit clean = fit_kinetic_model(draw_kinetic(c, {}, seed));
      ASSERT_TRUE(clean.converged) << describe(clean);
      for (const KineticNoise& jump : {KineticNoise{false, 12, 0}, KineticNoise{false, 0, 7}}) {
        const KineticData d = draw_kinetic(c, jump, seed);
        const KineticFit f = fit_kinetic_model(d);
        SCOPED_TRACE(describe(f));
        // Bit for bit: the record after the start is the same but for the offsets.
        EXPECT_EQ(f.k_plus, clean.k_plus);
        EXPECT_EQ(f.k_minus, clean.k_minus);
        EXPECT_EQ(f.k_plus_err, clean.k_plus_err);
        EXPECT_EQ(f.k_minus_err, clean.k_minus_err);
        EXPECT_EQ(f.r2_size, clean.r2_size);
        EXPECT_EQ(f.r2_accreted, clean.r2_accreted);
        EXPECT_EQ(f.r2_eroded, clean.r2_eroded);
        EXPECT_EQ(f.converged, clean.converged);
        EXPECT_EQ(f.start_size, clean.start_size);
        EXPECT_EQ(f.start_accreted, clean.start_accreted + jump.detached + jump.offset);
        EXPECT_EQ(f.start_eroded, clean.start_eroded + jump.detached + jump.offset);
        EXPECT_EQ(d.eroded[0], jump.detached + jump.offset);
      }
    }
  }
}

// The errors are those the events give: for a granule far from its asymptote k+ is about
// N_g+ / sum (1 - N_g / N_w) dN_r with the Poisson error sqrt(N_g+) / sum (...), and k- is
// N_g- / N_r with sqrt(N_g-) / N_r, neither shrinking with the number of samples.
TEST(KineticFit, ErrorsHaveThePoissonSize) {
  const KineticCase c{8.0, 2.0, 300.0, 100.0, 20.0, 2000};
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    const KineticData d = draw_kinetic(c, {}, seed);
    const KineticFit f = fit_kinetic_model(d);
    SCOPED_TRACE(describe(f));
    ASSERT_TRUE(f.converged);
    double exposure = 0.0;
    for (std::size_t i = 2; i < d.rotations.size(); ++i) {
      exposure += (1.0 - d.granule_size[i - 1] / n_wet) * (d.rotations[i] - d.rotations[i - 1]);
    }
    const double joined = d.accreted.back() - f.start_accreted;
    const double left = d.eroded.back() - f.start_eroded;
    const double span = d.rotations.back() - f.start_rotations;
    EXPECT_GT(f.k_plus_err, 0.7 * std::sqrt(joined) / exposure);
    EXPECT_LT(f.k_plus_err, 1.4 * std::sqrt(joined) / exposure);
    EXPECT_GT(f.k_minus_err, 0.7 * std::sqrt(left) / span);
    EXPECT_LT(f.k_minus_err, 1.4 * std::sqrt(left) / span);
  }
}

// Issue #17: the baseline (three rotations, 12 seed particles detached at the wetting) gave
// k+ = 18.8 +- 0.14 with R^2 = -0.04 because the fit started at the wetting's sample (the
// rejoining 12 looked like instant accretion) and its errors treated cumulative counts as
// independent samples. The same record now gives k+ near the truth with the error its ~20
// events allow, and a fit that is worse than a constant (a burst of 12 just after the start,
// which the model cannot follow) reports a large error and says so, not 0.7 %.
TEST(KineticFit, ReportedSymptomIsGone) {
  int within = 0;
  double r2_mean = 0.0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const KineticFit f = fit_kinetic_model(draw_kinetic(baseline, {false, 12, 0}, seed));
    SCOPED_TRACE(describe(f));
    ASSERT_TRUE(f.converged);
    EXPECT_GT(f.k_plus_err, 0.1 * f.k_plus);
    within += std::abs(f.k_plus - baseline.k_plus) < 2.0 * f.k_plus_err ? 1 : 0;
    r2_mean += f.r2_accreted / 20.0;
  }
  EXPECT_GE(within, 18);
  // R^2 of a staircase of ~20 steps against a smooth curve: high on the whole, not always.
  EXPECT_GT(r2_mean, 0.7);

  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    KineticData d = draw_kinetic(baseline, {}, seed);
    // 12 free wet particles join within the interval after the start, then the record goes on.
    for (std::size_t i = 2; i < d.rotations.size(); ++i) {
      d.accreted[i] += 12.0;
    }
    for (std::size_t i = 0; i < 2; ++i) {
      d.granule_size[i] -= 12.0;
    }
    const KineticFit f = fit_kinetic_model(d);
    SCOPED_TRACE(describe(f));
    if (f.r2_accreted < 0.0) {
      EXPECT_NE(f.message.find("worse than"), std::string::npos);
    }
    if (f.r2_size < 0.0 || f.r2_accreted < 0.0) {
      EXPECT_GT(f.k_plus_err, 0.2 * f.k_plus);
    }
    // The burst is an honest part of the record: the truth stays within about two errors.
    EXPECT_LT(std::abs(f.k_plus - baseline.k_plus), 2.5 * f.k_plus_err);
  }
}

TEST(KineticFit, GoodFitHasHighRSquared) {
  // Many events over a record that bends towards the asymptote.
  const KineticCase c{40.0, 4.0, 300.0, 100.0, 10.0, 1000};
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const KineticFit f = fit_kinetic_model(draw_kinetic(c, {false, 5, 0}, seed));
    SCOPED_TRACE(describe(f));
    EXPECT_TRUE(f.converged);
    EXPECT_GT(f.r2_size, 0.95);
    EXPECT_GT(f.r2_accreted, 0.98);
    EXPECT_GT(f.r2_eroded, 0.9);
    EXPECT_EQ(f.message, "converged");
  }
}

TEST(KineticFit, NoErosionGivesTheErrorOfOneEvent) {
  const KineticFit f = fit_kinetic_model(draw_kinetic({20.0, 0.0, 1000.0, 50.0, 5.0, 500}, {}, 3));
  EXPECT_TRUE(f.converged) << f.message;
  EXPECT_EQ(f.k_minus, 0.0);
  EXPECT_DOUBLE_EQ(f.k_minus_err, 1.0 / (5.0 - f.start_rotations));
  EXPECT_NE(f.message.find("k- at its bound 0"), std::string::npos) << f.message;
  EXPECT_GT(f.k_plus_err, 0.0);
}

TEST(KineticFit, TooFewPointsIsNotConverged) {
  for (std::size_t n : {0U, 1U, 2U, 3U, 4U}) {
    KineticData d = synthetic({5.0, 1.0});
    d.rotations.resize(n);
    d.granule_size.resize(n);
    d.accreted.resize(n);
    d.eroded.resize(n);
    const KineticFit f = fit_kinetic_model(d);
    EXPECT_FALSE(f.converged) << n;
    EXPECT_EQ(f.points, n > 0 ? n - 1 : 0U);
    expect_all_finite(f);
  }
  // Four samples after N_r = 0 are enough.
  KineticData d = synthetic({5.0, 1.0});
  for (auto* v : {&d.rotations, &d.granule_size, &d.accreted, &d.eroded}) {
    v->resize(5);
  }
  EXPECT_TRUE(fit_kinetic_model(d).converged);
}

TEST(KineticFit, ConstantDataIsNotConverged) {
  KineticData d = synthetic({5.0, 1.0});
  // Nothing happens: the granule keeps its size, nothing joins or leaves (k+ -> 0).
  for (std::size_t i = 0; i < d.rotations.size(); ++i) {
    d.granule_size[i] = n_g0;
    d.accreted[i] = 0.0;
    d.eroded[i] = 0.0;
  }
  const KineticFit f = fit_kinetic_model(d);
  EXPECT_FALSE(f.converged);
  expect_all_finite(f);

  // Every sample at the start: no time axis to fit along.
  KineticData at_start = synthetic({5.0, 1.0});
  for (double& r : at_start.rotations) {
    r = 0.0;
  }
  const KineticFit g = fit_kinetic_model(at_start);
  EXPECT_FALSE(g.converged);
  expect_all_finite(g);

  // Every sample after the start repeats its N_r.
  for (double& r : at_start.rotations) {
    r = 1.0;
  }
  const KineticFit g1 = fit_kinetic_model(at_start);
  EXPECT_FALSE(g1.converged);
  expect_all_finite(g1);

  // All zero.
  KineticData zero = synthetic({5.0, 1.0});
  for (std::size_t i = 0; i < zero.rotations.size(); ++i) {
    zero.granule_size[i] = zero.accreted[i] = zero.eroded[i] = 0.0;
  }
  const KineticFit h = fit_kinetic_model(zero);
  EXPECT_FALSE(h.converged);
  expect_all_finite(h);
}

TEST(KineticFit, NoAccretionIsNotConverged) {
  // Pure erosion (the k+ -> 0 limit of the model): the fit runs k+ to its lower bound.
  KineticData d = synthetic({5.0, 1.0});
  for (std::size_t i = 0; i < d.rotations.size(); ++i) {
    d.accreted[i] = 0.0;
    d.eroded[i] = 1.5 * d.rotations[i];
    d.granule_size[i] = n_g0 - d.eroded[i];
  }
  const KineticFit f = fit_kinetic_model(d);
  EXPECT_FALSE(f.converged) << f.message;
  EXPECT_FALSE(f.granule_survives);
  EXPECT_NEAR(f.k_minus, 1.5, 1e-6);
  expect_all_finite(f);
}

TEST(KineticFit, HugeAccretionRateIsNotConverged) {
  for (double k_minus : {0.0, 1.0}) {
    const KineticFit f = fit_kinetic_model(synthetic({1e6, k_minus}));
    EXPECT_FALSE(f.converged) << f.message;
    expect_all_finite(f);
  }
}

TEST(KineticFit, DeadGranuleIsFittedAndReported) {
  // The granule dies (k- > k+) and the measured size stops at 0 once it has gone: no NaN, and a
  // clean record of a dying granule is a converged fit with granule_survives = false.
  const KineticFit clean = fit_kinetic_model(synthetic({1.0, 2.5}));
  EXPECT_TRUE(clean.converged) << clean.message;
  EXPECT_FALSE(clean.granule_survives);
  EXPECT_LT(clean.asymptote, 0.0);

  KineticData d = synthetic({1.0, 6.0});
  for (std::size_t i = 0; i < d.rotations.size(); ++i) {
    if (d.granule_size[i] < 0.0) {
      d.granule_size[i] = 0.0;
      d.accreted[i] = d.accreted[i - 1];
      d.eroded[i] = d.eroded[i - 1];
    }
  }
  const KineticFit f = fit_kinetic_model(d);
  EXPECT_FALSE(f.granule_survives);
  expect_all_finite(f);

  // A birth-death record of a dying granule.
  const KineticFit g = fit_kinetic_model(draw_kinetic({3.0, 4.0, 300.0, 100.0, 20.0, 400}, {}, 2));
  EXPECT_TRUE(g.converged) << g.message;
  EXPECT_FALSE(g.granule_survives);
  EXPECT_NE(g.message.find("the granule dies"), std::string::npos) << g.message;
}

TEST(KineticFit, BadInputThrows) {
  KineticData d = synthetic({5.0, 1.0});
  d.eroded.pop_back();
  EXPECT_THROW(fit_kinetic_model(d), Error);

  d = synthetic({5.0, 1.0});
  d.rotations.push_back(51.0);
  EXPECT_THROW(fit_kinetic_model(d), Error);

  d = synthetic({5.0, 1.0});
  d.accreted[10] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(fit_kinetic_model(d), Error);

  d = synthetic({5.0, 1.0});
  d.rotations[3] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(fit_kinetic_model(d), Error);

  d = synthetic({5.0, 1.0});
  d.n_wet = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(fit_kinetic_model(d), Error);

  d = synthetic({5.0, 1.0});
  d.n_wet = 0.0;
  EXPECT_THROW(fit_kinetic_model(d), Error);

  // N_w smaller than the granule.
  d = synthetic({5.0, 1.0});
  d.n_wet = 150.0;
  EXPECT_THROW(fit_kinetic_model(d), Error);

  d = synthetic({5.0, 1.0});
  d.granule_size[7] = -1.0;
  EXPECT_THROW(fit_kinetic_model(d), Error);

  d = synthetic({5.0, 1.0});
  d.rotations[0] = -1.0;
  EXPECT_THROW(fit_kinetic_model(d), Error);

  // Out of time order.
  d = synthetic({5.0, 1.0});
  std::swap(d.rotations[5], d.rotations[6]);
  EXPECT_THROW(fit_kinetic_model(d), Error);

  // A sample repeated (as a run resumed at a sample might write it): no interval, no harm.
  d = synthetic({5.0, 1.0});
  for (auto* v : {&d.rotations, &d.granule_size, &d.accreted, &d.eroded}) {
    v->insert(v->begin() + 6, (*v)[5]);
  }
  const KineticFit repeated = fit_kinetic_model(d);
  EXPECT_TRUE(repeated.converged) << repeated.message;
  EXPECT_NEAR(repeated.k_plus, 5.0, 1e-6);
  EXPECT_NEAR(repeated.k_minus, 1.0, 1e-6);

  // Several samples at N_r = 0 (the wetting) are allowed: the fit starts after them.
  d = synthetic({5.0, 1.0});
  d.rotations.insert(d.rotations.begin(), 0.0);
  d.granule_size.insert(d.granule_size.begin(), n_g0);
  d.accreted.insert(d.accreted.begin(), 0.0);
  d.eroded.insert(d.eroded.begin(), 0.0);
  EXPECT_TRUE(fit_kinetic_model(d).converged);
}

TEST(KineticFit, JsonHasEveryField) {
  const KineticFit f = fit_kinetic_model(synthetic({5.0, 1.0}));
  const nlohmann::json j = to_json(f);
  for (const char* key :
       {"k_plus", "k_minus", "k_plus_err", "k_minus_err", "r2_size", "r2_accreted", "r2_eroded",
        "asymptote", "granule_survives", "points", "start_rotations", "start_size",
        "start_accreted", "start_eroded", "converged", "message"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j.size(), 16U);
  EXPECT_DOUBLE_EQ(j["k_plus"].get<double>(), f.k_plus);
  EXPECT_EQ(j["points"].get<std::size_t>(), 199U);
  EXPECT_DOUBLE_EQ(j["start_size"].get<double>(), f.start_size);
  EXPECT_TRUE(j["converged"].get<bool>());
  EXPECT_EQ(j["message"].get<std::string>(), f.message);
}

// The drum run's fit of a run folder (fit_outdir, also `granudrum fit`): N_r from the wetting's
// sample, the counts as the tracker wrote them, the wetting's sample skipped, the series cut where
// the granule disappears. A hand-made folder: the default configuration (N_w = 300, N_g0 = 100)
// and a timeseries.csv of a birth-death record with 12 detached seed particles and a drum that
// turned 0.5 rotations before the wetting.
TEST(KineticFit, RunFolderFitStartsAfterTheWetting) {
  namespace fs = std::filesystem;
  const fs::path dir =
      fs::temp_directory_path() / ("granudrum-test-kinetic-fit-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  Config config = default_config();
  config.granulation.wet_after_rotations = 0.5;
  {
    std::ofstream out(dir / "config.toml");
    out << to_toml(config);
  }
  const KineticData d = draw_kinetic(baseline, {false, 12, 0}, 4);
  {
    std::ofstream out(dir / "timeseries.csv");
    out << std::setprecision(17) << "step,N_r,N_g,N_g_plus,N_g_minus\n";
    // Before the wetting: no granule yet.
    for (int i = 0; i < 5; ++i) {
      out << i << ',' << 0.1 * i << ",0,0,0\n";
    }
    for (std::size_t i = 0; i < d.rotations.size(); ++i) {
      out << 5 + i << ',' << 0.5 + d.rotations[i] << ',' << d.granule_size[i] << ','
          << d.accreted[i] << ',' << d.eroded[i] << '\n';
    }
  }
  const KineticFit from_folder = fit_outdir(dir);
  // N_r is written as 0.5 + N_r and read back less 0.5: the fit agrees to rounding, not bits.
  const KineticFit direct = fit_kinetic_model(d);
  EXPECT_TRUE(from_folder.converged) << from_folder.message;
  EXPECT_NEAR(from_folder.k_plus, direct.k_plus, 1e-6 * direct.k_plus);
  EXPECT_NEAR(from_folder.k_plus_err, direct.k_plus_err, 1e-6 * direct.k_plus_err);
  EXPECT_NEAR(from_folder.k_minus, direct.k_minus, 1e-6 * direct.k_plus);
  EXPECT_EQ(from_folder.points, d.rotations.size() - 1);
  EXPECT_EQ(from_folder.start_eroded, 12.0);
  const nlohmann::json j = read_json(dir / "fit.json");
  EXPECT_DOUBLE_EQ(j["k_plus"].get<double>(), from_folder.k_plus);
  EXPECT_DOUBLE_EQ(j["start_eroded"].get<double>(), 12.0);
  fs::remove_all(dir);
}

} // namespace
} // namespace granudrum
