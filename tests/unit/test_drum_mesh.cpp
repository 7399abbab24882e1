// Unit tests of make_drum_mesh: facet count and order, vertex radius, inscribed radius, inward
// normals, a closed volume, and argument checks.
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/walls/drum_mesh.hpp"
#include "granudrum/walls/facet_grid.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace granudrum {
namespace {

constexpr double diameter = 0.2;
constexpr double length = 0.15;

std::string drum_error(double d, double l, int n) {
  try {
    make_drum_mesh(d, l, n);
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

bool contains(const std::string& s, const char* what) {
  return s.find(what) != std::string::npos;
}

TEST(DrumMesh, FacetCountAndOrder) {
  for (const int n : {3, 8, 36}) {
    const FacetMesh drum = make_drum_mesh(diameter, length, n);
    ASSERT_EQ(drum.size(), static_cast<std::size_t>(n) + 2);
    for (int k = 0; k < n; ++k) {
      EXPECT_EQ(drum.vertices(static_cast<std::size_t>(k)).size(), 4u);
    }
    EXPECT_EQ(drum.vertices(static_cast<std::size_t>(n)).size(), static_cast<std::size_t>(n));
    EXPECT_EQ(drum.vertices(static_cast<std::size_t>(n) + 1).size(), static_cast<std::size_t>(n));
    EXPECT_EQ(make_drum_mesh(diameter, length, n, false).size(), static_cast<std::size_t>(n));
  }
}

TEST(DrumMesh, VerticesOnTheCircleAndEndPlanes) {
  const int n = 24;
  const FacetMesh drum = make_drum_mesh(diameter, length, n);
  for (std::size_t f = 0; f < drum.size(); ++f) {
    for (const Vec3& v : drum.vertices(f)) {
      EXPECT_NEAR(std::hypot(v.x, v.y), 0.5 * diameter, 1e-16);
      EXPECT_TRUE(v.z == 0.0 || v.z == length) << v.z;
    }
  }
  EXPECT_NEAR(drum.max_distance_from({0, 0, 0}), std::hypot(0.5 * diameter, length), 1e-16);
}

TEST(DrumMesh, InscribedRadiusAndInwardNormals) {
  const int n = 12;
  const FacetMesh drum = make_drum_mesh(diameter, length, n);
  const double r_in = drum_inscribed_radius(diameter, n);
  EXPECT_DOUBLE_EQ(r_in, 0.5 * diameter * std::cos(pi / n));
  const Vec3 axis_point{0, 0, 0.5 * length};
  for (std::size_t k = 0; k < static_cast<std::size_t>(n); ++k) {
    const SurfacePoint sp = drum.closest_point(k, axis_point);
    EXPECT_EQ(sp.feature, FacetFeature::Face);
    EXPECT_NEAR(sp.distance, r_in, 1e-16);
    // Facet k is centred on the angle 2 pi (k + 1/2) / n.
    const double mid = 2.0 * pi * (static_cast<double>(k) + 0.5) / n;
    EXPECT_NEAR(sp.point.x, r_in * std::cos(mid), 1e-16);
    EXPECT_NEAR(sp.point.y, r_in * std::sin(mid), 1e-16);
    EXPECT_GT(dot(drum.normal(k), axis_point - drum.centroid(k)), 0.0);
  }
  EXPECT_NEAR(drum.normal(n).z, 1.0, 1e-15);
  EXPECT_NEAR(drum.normal(n + 1).z, -1.0, 1e-15);
  EXPECT_NEAR(drum.area(n), 0.5 * n * 0.25 * diameter * diameter * std::sin(2.0 * pi / n), 1e-15);
}

TEST(DrumMesh, ClosedVolume) {
  const int n = 16;
  const FacetMesh drum = make_drum_mesh(diameter, length, n);
  const double r_in = drum_inscribed_radius(diameter, n);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 2000; ++trial) {
    // Uniform in the inscribed cylinder, which lies inside the drum.
    const double r = r_in * std::sqrt(u(rng));
    const double a = 2.0 * pi * u(rng);
    const Vec3 p{r * std::cos(a), r * std::sin(a), length * u(rng)};
    std::size_t nearest = 0;
    double nearest_distance = std::numeric_limits<double>::infinity();
    for (std::size_t f = 0; f < drum.size(); ++f) {
      const SurfacePoint sp = drum.closest_point(f, p);
      // Inside a convex body with inward normals: on the inner side of every facet's plane.
      ASSERT_GE(dot(p - sp.point, drum.normal(f)), -1e-15);
      ASSERT_GE(sp.distance, 0.0);
      if (sp.distance < nearest_distance) {
        nearest_distance = sp.distance;
        nearest = f;
      }
    }
    // The wall is the boundary: no point inside is farther from it than the inscribed radius
    // or half the length.
    ASSERT_LE(nearest_distance, std::min(r_in, 0.5 * length) + 1e-15);
    // Close to the side wall and away from the ends, the closest facet is a side facet.
    if (r > r_in - 0.01 && p.z > 0.02 && p.z < length - 0.02) {
      ASSERT_LT(nearest, static_cast<std::size_t>(n));
    }
  }
  // Near the side wall in the middle of facet 5 the closest facet is that side facet; near the
  // ends, the caps.
  const double mid = 2.0 * pi * 5.5 / n;
  const Vec3 near_side{0.99 * r_in * std::cos(mid), 0.99 * r_in * std::sin(mid), 0.5 * length};
  const SurfacePoint side = drum.closest_point(5, near_side);
  EXPECT_EQ(side.feature, FacetFeature::Face);
  EXPECT_NEAR(side.distance, 0.01 * r_in, 1e-15);
  for (std::size_t f = 0; f < drum.size(); ++f) {
    if (f != 5) {
      EXPECT_GT(drum.closest_point(f, near_side).distance, side.distance) << f;
    }
  }
  EXPECT_NEAR(drum.closest_point(n, {0.01, 0.02, 1e-4}).distance, 1e-4, 1e-18);
  EXPECT_NEAR(drum.closest_point(n + 1, {0.01, 0.02, length - 2e-4}).distance, 2e-4, 1e-17);

  // A point just outside between two side facets reaches their shared edge.
  const double edge_angle = 2.0 * pi * 3.0 / n;
  const Vec3 outside{0.11 * std::cos(edge_angle), 0.11 * std::sin(edge_angle), 0.5 * length};
  const SurfacePoint edge = drum.closest_point(3, outside);
  EXPECT_EQ(edge.feature, FacetFeature::Edge);
  EXPECT_NEAR(edge.distance, 0.11 - 0.5 * diameter, 1e-15);
}

TEST(DrumMesh, GridFindsTheWallNearEveryPoint) {
  const int n = 30;
  const FacetMesh drum = make_drum_mesh(diameter, length, n);
  FacetGrid grid;
  grid.build(drum, 0.005, 0.004);
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<std::uint32_t> found;
  for (int trial = 0; trial < 5000; ++trial) {
    const double r = 0.5 * diameter * (0.94 + 0.06 * u(rng));
    const double a = 2.0 * pi * u(rng);
    const Vec3 p{r * std::cos(a), r * std::sin(a), length * u(rng)};
    found.clear();
    grid.candidates(p, 0.004, found);
    for (std::size_t f = 0; f < drum.size(); ++f) {
      if (drum.closest_point(f, p).distance <= 0.004) {
        ASSERT_NE(std::find(found.begin(), found.end(), f), found.end());
      }
    }
  }
}

TEST(DrumMesh, RejectsArgumentsOutOfRange) {
  std::string e = drum_error(diameter, length, 2);
  EXPECT_TRUE(contains(e, "n_facets = 2") && contains(e, "[3, 100000]")) << e;
  e = drum_error(diameter, length, 100001);
  EXPECT_TRUE(contains(e, "n_facets")) << e;
  e = drum_error(-1.0, length, 12);
  EXPECT_TRUE(contains(e, "diameter_m = -1") && contains(e, "positive")) << e;
  e = drum_error(std::nan(""), length, 12);
  EXPECT_TRUE(contains(e, "diameter_m")) << e;
  e = drum_error(diameter, 0.0, 12);
  EXPECT_TRUE(contains(e, "length_m = 0") && contains(e, "positive")) << e;
  e = drum_error(diameter, std::numeric_limits<double>::infinity(), 12);
  EXPECT_TRUE(contains(e, "length_m")) << e;
  EXPECT_THROW(drum_inscribed_radius(diameter, 1), Error);
  EXPECT_THROW(drum_inscribed_radius(0.0, 12), Error);
}

} // namespace
} // namespace granudrum
