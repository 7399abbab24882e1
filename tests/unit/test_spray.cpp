// Liquid added from above (liquid/spray.hpp): the rays of a band and of a drop, the particles
// they meet first (the top of a bed, not the particles under it; a particle shadowed by another
// catches nothing), the split by the area each covers, the liquid conserved when it is deposited
// and shared among the bridges in either liquid mode, and the spray's and the drip's timing.
#include "granudrum/liquid/spray.hpp"
#include "granudrum/sim/drum_engine.hpp"

#include "support/dem_scenes.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <vector>

namespace granudrum {
namespace {

// The lattice points (i h, k h) strictly inside a circle of radius r about the origin: the rays
// a sphere of radius r centred on a ray catches when nothing shadows it.
std::uint64_t lattice_points_inside(double r, double h) {
  std::uint64_t n = 0;
  const auto m = static_cast<long>(std::ceil(r / h));
  for (long i = -m; i <= m; ++i) {
    for (long k = -m; k <= m; ++k) {
      const double dx = static_cast<double>(i) * h, dz = static_cast<double>(k) * h;
      n += dx * dx + dz * dz < r * r ? 1 : 0;
    }
  }
  return n;
}

struct Spheres {
  std::vector<Vec3> x;
  std::vector<double> r;
  std::vector<ParticleId> id;
  void add(Vec3 c, double radius) {
    x.push_back(c);
    r.push_back(radius);
    id.push_back(static_cast<ParticleId>(id.size()));
  }
  LiquidCatch fall(const FallRegion& region) const {
    return catch_falling_liquid(x, r, id, region);
  }
};

TEST(FallRegion, ABandHasEqualCellsThatFitItExactly) {
  const FallRegion b = FallRegion::band(0.0, 1e-3, -1e-3, 1e-3, 1e-4);
  EXPECT_EQ(b.nx(), 10u);
  EXPECT_EQ(b.nz(), 20u);
  EXPECT_EQ(b.ray_count(), 200u);
  EXPECT_DOUBLE_EQ(b.ray_x(0), 0.5e-4);
  EXPECT_DOUBLE_EQ(b.ray_z(19), 1e-3 - 0.5e-4);
  // A width that is not a multiple of the spacing: the cell count rounds up, the cells shrink.
  const FallRegion c = FallRegion::band(0.0, 1.05e-3, 0.0, 1e-4, 1e-4);
  EXPECT_EQ(c.nx(), 11u);
  EXPECT_DOUBLE_EQ(c.spacing_x(), 1.05e-3 / 11.0);
  EXPECT_EQ(c.nz(), 1u);
}

TEST(FallRegion, ADiscHoldsTheGridPointsWithinItsRadiusAndAlwaysItsCentre) {
  // Radius 2.5 h: the 5 x 5 grid but its 4 corners (distance 2.83 h).
  const FallRegion d = FallRegion::disc(1.0, 2.0, 2.5, 1.0);
  EXPECT_EQ(d.nx(), 5u);
  EXPECT_EQ(d.ray_count(), 21u);
  EXPECT_DOUBLE_EQ(d.ray_x(2), 1.0);
  EXPECT_DOUBLE_EQ(d.ray_z(2), 2.0);
  EXPECT_FALSE(d.contains(0, 0));
  EXPECT_TRUE(d.contains(0, 2));
  // A drop narrower than the spacing is one ray at its landing point.
  const FallRegion one = FallRegion::disc(1.0, 2.0, 0.3, 1.0);
  EXPECT_EQ(one.ray_count(), 1u);
  EXPECT_DOUBLE_EQ(one.ray_x(0), 1.0);
}

TEST(FallingLiquid, ASphereAloneCatchesTheRaysOfItsProjectedDisc) {
  Spheres s;
  s.add({0.0, 0.0, 0.0}, 1.0);
  // Rays at (i h, k h) (a band of 41 x 41 cells of 0.05 centred on the origin).
  const double h = 0.05;
  const FallRegion band = FallRegion::band(-20.5 * h, 20.5 * h, -20.5 * h, 20.5 * h, h);
  const LiquidCatch c = s.fall(band);
  ASSERT_EQ(c.index.size(), 1u);
  EXPECT_EQ(c.rays[0], lattice_points_inside(1.0, h));
  EXPECT_EQ(c.hit_rays, c.rays[0]);
  EXPECT_EQ(c.region_rays, 41u * 41u);
  // About pi r^2 / h^2 = 1257.
  EXPECT_NEAR(static_cast<double>(c.rays[0]) * h * h, pi, 0.01 * pi);
}

TEST(FallingLiquid, AHigherSphereShadowsTheOneBelowIt) {
  Spheres s;
  s.add({0.0, 0.0, 0.0}, 1.0);  // below
  s.add({0.0, 3.0, 0.0}, 0.5);  // above, smaller: the lower one catches the annulus
  s.add({5.0, 0.0, 0.0}, 1.0);  // beside, outside the band
  s.add({0.0, -3.0, 0.0}, 1.0); // under the first: fully shadowed
  const double h = 0.05;
  const FallRegion band = FallRegion::band(-20.5 * h, 20.5 * h, -20.5 * h, 20.5 * h, h);
  const LiquidCatch c = s.fall(band);
  ASSERT_EQ(c.index, (std::vector<std::size_t>{0, 1}));
  const std::uint64_t upper = lattice_points_inside(0.5, h);
  EXPECT_EQ(c.rays[1], upper);
  EXPECT_EQ(c.rays[0], lattice_points_inside(1.0, h) - upper);
}

TEST(FallingLiquid, SpheresSideBySideShareByTheAreaEachCovers) {
  Spheres s;
  s.add({-2.0, 0.0, 0.0}, 1.0);
  s.add({2.0, 0.5, 0.0}, 0.5);
  const double h = 0.02;
  const LiquidCatch c = s.fall(FallRegion::band(-4.0, 4.0, -2.0, 2.0, h));
  ASSERT_EQ(c.index.size(), 2u);
  EXPECT_NEAR(static_cast<double>(c.rays[0]) / static_cast<double>(c.rays[1]), 4.0, 0.04);
}

TEST(FallingLiquid, ASphereAcrossTheBandsEdgeCatchesOnlyTheRaysInside) {
  Spheres s;
  s.add({0.0, 0.0, 0.0}, 1.0); // centred on the band's edge x = 0
  const double h = 0.02;
  const LiquidCatch c = s.fall(FallRegion::band(0.0, 2.0, -2.0, 2.0, h));
  ASSERT_EQ(c.index.size(), 1u);
  EXPECT_NEAR(static_cast<double>(c.rays[0]) * h * h, 0.5 * pi, 0.02 * pi);
}

TEST(FallingLiquid, ARegionNeverMadeHasNoRays) {
  Spheres s;
  s.add({0.0, 0.0, 0.0}, 1.0);
  const LiquidCatch c = s.fall(FallRegion{});
  EXPECT_EQ(c.region_rays, 0u);
  EXPECT_EQ(c.hit_rays, 0u);
  EXPECT_TRUE(c.index.empty());
}

TEST(FallingLiquid, TiesGoToTheSmallerIdWhateverTheStorageOrder) {
  // Two spheres at the same place (a degenerate tie on every ray).
  for (const bool reversed : {false, true}) {
    std::vector<Vec3> x(2, Vec3{0.0, 0.0, 0.0});
    std::vector<double> r(2, 1.0);
    std::vector<ParticleId> id =
        reversed ? std::vector<ParticleId>{9, 4} : std::vector<ParticleId>{4, 9};
    const LiquidCatch c =
        catch_falling_liquid(x, r, id, FallRegion::band(-1.0, 1.0, -1.0, 1.0, 0.1));
    ASSERT_EQ(c.index.size(), 1u);
    EXPECT_EQ(id[c.index[0]], 4u);
  }
}

TEST(FallingLiquid, OnlyTheTopLayerOfABedIsWetted) {
  // A simple cubic bed of 3 layers of 10 x 10 spheres of radius 1 touching; a band over the
  // middle of it: the particles hit are all in the top layer, within the band's reach, and
  // those wholly inside the band catch the same rays.
  Spheres s;
  for (int layer = 0; layer < 3; ++layer) {
    for (int i = 0; i < 10; ++i) {
      for (int k = 0; k < 10; ++k)
        s.add({2.0 * i + 1.0, 2.0 * layer + 1.0, 2.0 * k + 1.0}, 1.0);
    }
  }
  const double x0 = 6.0, x1 = 12.0; // three columns of spheres, centres 7, 9, 11
  const LiquidCatch c = s.fall(FallRegion::band(x0, x1, 0.0, 20.0, 0.05));
  ASSERT_EQ(c.index.size(), 30u);
  std::vector<std::uint64_t> inside;
  for (std::size_t q = 0; q < c.index.size(); ++q) {
    const Vec3& p = s.x[c.index[q]];
    EXPECT_EQ(p.y, 5.0) << "a particle under the top layer was hit";
    EXPECT_GT(p.x + 1.0, x0);
    EXPECT_LT(p.x - 1.0, x1);
    inside.push_back(c.rays[q]);
  }
  EXPECT_EQ(*std::min_element(inside.begin(), inside.end()),
            *std::max_element(inside.begin(), inside.end()));
  // The rays between four touching top spheres go down the straight channels of the simple
  // cubic stacking and meet nothing.
  EXPECT_LT(c.hit_rays, c.region_rays);
}

TEST(DepositLiquid, TheSharesAddUpToTheVolumeAndWetTheParticles) {
  ParticleStore p;
  for (int i = 0; i < 4; ++i)
    p.add({2.0 * i, 0.0, 0.0}, 0.4 + 0.2 * i, 1000.0);
  p.wet()[3] = 1;
  p.liquid_volume()[3] = 1e-3; // wet already: the spray adds to it
  const LiquidCatch c = catch_falling_liquid(p.position(), p.radius(), p.id(),
                                             FallRegion::band(1.0, 8.0, -2.0, 2.0, 0.01));
  ASSERT_EQ(c.index, (std::vector<std::size_t>{1, 2, 3}));
  const double volume = 0.37;
  const double added = deposit_liquid(p, c, volume);
  EXPECT_NEAR(added, volume, 1e-15 * volume);
  EXPECT_EQ(p.wet()[0], 0);
  EXPECT_EQ(p.liquid_volume()[0], 0.0);
  double total = 0.0;
  for (std::size_t q = 0; q < c.index.size(); ++q) {
    const std::size_t i = c.index[q];
    EXPECT_EQ(p.wet()[i], 1);
    const double share = static_cast<double>(c.rays[q]) / static_cast<double>(c.hit_rays);
    EXPECT_NEAR(p.liquid_volume()[i] - (i == 3 ? 1e-3 : 0.0), share * volume, 1e-15);
    total += p.liquid_volume()[i];
  }
  EXPECT_NEAR(total, 1e-3 + volume, 1e-15);
  // Over nothing: no liquid, no change.
  const ParticleStore before = p;
  const LiquidCatch none = catch_falling_liquid(p.position(), p.radius(), p.id(),
                                                FallRegion::band(20.0, 30.0, -2.0, 2.0, 0.1));
  EXPECT_EQ(none.hit_rays, 0u);
  EXPECT_EQ(deposit_liquid(p, none, volume), 0.0);
  EXPECT_TRUE(std::equal(before.liquid_volume().begin(), before.liquid_volume().end(),
                         p.liquid_volume().begin()));
}

TEST(SprayZone, AddsTheRateTimesThePartOfTheIntervalWithinStartAndStop) {
  SprayZone z;
  z.rate_m3_s = 2e-9;
  z.start_s = 1.0;
  z.stop_s = 3.0;
  EXPECT_EQ(z.volume_between(0.0, 0.5), 0.0);
  EXPECT_DOUBLE_EQ(z.volume_between(0.5, 1.5), 2e-9 * 0.5);
  EXPECT_DOUBLE_EQ(z.volume_between(1.5, 2.0), 2e-9 * 0.5);
  EXPECT_DOUBLE_EQ(z.volume_between(2.5, 4.0), 2e-9 * 0.5);
  EXPECT_EQ(z.volume_between(3.0, 4.0), 0.0);
  // Consecutive intervals add up to the rate times the spray's duration.
  double sum = 0.0;
  for (int k = 0; k < 1000; ++k)
    sum += z.volume_between(0.004 * k, 0.004 * (k + 1));
  EXPECT_NEAR(sum, 2e-9 * 2.0, 1e-12 * 4e-9);
  // No stop: to the end of the run.
  z.stop_s = 0.0;
  EXPECT_DOUBLE_EQ(z.volume_between(2.0, 10.0), 2e-9 * 8.0);
}

TEST(SprayZone, DropletsLandUniformlyOverTheBandFromTheSeedAndTheirIndexAlone) {
  SprayZone z;
  z.x_min_m = -1.0;
  z.x_max_m = 3.0;
  z.z_min_m = 10.0;
  z.z_max_m = 11.0;
  double mean_x = 0.0, mean_z = 0.0;
  const int n = 20000;
  for (int k = 0; k < n; ++k) {
    const auto [x, zz] = z.droplet_landing(7, static_cast<std::uint64_t>(k));
    ASSERT_GE(x, -1.0);
    ASSERT_LT(x, 3.0);
    ASSERT_GE(zz, 10.0);
    ASSERT_LT(zz, 11.0);
    mean_x += x / n;
    mean_z += zz / n;
  }
  // Uniform: the means within 4 standard errors (width / sqrt(12 n)).
  EXPECT_NEAR(mean_x, 1.0, 4.0 * 4.0 / std::sqrt(12.0 * n));
  EXPECT_NEAR(mean_z, 10.5, 4.0 * 1.0 / std::sqrt(12.0 * n));
  EXPECT_EQ(z.droplet_landing(7, 123), z.droplet_landing(7, 123));
  EXPECT_NE(z.droplet_landing(7, 123), z.droplet_landing(7, 124));
  EXPECT_NE(z.droplet_landing(7, 123), z.droplet_landing(8, 123));
}

TEST(SprayZone, CountsWholeDropletsAndKeepsTheRest) {
  SprayZone z;
  z.droplet_volume_m3 = 2.0;
  double pending = 0.0;
  EXPECT_EQ(z.whole_droplets(pending, 3.0), 1u);
  EXPECT_DOUBLE_EQ(pending, 1.0);
  EXPECT_EQ(z.whole_droplets(pending, 0.5), 0u);
  EXPECT_DOUBLE_EQ(pending, 1.5);
  EXPECT_EQ(z.whole_droplets(pending, 6.5), 4u);
  EXPECT_DOUBLE_EQ(pending, 0.0);
  // Over many additions the droplets hold the liquid to within one droplet.
  z.droplet_volume_m3 = 3e-15;
  pending = 0.0;
  std::uint64_t n = 0;
  for (int k = 0; k < 10000; ++k)
    n += z.whole_droplets(pending, 4e-16);
  EXPECT_GE(pending, 0.0);
  EXPECT_LT(pending, 3e-15);
  EXPECT_NEAR(static_cast<double>(n) * 3e-15 + pending, 4e-12, 1e-12 * 4e-12);
}

TEST(DripSchedule, CountsTheDropsDueByATime) {
  DripSchedule d;
  d.drops = 3;
  d.start_s = 1.0;
  d.interval_s = 0.5;
  d.drop_volume_m3 = pi / 6.0 * 1e-9; // a drop of 1 mm
  EXPECT_NEAR(drop_diameter_m(d.drop_volume_m3), 1e-3, 1e-15);
  EXPECT_EQ(d.due_by(0.9, 0.0), 0u);
  EXPECT_EQ(d.due_by(1.0, 0.0), 1u);
  EXPECT_EQ(d.due_by(1.49, 0.0), 1u);
  EXPECT_EQ(d.due_by(1.5 - 1e-12, 1e-6), 2u); // within half a step of its time
  EXPECT_EQ(d.due_by(2.2, 0.0), 3u);
  EXPECT_EQ(d.due_by(50.0, 0.0), 3u); // no more than there are
}

// The engine's path (DrumEngine::modify_particles): liquid deposited on bridged and dry
// particles is shared among the bridges at once, and the total liquid (bridges + unbridged wet
// particles) is what it was plus what was added, in both liquid modes, and stays so.
class DepositInARun : public ::testing::TestWithParam<LiquidMode> {};

TEST_P(DepositInARun, TheTotalLiquidIsTheInitialPlusTheAdded) {
  constexpr double r = 5e-6, rho = 3500.0;
  ParticleStore p;
  // A row of 6 spheres overlapping by 1 % of r on a floor; the first three wet.
  for (int i = 0; i < 6; ++i)
    p.add({1.98 * r * i, r, 0.0}, r, rho);
  const double v_l = 0.09 * 4.0 / 3.0 * pi * r * r * r;
  for (int i = 0; i < 3; ++i) {
    p.wet()[static_cast<std::size_t>(i)] = 1;
    p.liquid_volume()[static_cast<std::size_t>(i)] = v_l;
  }
  SimulationParameters sp;
  sp.gravity = {0.0, -9.81, 0.0};
  sp.skin = 0.2 * r;
  sp.liquid.enabled = true;
  sp.liquid.mode = GetParam();
  LocalDrumEngine engine(std::move(p), sp, testing::make_wall(testing::floor_mesh(1e-3)));
  engine.prepare();
  const LiquidBalance before = engine.liquid_balance();
  EXPECT_EQ(before.bridges, 2u);
  EXPECT_NEAR(before.total(), 3.0 * v_l, 1e-12 * v_l);
  // Spray onto the spheres 2..4 (centres at 3.96 r, 5.94 r, 7.92 r; the band from 3.5 r to
  // 8.5 r): a wet bridged one and two dry ones.
  double added = 0.0;
  const double volume = 2.0 * v_l;
  engine.modify_particles([&](ParticleStore& q) {
    const LiquidCatch c = catch_falling_liquid(q.position(), q.radius(), q.id(),
                                               FallRegion::band(3.5 * r, 8.5 * r, -r, r, 0.1 * r));
    ASSERT_EQ(c.index.size(), 3u);
    added = deposit_liquid(q, c, volume);
  });
  EXPECT_NEAR(added, volume, 1e-15 * volume);
  const LiquidBalance after = engine.liquid_balance();
  EXPECT_EQ(after.bridges, 4u) << "the wetted spheres in contact bridge";
  EXPECT_NEAR(after.total(), before.total() + added, 1e-14 * after.total());
  engine.run(200);
  EXPECT_NEAR(engine.liquid_balance().total(), before.total() + added, 1e-14 * after.total());
}

INSTANTIATE_TEST_SUITE_P(BothModes, DepositInARun,
                         ::testing::Values(LiquidMode::Global, LiquidMode::Local));

} // namespace
} // namespace granudrum
