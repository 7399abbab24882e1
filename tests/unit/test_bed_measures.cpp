// Unit tests of the bed measures (docs/study.md §5) on hand-made packings: a simple-cubic lattice
// of equal spheres (diameter d, solid fraction pi/6) filling a circular segment of known height h
// in a drum of radius R with its axis along z. Checks packing_fraction = pi/6, bed_height = h (and
// the half-bulk crossing that defines it), fill_level = 2h/d_c, free_surface_angle = beta for
// the lattice turned about the axis and for a lattice cut by a tilted chord, and the circular
// segment area/height pair against closed forms.
#include "granudrum/analysis/bed_measures.hpp"
#include "granudrum/core/circular_segment.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/core/vec3.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <functional>
#include <vector>

namespace granudrum {
namespace {

constexpr double deg = pi / 180.0;

struct Packing {
  std::vector<Vec3> position;
  std::vector<double> radius;
};

// Simple-cubic lattice of spheres of diameter d: cell centres at x = (i + 1/2) d (symmetric
// about x = 0), y = -R + (j + 1/2) d (layers resting on the drum's lowest line), z = (k + 1/2) d
// for k < nz. A sphere is kept when it lies wholly inside the drum (|centre| <= R - d/2) and
// `keep` accepts its centre.
Packing lattice(double R, double d, int nz, const std::function<bool(double, double)>& keep) {
  Packing p;
  const int n = static_cast<int>(std::ceil(R / d)) + 1;
  for (int k = 0; k < nz; ++k) {
    for (int i = -n; i < n; ++i) {
      for (int j = 0; j < 2 * n; ++j) {
        const double x = (i + 0.5) * d, y = -R + (j + 0.5) * d, z = (k + 0.5) * d;
        if (x * x + y * y > (R - 0.5 * d) * (R - 0.5 * d))
          continue;
        if (!keep(x, y))
          continue;
        p.position.push_back({x, y, z});
        p.radius.push_back(0.5 * d);
      }
    }
  }
  return p;
}

// The segment of height h (a whole number of layers): every cell below y = -R + h.
Packing segment(double R, double d, int nz, double h) {
  return lattice(R, d, nz, [&](double, double y) { return y < -R + h; });
}

// Rotates positions about the z axis by angle a (counter-clockwise seen from +z).
std::vector<Vec3> rotated(const std::vector<Vec3>& in, double a) {
  std::vector<Vec3> out;
  out.reserve(in.size());
  for (const Vec3& p : in)
    out.push_back(
        {std::cos(a) * p.x - std::sin(a) * p.y, std::sin(a) * p.x + std::cos(a) * p.y, p.z});
  return out;
}

// Sizes of the test drum: R = 40 d, 10 layers along the axis.
constexpr double d = 1e-4; // 100 um spheres
constexpr double R = 40 * d;
constexpr int nz = 10;
constexpr double L = nz * d;

TEST(BedMeasures, PackingFractionOfSimpleCubicLatticeIsPiOverSix) {
  // Core region: margin 2 d from the wall, the end caps and the surface. The lattice cells whose
  // centres lie in it tile it up to the lattice's boundary steps; for R = 40 d the counting
  // error of lattice points in the 38 d disc segment is a few tenths of a percent (lattice
  // points vs. area: error ~ perimeter d / 10 against an area ~ 10^3 d^2), so the tolerance is
  // 1 % of pi/6.
  for (const int layers : {20, 40, 56}) {
    const double h = layers * d;
    const Packing p = segment(R, d, nz, h);
    const double phi = packing_fraction(p.position, p.radius, R, L, h, 2.0 * d);
    EXPECT_NEAR(phi, pi / 6.0, 0.01 * pi / 6.0) << "h = " << layers << " d";
  }
}

TEST(BedMeasures, PackingFractionCountsEveryCentreInTheCore) {
  // Exact hand count: a monolayer in z (nz = 6, margin d keeps the 4 middle layers) of the
  // half-full drum, with the core of radius R - d and height h - 2 d.
  const double h = 40 * d, margin = 1.0 * d;
  const Packing p = segment(R, d, 6, h);
  std::size_t inside = 0;
  for (const Vec3& c : p.position) {
    const bool in_z = c.z >= margin && c.z <= 6 * d - margin;
    const bool in_y = c.y <= h - R - margin;
    const bool in_r = c.x * c.x + c.y * c.y <= (R - margin) * (R - margin);
    inside += in_z && in_y && in_r ? 1 : 0;
  }
  const double v = pi / 6.0 * d * d * d;
  const double area = circular_segment_area(R - margin, h - 2.0 * margin);
  EXPECT_NEAR(packing_fraction(p.position, p.radius, R, 6 * d, h, margin),
              static_cast<double>(inside) * v / (area * 4.0 * d), 1e-12);
}

TEST(BedMeasures, PackingFractionRefusesTooLargeMargin) {
  const Packing p = segment(R, d, nz, 10 * d);
  EXPECT_THROW(packing_fraction(p.position, p.radius, R, L, 10 * d, 5.0 * d),
               Error); // h - 2 margin = 0
  EXPECT_THROW(packing_fraction(p.position, p.radius, R, L, 10 * d, 0.5 * L),
               Error); // no length left
}

TEST(BedMeasures, BedHeightOfLatticeSegment) {
  // The profile of a simple-cubic layer is phi(t) = pi (r^2 - t^2)/d^2 at height t from its
  // centre, mean pi/6; it falls to half the bulk value, pi/12, at t = r sqrt(2/3). bed_height
  // therefore sits (1 - sqrt(2/3)) r = 0.18 r below the top of the segment h: within one profile
  // bin (r/4) of h, and within r/20 of the exact half-bulk crossing (the bins average the
  // profile over r/4, and the lowest layers, cut by the curved wall, lower the bulk value).
  const double r = 0.5 * d;
  for (const int layers : {12, 20, 40, 56, 70}) {
    const double h = layers * d;
    const Packing p = segment(R, d, nz, h);
    const double bh = bed_height(p.position, p.radius, R);
    EXPECT_NEAR(bh, h, 0.25 * r) << "h = " << layers << " d";
    EXPECT_NEAR(bh, h - (1.0 - std::sqrt(2.0 / 3.0)) * r, 0.05 * r) << "h = " << layers << " d";
    // s_f = 2 h / d_c.
    EXPECT_NEAR(fill_level(bh, 2.0 * R), 2.0 * h / (2.0 * R), 0.25 * r / R);
  }
  EXPECT_DOUBLE_EQ(fill_level(0.56 * 0.5, 1.0), 0.56);
  EXPECT_DOUBLE_EQ(fill_level(0.3, 0.6), 1.0);
}

TEST(BedMeasures, BedHeightIgnoresParticlesOutsideTheCentralColumn) {
  // A heap against the right wall (x > R/2) does not change the height measured in |x| < R/2.
  const double h = 30 * d;
  Packing p = segment(R, d, nz, h);
  const double bh = bed_height(p.position, p.radius, R);
  const Packing heap =
      lattice(R, d, nz, [&](double x, double y) { return x > 0.5 * R + d && y >= -R + h; });
  ASSERT_GT(heap.position.size(), 100u);
  p.position.insert(p.position.end(), heap.position.begin(), heap.position.end());
  p.radius.insert(p.radius.end(), heap.radius.begin(), heap.radius.end());
  EXPECT_NEAR(bed_height(p.position, p.radius, R), bh, 1e-9 * R);
  // A single saltating particle high above the bed does not move it by more than a bin either.
  p.position.push_back({0.0, 0.5 * R, 0.5 * L});
  p.radius.push_back(0.5 * d);
  EXPECT_NEAR(bed_height(p.position, p.radius, R), h, 0.125 * d);
}

TEST(BedMeasures, BedHeightOfEmptyBedIsZero) {
  EXPECT_EQ(bed_height({}, {}, R), 0.0);
}

TEST(BedMeasures, FreeSurfaceAngleOfRotatedLattice) {
  // The half-full lattice (flat, level surface) turned about the axis by beta: the centroid of
  // the solid turns with it, so the angle is beta up to rounding (the lattice is mirror
  // symmetric about x = 0, so the level bed gives exactly 0).
  const Packing p = segment(R, d, nz, 36 * d);
  EXPECT_NEAR(free_surface_angle(p.position, p.radius), 0.0, 1e-12);
  for (const double beta_deg : {-50.0, -33.0, -10.0, -1.0, 1.0, 7.5, 20.0, 35.0, 50.0}) {
    const auto pos = rotated(p.position, beta_deg * deg);
    EXPECT_NEAR(free_surface_angle(pos, p.radius), beta_deg * deg, 1e-9) << beta_deg;
  }
}

TEST(BedMeasures, FreeSurfaceAngleOfTiltedChord) {
  // An unrotated lattice cut by a chord rising toward +x at angle beta (the surface of a drum
  // turning counter-clockwise): y < -R + h + x tan(beta) with the chord at the same distance
  // from the axis as the level surface. The cut follows the lattice's steps, so the centroid
  // angle matches beta only within a quarter of a degree (d/R = 1/40: the centroid, ~ 0.4 R
  // from the axis, moves by a small fraction of d).
  const double h = 40 * d;
  for (const double beta_deg : {-40.0, -25.0, -10.0, 10.0, 25.0, 40.0}) {
    const double b = beta_deg * deg;
    // Chord: n . (x, y) = c with n = (-sin b, cos b), c = h - R (distance of the level chord).
    const Packing p = lattice(
        R, d, 4, [&](double x, double y) { return -std::sin(b) * x + std::cos(b) * y < h - R; });
    EXPECT_NEAR(free_surface_angle(p.position, p.radius), b, 0.25 * deg) << beta_deg;
    // Positive beta: more solid on the +x side.
    double x_sum = 0.0;
    for (const Vec3& c : p.position)
      x_sum += c.x;
    EXPECT_EQ(x_sum > 0.0, beta_deg > 0.0);
  }
}

TEST(BedMeasures, FreeSurfaceAngleInAnotherGravityFrame) {
  // The whole scene turned by +90 degrees: gravity along +x, the same bed tilted by beta.
  const Packing p = segment(R, d, nz, 36 * d);
  for (const double beta_deg : {-30.0, 15.0}) {
    const auto pos = rotated(rotated(p.position, beta_deg * deg), 90.0 * deg);
    EXPECT_NEAR(free_surface_angle(pos, p.radius, {1.0, 0.0, 0.0}), beta_deg * deg, 1e-9)
        << beta_deg;
  }
}

TEST(BedMeasures, FreeSurfaceAngleWeighsByVolume) {
  // One big sphere (r = 2) at angle -30 deg and eight small ones (r = 1) at +60 deg, both at
  // distance 1 from the axis: the centroid is (8 e(60) + 8 e(-30))/16, at +15 deg.
  std::vector<Vec3> pos;
  std::vector<double> rad;
  const auto at = [](double a) {
    return Vec3{std::sin(a), -std::cos(a), 0.0};
  }; // a from the downward vertical
  pos.push_back(at(-30.0 * deg));
  rad.push_back(2.0);
  for (int k = 0; k < 8; ++k) {
    pos.push_back(at(60.0 * deg));
    rad.push_back(1.0);
  }
  EXPECT_NEAR(free_surface_angle(pos, rad), 15.0 * deg, 1e-12);
  EXPECT_EQ(free_surface_angle({}, {}), 0.0);
}

TEST(BedMeasures, CircularSegmentClosedForms) {
  const double r = 0.3;
  EXPECT_NEAR(circular_segment_area(r, 0.0), 0.0, 1e-15);
  EXPECT_NEAR(circular_segment_area(r, r), 0.5 * pi * r * r, 1e-15); // half circle
  EXPECT_NEAR(circular_segment_area(r, 2 * r), pi * r * r, 1e-15);   // full circle
  // h = R/2: R^2 (pi/3 - sqrt(3)/4); h = 3R/2 is its complement.
  EXPECT_NEAR(circular_segment_area(r, 0.5 * r), r * r * (pi / 3.0 - std::sqrt(3.0) / 4.0), 1e-15);
  EXPECT_NEAR(circular_segment_area(r, 1.5 * r),
              pi * r * r - r * r * (pi / 3.0 - std::sqrt(3.0) / 4.0), 1e-15);
  // Fill level 0.56 of the unit circle: acos(0.44) - 0.44 sqrt(1 - 0.44^2).
  EXPECT_NEAR(circular_segment_area(1.0, 0.56),
              std::acos(0.44) - 0.44 * std::sqrt(1.0 - 0.44 * 0.44), 1e-15);
  // Heights beyond [0, 2R] are clamped.
  EXPECT_NEAR(circular_segment_area(r, -0.1), 0.0, 1e-15);
  EXPECT_NEAR(circular_segment_area(r, 3 * r), pi * r * r, 1e-15);
}

TEST(BedMeasures, ThinSegmentsKeepTheirDigits) {
  // A(s)/R^2 = acos(1 - s) - (1 - s) sqrt(s (2 - s)), evaluated to 50 digits (mpmath): at
  // s = 1e-9 the two terms of the closed form agree in all but their last digits, which gave a
  // negative area and a negative drum diameter before the series took over.
  const double cases[][2] = {{1e-9, 5.9628479391050119993e-14},
                             {1e-4, 1.8855897986403362231e-6},
                             {0.0299, 0.0097051683016865068052},
                             {0.0301, 0.0098024102215345384595}};
  // The series (below thin_segment_limit) to 2e-15; the closed form above it to 1e-14, what its
  // cancellation leaves there (7e-15 measured at s = 0.0301).
  for (const auto& [s, area] : cases) {
    const double tolerance = (s < thin_segment_limit ? 2e-15 : 1e-14) * area;
    EXPECT_NEAR(circular_segment_area(1.0, s), area, tolerance) << s;
    EXPECT_NEAR(circular_segment_area(2.0, 2.0 * s), 4.0 * area, 4.0 * tolerance) << s;
  }
  // The series and the closed form meet at the limit within round-off.
  const double s = thin_segment_limit;
  EXPECT_NEAR(thin_segment_area_ratio(s), std::acos(1.0 - s) - (1.0 - s) * std::sqrt(s * (2.0 - s)),
              1e-15);
}

TEST(BedMeasures, CircularSegmentHeightInvertsArea) {
  const double r = 0.25;
  EXPECT_NEAR(circular_segment_height(r, 0.5 * pi * r * r), r, 1e-14);
  // At the ends dA/dh -> 0 (A ~ h^3/2): one rounding of the area moves h by ~ 1e-11 R.
  EXPECT_NEAR(circular_segment_height(r, pi * r * r), 2 * r, 1e-10);
  EXPECT_NEAR(circular_segment_height(r, 0.0), 0.0, 1e-10);
  for (int k = 1; k < 40; ++k) {
    const double h = 2.0 * r * k / 40.0;
    EXPECT_NEAR(circular_segment_height(r, circular_segment_area(r, h)), h, 1e-12) << h;
    const double a = pi * r * r * k / 40.0;
    EXPECT_NEAR(circular_segment_area(r, circular_segment_height(r, a)), a, 1e-14) << a;
  }
  EXPECT_THROW(circular_segment_height(r, -1e-9), Error);
  EXPECT_THROW(circular_segment_height(r, pi * r * r * (1.0 + 1e-9)), Error);
  EXPECT_THROW(circular_segment_height(r, std::nan("")), Error);
}

TEST(BedMeasures, MeanSpeedIsTheAverageOfTheSpeeds) {
  const std::vector<Vec3> v = {{3.0, 4.0, 0.0}, {0.0, 0.0, -1.0}, {0.0, 0.0, 0.0}};
  EXPECT_DOUBLE_EQ(mean_speed(v), 2.0); // (5 + 1 + 0) / 3
  EXPECT_EQ(mean_speed({}), 0.0);
}

} // namespace
} // namespace granudrum
