// Unit tests of the kinetic model fit (docs/study.md §7) on synthetic data made with the model
// itself: exact recovery without noise, honest standard errors with noise, and degenerate inputs.
#include "granudrum/analysis/kinetic_fit.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/core/rng.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>
#include <vector>

namespace granudrum {
namespace {

constexpr double n_wet = 300.0;
constexpr double n_g0 = 100.0;

struct Rates {
  double k_plus, k_minus;
};

// Growing, k- = 0, dying (k- > k+, N_g stays positive), dying fast (N_g goes negative within
// the record), slow growth and fast growth.
const std::vector<Rates> rate_pairs{{5.0, 1.0}, {2.0, 0.0}, {3.0, 4.0},
                                    {1.0, 3.0}, {0.5, 0.1}, {40.0, 2.0}};

// The study's form, written out independently of the library's numerically stable one.
double spec_size(double r, double kp, double km) {
  return n_g0 + (n_wet * (1.0 - km / kp) - n_g0) * (1.0 - std::exp(-kp * r / n_wet));
}
double spec_accreted(double r, double kp, double km) {
  return (n_wet * (1.0 - km / kp) - n_g0) * (1.0 - std::exp(-kp * r / n_wet)) + km * r;
}

double normal(Rng& rng) {
  // Box-Muller; 1 - uniform() lies in (0, 1], so the log is finite.
  const double u1 = 1.0 - rng.uniform();
  const double u2 = rng.uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

struct Noise {
  double size = 0.0, accreted = 0.0, eroded = 0.0;
};

// 200 samples over 0..50 rotations, N_w = 300, N_g0 = 100, with optional Gaussian noise.
KineticData synthetic(Rates k, Noise sigma = {}, std::uint64_t seed = 1) {
  KineticData d;
  d.n_wet = n_wet;
  d.n_granule0 = n_g0;
  Rng rng(seed);
  constexpr int samples = 200;
  for (int i = 0; i < samples; ++i) {
    const double r = 50.0 * i / (samples - 1);
    d.rotations.push_back(r);
    d.granule_size.push_back(spec_size(r, k.k_plus, k.k_minus) + sigma.size * normal(rng));
    d.accreted.push_back(spec_accreted(r, k.k_plus, k.k_minus) + sigma.accreted * normal(rng));
    d.eroded.push_back(k.k_minus * r + sigma.eroded * normal(rng));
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
    EXPECT_EQ(f.points, 200U);
    expect_all_finite(f);
  }
}

// With noise every estimate should lie within 3 standard errors, and over 50 seeds about 95%
// within 2: that checks that the standard errors are honest, neither too small nor too large.
void check_coverage(const Noise& sigma) {
  constexpr int seeds = 50;
  for (const Rates k : rate_pairs) {
    SCOPED_TRACE("k+ = " + std::to_string(k.k_plus) + ", k- = " + std::to_string(k.k_minus));
    int plus_within = 0, minus_within = 0;
    for (int seed = 1; seed <= seeds; ++seed) {
      const KineticFit f = fit_kinetic_model(synthetic(k, sigma, static_cast<std::uint64_t>(seed)));
      ASSERT_TRUE(f.converged) << f.message;
      ASSERT_GT(f.k_plus_err, 0.0);
      ASSERT_GT(f.k_minus_err, 0.0);
      expect_all_finite(f);
      const double z_plus = std::abs(f.k_plus - k.k_plus) / f.k_plus_err;
      const double z_minus = std::abs(f.k_minus - k.k_minus) / f.k_minus_err;
      if (seed == 1) {
        EXPECT_LT(z_plus, 3.0);
        EXPECT_LT(z_minus, 3.0);
      }
      plus_within += z_plus < 2.0 ? 1 : 0;
      minus_within += z_minus < 2.0 ? 1 : 0;
    }
    EXPECT_GE(plus_within, 43) << "k+ within 2 sigma in " << plus_within << " of " << seeds;
    EXPECT_GE(minus_within, 43) << "k- within 2 sigma in " << minus_within << " of " << seeds;
  }
}

TEST(KineticFit, StandardErrorsAreHonestWithEqualNoise) {
  check_coverage({2.0, 2.0, 2.0});
}

TEST(KineticFit, StandardErrorsAreHonestWithUnequalNoise) {
  check_coverage({4.0, 1.5, 0.3});
}

TEST(KineticFit, NoisyFitIsGood) {
  const KineticFit f = fit_kinetic_model(synthetic({5.0, 1.0}, {2.0, 2.0, 2.0}, 7));
  EXPECT_TRUE(f.converged) << f.message;
  EXPECT_GT(f.r2_size, 0.99);
  EXPECT_GT(f.r2_accreted, 0.99);
  EXPECT_GT(f.r2_eroded, 0.98);
}

TEST(KineticFit, TooFewPointsIsNotConverged) {
  for (std::size_t n : {0U, 1U, 2U}) {
    KineticData d = synthetic({5.0, 1.0});
    d.rotations.resize(n);
    d.granule_size.resize(n);
    d.accreted.resize(n);
    d.eroded.resize(n);
    const KineticFit f = fit_kinetic_model(d);
    EXPECT_FALSE(f.converged);
    EXPECT_EQ(f.points, n);
    expect_all_finite(f);
  }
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

  // All zero, including N_g0.
  KineticData zero = synthetic({5.0, 1.0});
  zero.n_granule0 = 0.0;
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
    d.eroded[i] = 2.0 * d.rotations[i];
    d.granule_size[i] = n_g0 - d.eroded[i];
  }
  const KineticFit f = fit_kinetic_model(d);
  EXPECT_FALSE(f.converged) << f.message;
  EXPECT_FALSE(f.granule_survives);
  EXPECT_NEAR(f.k_minus, 2.0, 1e-6);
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
  const KineticFit clean = fit_kinetic_model(synthetic({1.0, 3.0}));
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

  d = synthetic({5.0, 1.0});
  d.n_granule0 = 400.0;
  EXPECT_THROW(fit_kinetic_model(d), Error);

  d = synthetic({5.0, 1.0});
  d.rotations[0] = -1.0;
  EXPECT_THROW(fit_kinetic_model(d), Error);
}

TEST(KineticFit, JsonHasEveryField) {
  const KineticFit f = fit_kinetic_model(synthetic({5.0, 1.0}));
  const nlohmann::json j = to_json(f);
  for (const char* key :
       {"k_plus", "k_minus", "k_plus_err", "k_minus_err", "r2_size", "r2_accreted", "r2_eroded",
        "asymptote", "granule_survives", "points", "converged", "message"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j.size(), 12U);
  EXPECT_DOUBLE_EQ(j["k_plus"].get<double>(), f.k_plus);
  EXPECT_EQ(j["points"].get<std::size_t>(), 200U);
  EXPECT_TRUE(j["converged"].get<bool>());
  EXPECT_EQ(j["message"].get<std::string>(), f.message);
}

} // namespace
} // namespace granudrum
