// Unit tests of SizeDistribution (docs/study.md §6): the number-mean diameter <d> = d_min 2
// alpha/(1+alpha) and the mean volume against their closed forms and against large samples
// (statistical tolerances derived from the law's own variance), the volume-uniform property over
// three equal-width classes, the number share of each class (CDF of d^-3), from_mean round trips,
// the three-class benchmark counts 4785/177/38, alpha = 1 and bad input.
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/core/rng.hpp"
#include "granudrum/particles/size_distribution.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

namespace granudrum {
namespace {

constexpr std::size_t n_draws = 200'000;

// Moments of the continuous law, number density f(d) = c d^-3 on [a, b], c = 2/(a^-2 - b^-2).
struct Moments {
  double a, b, c;
  explicit Moments(double d_min, double alpha)
      : a(d_min), b(d_min * alpha), c(2.0 / (1.0 / (d_min * d_min) - 1.0 / (b * b))) {}
  double mean_d() const { return c * (1.0 / a - 1.0 / b); }                    // c int d^-2
  double mean_d2() const { return c * std::log(b / a); }                       // c int d^-1
  double mean_d3() const { return c * (b - a); }                               // c int 1
  double mean_d6() const { return c * (b * b * b * b - a * a * a * a) / 4.0; } // c int d^3
  // Number share of [lo, hi]: c/2 (lo^-2 - hi^-2).
  double number_share(double lo, double hi) const {
    return 0.5 * c * (1.0 / (lo * lo) - 1.0 / (hi * hi));
  }
  // Volume share of [lo, hi]: (hi - lo)/(b - a).
  double volume_share(double lo, double hi) const { return (hi - lo) / (b - a); }
  // E[d^6 ; d in [lo, hi]] = c (hi^4 - lo^4)/4.
  double partial_d6(double lo, double hi) const {
    return c * (hi * hi * hi * hi - lo * lo * lo * lo) / 4.0;
  }
};

std::string error_of(auto&& make) {
  try {
    make();
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no Error thrown";
  return {};
}

TEST(SizeDistribution, MeanDiameterIsTheStudyFormula) {
  // <d> = d_min 2 alpha/(1 + alpha) = d_max 2/(1 + alpha), independent of any sampling.
  for (const double alpha : {1.0, 1.5, 2.0, 3.0, 5.0}) {
    const SizeDistribution dist(10e-6, alpha);
    EXPECT_NEAR(dist.mean_diameter(), 10e-6 * 2.0 * alpha / (1.0 + alpha), 1e-20) << alpha;
    EXPECT_NEAR(dist.mean_diameter(), dist.d_max() * 2.0 / (1.0 + alpha), 1e-20) << alpha;
    EXPECT_DOUBLE_EQ(dist.d_max(), 10e-6 * alpha);
    // The integral of d f(d) agrees with the formula (a check of the closed form itself).
    if (alpha > 1.0) {
      EXPECT_NEAR(Moments(10e-6, alpha).mean_d(), dist.mean_diameter(), 1e-18) << alpha;
    }
  }
  // alpha = 5 at d_min = 10 um: <d> = 100/6 um.
  EXPECT_NEAR(SizeDistribution(10e-6, 5.0).mean_diameter(), 100e-6 / 6.0, 1e-20);
}

TEST(SizeDistribution, SampleMeanMatchesTheFormula) {
  // Sample mean of 2e5 draws against <d>; tolerance 5 standard errors, sigma^2 = <d^2> - <d>^2
  // from the law's closed-form moments (sigma = 0.76 d_min at alpha = 5: 5 sigma/sqrt(N) = 0.5 %).
  for (const double alpha : {2.0, 5.0}) {
    const SizeDistribution dist(10e-6, alpha);
    const Moments m(10e-6, alpha);
    Rng rng(2024);
    const std::vector<double> d = dist.sample(n_draws, rng);
    ASSERT_EQ(d.size(), n_draws);
    double sum = 0.0, sum3 = 0.0;
    for (const double x : d) {
      sum += x;
      sum3 += x * x * x;
    }
    const double n = static_cast<double>(n_draws);
    const double sigma = std::sqrt(m.mean_d2() - m.mean_d() * m.mean_d());
    EXPECT_NEAR(sum / n, dist.mean_diameter(), 5.0 * sigma / std::sqrt(n)) << "alpha " << alpha;
    // Mean volume: pi/6 <d^3>, with sigma of d^3 from <d^6>.
    const double sigma3 = std::sqrt(m.mean_d6() - m.mean_d3() * m.mean_d3());
    EXPECT_NEAR(dist.mean_volume(), pi / 6.0 * m.mean_d3(), 1e-12 * dist.mean_volume());
    EXPECT_NEAR(sum3 / n, m.mean_d3(), 5.0 * sigma3 / std::sqrt(n)) << "alpha " << alpha;
  }
}

TEST(SizeDistribution, EveryDrawLiesInTheRange) {
  const SizeDistribution dist(10e-6, 5.0);
  Rng rng(3);
  const auto d = dist.sample(n_draws, rng);
  const auto [lo, hi] = std::minmax_element(d.begin(), d.end());
  EXPECT_GE(*lo, dist.d_min());
  EXPECT_LE(*hi, dist.d_max());
  // d^-3 puts many draws near d_min: the smallest of 2e5 is within 1e-4 of it (P(miss) ~ e^-40).
  EXPECT_LT(*lo, dist.d_min() * (1.0 + 1e-4));
}

TEST(SizeDistribution, EqualVolumeInThreeEqualWidthClasses) {
  // docs/study.md §6: three classes of equal width each hold one third of the particle volume. The
  // estimator V_k/V of 2e5 draws has the delta-method variance
  //   Var = (E[d^6 1_k](1 - 2 s) + s^2 E[d^6]) / (N E[d^3]^2),   s = 1/3,
  // and is tested to 5 of its standard deviations. The number share of each class follows the
  // CDF of d^-3 (binomial standard error, 5 sigma).
  const double alpha = 5.0, d_min = 10e-6;
  const SizeDistribution dist(d_min, alpha);
  const Moments m(d_min, alpha);
  Rng rng(77);
  const auto d = dist.sample(n_draws, rng);
  const double w = (dist.d_max() - dist.d_min()) / 3.0;
  std::array<double, 3> volume{};
  std::array<double, 3> count{};
  double total = 0.0;
  for (const double x : d) {
    const auto k = std::min<std::size_t>(2, static_cast<std::size_t>((x - d_min) / w));
    volume[k] += x * x * x;
    count[k] += 1.0;
    total += x * x * x;
  }
  const double n = static_cast<double>(n_draws);
  for (std::size_t k = 0; k < 3; ++k) {
    const double lo = d_min + static_cast<double>(k) * w, hi = lo + w;
    const double s = m.volume_share(lo, hi);
    EXPECT_NEAR(s, 1.0 / 3.0, 1e-12);
    const double var = (m.partial_d6(lo, hi) * (1.0 - 2.0 * s) + s * s * m.mean_d6()) /
                       (n * m.mean_d3() * m.mean_d3());
    EXPECT_NEAR(volume[k] / total, 1.0 / 3.0, 5.0 * std::sqrt(var)) << "class " << k;
    const double p = m.number_share(lo, hi);
    EXPECT_NEAR(count[k] / n, p, 5.0 * std::sqrt(p * (1.0 - p) / n)) << "class " << k;
  }
  // Hand values at alpha = 5: number shares 25/24 (1 - 9/49), 25/24 (9/49 - 9/121), 25/24 (9/121 -
  // 1/25).
  EXPECT_NEAR(m.number_share(d_min, d_min + w), 25.0 / 24.0 * (1.0 - 9.0 / 49.0), 1e-12);
  EXPECT_NEAR(m.number_share(d_min + 2 * w, d_min + 3 * w),
              25.0 / 24.0 * (9.0 / 121.0 - 1.0 / 25.0), 1e-12);
}

TEST(SizeDistribution, SamplingIsReproducibleFromTheSeed) {
  const SizeDistribution dist(10e-6, 5.0);
  Rng a(11), b(11), c(12);
  const auto da = dist.sample(1000, a), db = dist.sample(1000, b), dc = dist.sample(1000, c);
  EXPECT_EQ(da, db);
  EXPECT_NE(da, dc);
}

TEST(SizeDistribution, FromMeanRoundTrip) {
  for (const auto kind :
       {SizeDistributionKind::VolumeUniform, SizeDistributionKind::ThreeClasses}) {
    for (const double alpha : {1.0, 2.0, 3.5, 5.0}) {
      for (const double mean : {16.6e-6, 1.7e-3}) {
        const SizeDistribution dist = SizeDistribution::from_mean(mean, alpha, kind);
        EXPECT_EQ(dist.kind(), kind);
        EXPECT_DOUBLE_EQ(dist.alpha(), alpha);
        EXPECT_NEAR(dist.mean_diameter(), mean, 1e-14 * mean) << alpha;
        // Back again: the d_min of from_mean builds the same law.
        const SizeDistribution again(dist.d_min(), alpha, kind);
        EXPECT_NEAR(again.mean_diameter(), mean, 1e-14 * mean);
      }
    }
  }
  // Continuous law: d_min = <d> (1 + alpha)/(2 alpha), by hand: <d> = 100/6 um at alpha 5 -> 10 um.
  EXPECT_NEAR(SizeDistribution::from_mean(100e-6 / 6.0, 5.0).d_min(), 10e-6, 1e-18);
  EXPECT_NEAR(SizeDistribution::from_mean(1.7e-3, 5.0).d_min(), 1.7e-3 * 0.6, 1e-15);
}

TEST(SizeDistribution, ThreeClassesExactCounts) {
  // 5000 particles at 10/30/50 um with equal class volume: n_k ~ d_k^-3 = 3375 : 125 : 27 of
  // 3527 -> 4784.5 / 177.2 / 38.3, rounded by largest remainder to 4785 / 177 / 38.
  const SizeDistribution dist(10e-6, 5.0, SizeDistributionKind::ThreeClasses);
  Rng rng(5);
  const auto d = dist.sample(5000, rng);
  ASSERT_EQ(d.size(), 5000u);
  const double d10 = dist.d_min(), d30 = 0.5 * (dist.d_min() + dist.d_max()), d50 = dist.d_max();
  EXPECT_DOUBLE_EQ(d10, 10e-6);
  EXPECT_DOUBLE_EQ(d30, 30e-6);
  EXPECT_DOUBLE_EQ(d50, 50e-6);
  // Every diameter is one of the three class values.
  for (const double x : d)
    ASSERT_TRUE(x == d10 || x == d30 || x == d50) << x;
  const auto n10 = std::count(d.begin(), d.end(), d10);
  const auto n30 = std::count(d.begin(), d.end(), d30);
  const auto n50 = std::count(d.begin(), d.end(), d50);
  EXPECT_EQ(n10, 4785);
  EXPECT_EQ(n30, 177);
  EXPECT_EQ(n50, 38);
  // Equal class volume up to one particle of each class.
  const double v10 = 4785.0 * 1.0, v30 = 177.0 * 27.0, v50 = 38.0 * 125.0; // in units of (10 um)^3
  EXPECT_NEAR(v30 / v10, 1.0, 27.0 / v10 + 1.0 / v10);
  EXPECT_NEAR(v50 / v10, 1.0, 125.0 / v10 + 1.0 / v10);
  // Random order, not sorted by class: the 38 large ones are not all at one end.
  std::vector<std::size_t> large;
  for (std::size_t i = 0; i < d.size(); ++i)
    if (d[i] == d50)
      large.push_back(i);
  ASSERT_EQ(large.size(), 38u);
  EXPECT_FALSE(large.front() == 0 && large.back() == 37);
  EXPECT_FALSE(large.front() == 5000 - 38 && large.back() == 4999);
  // Means of the discrete law: number mean (3375*10 + 125*30 + 27*50)/3527 um, mean volume
  // pi/6 * 3 / sum d_k^-3.
  EXPECT_NEAR(dist.mean_diameter(), 38850.0 / 3527.0 * 1e-6, 1e-18);
  const double inv = 1.0 / 1e-15 + 1.0 / 27e-15 + 1.0 / 125e-15; // sum of d_k^-3 (m^-3)
  EXPECT_NEAR(dist.mean_volume(), pi / 6.0 * 3.0 / inv, 1e-12 * dist.mean_volume());
}

TEST(SizeDistribution, ThreeClassesCountsAlwaysAddUp) {
  const SizeDistribution dist(10e-6, 5.0, SizeDistributionKind::ThreeClasses);
  for (const std::size_t count : {std::size_t{0}, std::size_t{1}, std::size_t{2}, std::size_t{3},
                                  std::size_t{37}, std::size_t{3527}, std::size_t{10001}}) {
    Rng rng(1);
    const auto d = dist.sample(count, rng);
    EXPECT_EQ(d.size(), count);
    // 3527 particles: exactly 3375 / 125 / 27.
    if (count == 3527) {
      EXPECT_EQ(std::count(d.begin(), d.end(), dist.d_min()), 3375);
      EXPECT_EQ(std::count(d.begin(), d.end(), 0.5 * (dist.d_min() + dist.d_max())), 125);
      EXPECT_EQ(std::count(d.begin(), d.end(), dist.d_max()), 27);
    }
  }
}

TEST(SizeDistribution, AlphaOneIsMonodisperse) {
  for (const auto kind :
       {SizeDistributionKind::VolumeUniform, SizeDistributionKind::ThreeClasses}) {
    const SizeDistribution dist(20e-6, 1.0, kind);
    Rng rng(9);
    const auto d = dist.sample(1000, rng);
    ASSERT_EQ(d.size(), 1000u);
    for (const double x : d)
      ASSERT_EQ(x, 20e-6);
    EXPECT_EQ(dist.d_max(), 20e-6);
    EXPECT_NEAR(dist.mean_diameter(), 20e-6, 1e-20);
    EXPECT_NEAR(dist.mean_volume(), pi / 6.0 * 8e-15, 1e-12 * pi / 6.0 * 8e-15);
  }
  // alpha just above 1: the continuous law tends to the monodisperse one.
  const SizeDistribution near_one(20e-6, 1.0 + 1e-9);
  EXPECT_NEAR(near_one.mean_volume(), pi / 6.0 * 8e-15, 1e-6 * pi / 6.0 * 8e-15);
}

TEST(SizeDistribution, BadInputIsAnError) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (const double d_min : {0.0, -1e-6, nan, inf}) {
    EXPECT_NE(error_of([&] { (void)SizeDistribution(d_min, 2.0); }).find("d_min"),
              std::string::npos)
        << d_min;
  }
  for (const double alpha : {0.999, 0.0, -2.0, nan, inf}) {
    EXPECT_NE(error_of([&] { (void)SizeDistribution(10e-6, alpha); }).find("alpha"),
              std::string::npos)
        << alpha;
    EXPECT_NE(error_of([&] {
                (void)SizeDistribution(10e-6, alpha, SizeDistributionKind::ThreeClasses);
              }).find("alpha"),
              std::string::npos)
        << alpha;
  }
  for (const double alpha : {0.5, nan}) {
    EXPECT_NE(error_of([&] { (void)SizeDistribution::from_mean(16e-6, alpha); }).find("alpha"),
              std::string::npos);
    EXPECT_NE(error_of([&] {
                (void)SizeDistribution::from_mean(16e-6, alpha, SizeDistributionKind::ThreeClasses);
              }).find("alpha"),
              std::string::npos);
  }
  for (const double mean : {0.0, -16e-6, nan}) {
    for (const auto kind :
         {SizeDistributionKind::VolumeUniform, SizeDistributionKind::ThreeClasses}) {
      EXPECT_NE(error_of([&] { (void)SizeDistribution::from_mean(mean, 5.0, kind); }).find("d_min"),
                std::string::npos)
          << mean;
    }
  }
}

} // namespace
} // namespace granudrum
