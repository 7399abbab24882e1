// Unit tests of the size classes, the size distribution and its volume percentiles, the kernel
// shapes, and the kernel estimator's exposure, event classes and bad input, on hand-worked cases.
#include "granudrum/analysis/aggregation_kernel.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <vector>

namespace granudrum {
namespace {

TEST(SizeClasses, EdgesAreGeometricAndTheLastClassIsOpen) {
  const SizeClasses c(1.0, 2.0, 4); // [1,2) [2,4) [4,8) [8,inf)
  EXPECT_FALSE(c.class_of(0.999).has_value());
  EXPECT_EQ(c.class_of(1.0), 0u);
  EXPECT_EQ(c.class_of(1.999), 0u);
  EXPECT_EQ(c.class_of(2.0), 1u);
  EXPECT_EQ(c.class_of(7.999), 2u);
  EXPECT_EQ(c.class_of(8.0), 3u);
  EXPECT_EQ(c.class_of(1e9), 3u);
  EXPECT_DOUBLE_EQ(c.edge(3), 8.0);
  // Exact edges of a ratio whose logarithm is inexact.
  const SizeClasses t(1e-15, 3.0, 10);
  for (std::size_t k = 0; k < 10; ++k)
    EXPECT_EQ(t.class_of(t.edge(k)), k);
  EXPECT_THROW(SizeClasses(0.0, 2.0, 4), Error);
  EXPECT_THROW(SizeClasses(1.0, 1.0, 4), Error);
  EXPECT_THROW(SizeClasses(1.0, 2.0, 0), Error);
}

Granule granule(std::size_t count, double volume) {
  Granule g;
  g.count = count;
  g.volume_m3 = volume;
  return g;
}

TEST(SizeDistribution, CountsPerClassAndVolumePercentiles) {
  // Volumes 1, 2, 3, 4 (total 10): cumulative 1, 3, 6, 10 -> d10 from V = 1 (0.1 reached),
  // d50 from V = 3 (0.6 >= 0.5), d90 from V = 4.
  const std::vector<Granule> gs = {granule(2, 1.0), granule(3, 2.0), granule(5, 3.0),
                                   granule(9, 4.0)};
  const auto d = size_distribution(gs, SizeClasses(3.0, 2.0, 3), SizeMeasure::Count);
  EXPECT_EQ(d.granules, 4u);
  EXPECT_EQ(d.below, 1u);                                   // count 2 < 3
  EXPECT_EQ(d.number, (std::vector<std::size_t>{2, 1, 0})); // [3,6) [6,12) [12,inf)
  EXPECT_EQ(d.volume_m3, (std::vector<double>{5.0, 4.0, 0.0}));
  EXPECT_DOUBLE_EQ(d.volume_total_m3, 10.0);
  EXPECT_DOUBLE_EQ(d.d10_m, std::cbrt(6.0 * 1.0 / pi));
  EXPECT_DOUBLE_EQ(d.d50_m, std::cbrt(6.0 * 3.0 / pi));
  EXPECT_DOUBLE_EQ(d.d90_m, std::cbrt(6.0 * 4.0 / pi));
  const auto by_volume = size_distribution(gs, SizeClasses(1.0, 2.0, 3), SizeMeasure::Volume);
  EXPECT_EQ(by_volume.number, (std::vector<std::size_t>{1, 2, 1}));
  const auto none = size_distribution({}, SizeClasses(1.0, 2.0, 3), SizeMeasure::Volume);
  EXPECT_EQ(none.d50_m, 0.0);
}

TEST(KernelShapes, HandValues) {
  EXPECT_EQ(kernel_shape(KernelShape::Constant, 3.0, 5.0), 1.0);
  EXPECT_EQ(kernel_shape(KernelShape::Sum, 3.0, 5.0), 8.0);
  EXPECT_DOUBLE_EQ(kernel_shape(KernelShape::Equipartition, 1.0, 1.0), 4.0 * std::sqrt(2.0));
  // u = 1, v = 8: (1 + 2)^2 sqrt(1 + 1/8) = 9 sqrt(9/8).
  EXPECT_DOUBLE_EQ(kernel_shape(KernelShape::Equipartition, 1.0, 8.0), 9.0 * std::sqrt(9.0 / 8.0));
}

TEST(KernelEstimator, ExposureIsTheTrapezoidOfThePairCounts) {
  KernelEstimator k(SizeClasses(1.0, 2.0, 3), SizeMeasure::Count); // [1,2) [2,4) [4,inf)
  const std::vector<double> s0 = {1, 1, 1, 2};                     // N = (3, 1, 0)
  const std::vector<double> s1 = {1, 2, 2};                        // N = (1, 2, 0)
  k.add_sample(0.0, s0);
  k.add_sample(2.0, s1);
  const std::vector<double> merge = {1, 1};
  k.add_coalescence(merge);
  k.add_breakage(2.0);
  const KernelEstimate e = k.estimate();
  // pairs (0,0): 3 then 0; (0,1): 3 then 2; (1,1): 0 then 1; trapezoid over dt = 2.
  EXPECT_DOUBLE_EQ(e.exposure_s[0 * 3 + 0], 3.0);
  EXPECT_DOUBLE_EQ(e.exposure_s[0 * 3 + 1], 5.0);
  EXPECT_DOUBLE_EQ(e.exposure_s[1 * 3 + 0], 5.0);
  EXPECT_DOUBLE_EQ(e.exposure_s[1 * 3 + 1], 1.0);
  EXPECT_EQ(e.coalescences[0], 1u);
  EXPECT_DOUBLE_EQ(e.beta[0], 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(e.beta_err[0], 1.0 / 3.0);
  // Granules of class 1: 1 then 2 -> X_1 = 3; one breakage.
  EXPECT_DOUBLE_EQ(e.breakage_exposure_s[1], 3.0);
  EXPECT_DOUBLE_EQ(e.selection_rate[1], 1.0 / 3.0);
  // Over all classes: X = 4 + 3 + 0 (class 0: 3 then 1 granules), one breakage.
  EXPECT_DOUBLE_EQ(e.selection_rate_all, 1.0 / 7.0);
  EXPECT_DOUBLE_EQ(e.selection_rate_all_err, 1.0 / 7.0);
  EXPECT_DOUBLE_EQ(e.observed_s, 2.0);
  // Sum-kernel model exposure: sample 0 pairs {1,1} x3 (f = 2) and {1,2} x3 (f = 3): 15; sample
  // 1: {1,2} x2 (f = 3) and {2,2} (f = 4): 10; trapezoid 25. One event: beta0 = 1/25.
  EXPECT_DOUBLE_EQ(e.fits[1].beta0, 1.0 / 25.0);
  // Per class pair: (0,0) 6 + 0, (0,1) 9 + 6, (1,1) 0 + 4; mirrored.
  EXPECT_DOUBLE_EQ(e.fits[1].shape_exposure[0 * 3 + 0], 6.0);
  EXPECT_DOUBLE_EQ(e.fits[1].shape_exposure[0 * 3 + 1], 15.0);
  EXPECT_DOUBLE_EQ(e.fits[1].shape_exposure[1 * 3 + 0], 15.0);
  EXPECT_DOUBLE_EQ(e.fits[1].shape_exposure[1 * 3 + 1], 4.0);
  // The constant kernel's F is the exposure itself.
  EXPECT_EQ(e.fits[0].shape_exposure, e.exposure_s);
  // Constant: F = 3 + 5 + 1 = 9 over three class pairs; dof 2.
  EXPECT_DOUBLE_EQ(e.fits[0].beta0, 1.0 / 9.0);
  EXPECT_EQ(e.fits[0].dof, 2u);
  // Deviance by hand: mu = (1/3, 5/9, 1/9), C = (1, 0, 0).
  const double dev = 2.0 * (std::log(3.0) - (1.0 - 1.0 / 3.0) + 5.0 / 9.0 + 1.0 / 9.0);
  EXPECT_NEAR(e.fits[0].deviance, dev, 1e-12);
  // The best fit is the one of the smallest deviance, named in the JSON.
  const KernelFit* best = &e.fits[0];
  for (const KernelFit& f : e.fits)
    best = f.deviance < best->deviance ? &f : best;
  ASSERT_TRUE(e.best_fit().has_value());
  EXPECT_EQ(*e.best_fit(), best->shape);
  const nlohmann::json j = to_json(e, SizeClasses(1.0, 2.0, 3));
  EXPECT_EQ(j["best_fit"].get<std::string>(), to_string(best->shape));
  EXPECT_DOUBLE_EQ(j["selection_rate_all_per_s"].get<double>(), 1.0 / 7.0);
}

TEST(KernelEstimator, NoCoalescenceHasNoBestFit) {
  KernelEstimator k(SizeClasses(1.0, 2.0, 3), SizeMeasure::Count);
  k.add_sample(0.0, std::vector<double>{1, 2});
  k.add_sample(1.0, std::vector<double>{1, 2});
  const KernelEstimate e = k.estimate();
  EXPECT_FALSE(e.best_fit().has_value());
  EXPECT_EQ(to_json(e, SizeClasses(1.0, 2.0, 3))["best_fit"].get<std::string>(), "");
  EXPECT_EQ(e.selection_rate_all, 0.0);
}

TEST(KernelEstimator, MultiwayCoalescenceIsSplitLargestFirst) {
  KernelEstimator k(SizeClasses(1.0, 2.0, 4), SizeMeasure::Count);
  k.add_sample(0.0, std::vector<double>{1, 2, 4});
  k.add_sample(1.0, std::vector<double>{7});
  // Parts 1, 4, 2 -> (4, 2): classes (2, 1); then (6, 1): classes (2, 0).
  k.add_coalescence(std::vector<double>{1, 4, 2});
  const KernelEstimate e = k.estimate();
  EXPECT_EQ(e.multiway, 1u);
  EXPECT_EQ(e.coalescences[1 * 4 + 2], 1u);
  EXPECT_EQ(e.coalescences[0 * 4 + 2], 1u);
  EXPECT_EQ(e.coalescences[2 * 4 + 0], 1u);
  std::uint64_t total = 0;
  for (auto c : e.coalescences)
    total += c;
  EXPECT_EQ(total, 4u); // two events, each in two mirrored cells
}

TEST(KernelEstimator, EventsBelowTheClassesAreCountedApart) {
  KernelEstimator k(SizeClasses(2.0, 2.0, 4), SizeMeasure::Count);
  k.add_sample(0.0, std::vector<double>{1, 1, 2});
  k.add_sample(1.0, std::vector<double>{2, 2});
  k.add_coalescence(std::vector<double>{1, 1});
  k.add_breakage(1.0);
  EXPECT_EQ(k.estimate().outside, 2u);
}

TEST(KernelEstimator, BadInputIsAnError) {
  KernelEstimator k(SizeClasses(1.0, 2.0, 4), SizeMeasure::Count);
  EXPECT_THROW(k.add_coalescence(std::vector<double>{1, 1}), Error); // before any sample
  EXPECT_THROW(k.add_breakage(2.0), Error);
  EXPECT_THROW(k.add_sample(0.0, std::vector<double>{0.0}), Error);
  k.add_sample(0.0, std::vector<double>{1});
  EXPECT_THROW(k.add_sample(0.0, std::vector<double>{1}), Error);
  EXPECT_THROW(k.add_coalescence(std::vector<double>{1}), Error);
  EXPECT_THROW(k.add_coalescence(std::vector<double>{1, -1}), Error);
  EXPECT_THROW(k.add_breakage(std::nan("")), Error);
}

TEST(KernelEstimator, ReadsAPopulationsGranulesAndEvents) {
  GranulePopulation pop(2);
  KernelEstimator k(SizeClasses(2.0, 2.0, 4), SizeMeasure::Count);
  std::vector<PopulationParticle> ps;
  for (ParticleId id = 0; id < 6; ++id)
    ps.push_back({id, 1.0, 0.0, {0, 0, 0}});
  using Bond = GranulePopulation::Bond;
  pop.update(0.0, ps, std::vector<Bond>{{0, 1}, {2, 3}, {3, 4}});
  k.add(pop);
  pop.update(1.0, ps, std::vector<Bond>{{0, 1}, {1, 2}, {2, 3}, {3, 4}});
  k.add(pop);
  const KernelEstimate e = k.estimate();
  // A granule of 2 (class 0) and one of 3 (class 0: [2,4)) merged: one (0,0) coalescence over
  // the exposure of one pair for the first sample and none for the second: 0.5.
  EXPECT_EQ(e.coalescences[0], 1u);
  EXPECT_DOUBLE_EQ(e.exposure_s[0], 0.5);
}

} // namespace
} // namespace granudrum
