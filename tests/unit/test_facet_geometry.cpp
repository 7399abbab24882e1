// Unit tests of FacetMesh (facet checks, closest point against closed forms and an independent
// reference) and FacetGrid (never misses a facet within the search radius).
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/walls/drum_mesh.hpp"
#include "granudrum/walls/facet_grid.hpp"
#include "granudrum/walls/facet_mesh.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace granudrum {
namespace {

std::vector<Vec3> regular_polygon(int n, double radius, double z = 0.0) {
  std::vector<Vec3> v;
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * pi * k / n;
    v.push_back({radius * std::cos(a), radius * std::sin(a), z});
  }
  return v;
}

/// A rigid motion (rotation about a tilted axis, then a shift), to test facets in general
/// position.
struct RigidMotion {
  Vec3 axis{0.36, -0.48, 0.8}; // unit
  double angle = 0.7;
  Vec3 shift{3.0, -2.0, 5.5};

  Vec3 rotate(const Vec3& v) const {
    const double c = std::cos(angle);
    const double s = std::sin(angle);
    return c * v + s * cross(axis, v) + (1.0 - c) * dot(axis, v) * axis;
  }
  Vec3 operator()(const Vec3& v) const { return rotate(v) + shift; }
};

std::vector<Vec3> moved(const std::vector<Vec3>& v, const RigidMotion& m) {
  std::vector<Vec3> out;
  for (const Vec3& p : v) {
    out.push_back(m(p));
  }
  return out;
}

double segment_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double t = std::clamp(dot(p - a, ab) / dot(ab, ab), 0.0, 1.0);
  return norm(p - (a + t * ab));
}

/// Independent reference: the projection's barycentric coordinates in a fan of triangles
/// decide inside; otherwise the minimum over the boundary segments.
double reference_distance(const std::vector<Vec3>& v, const Vec3& p) {
  Vec3 n0;
  for (std::size_t k = 1; k + 1 < v.size(); ++k) {
    n0 += cross(v[k] - v[0], v[k + 1] - v[0]);
  }
  const Vec3 n = n0 / norm(n0);
  const Vec3 q = p - dot(p - v[0], n) * n;
  for (std::size_t k = 1; k + 1 < v.size(); ++k) {
    const Vec3 e1 = v[k] - v[0];
    const Vec3 e2 = v[k + 1] - v[0];
    const Vec3 w = q - v[0];
    const double d11 = dot(e1, e1), d12 = dot(e1, e2), d22 = dot(e2, e2);
    const double w1 = dot(w, e1), w2 = dot(w, e2);
    const double det = d11 * d22 - d12 * d12;
    const double b1 = (d22 * w1 - d12 * w2) / det;
    const double b2 = (d11 * w2 - d12 * w1) / det;
    if (b1 >= 0.0 && b2 >= 0.0 && b1 + b2 <= 1.0) {
      return std::abs(dot(p - v[0], n));
    }
  }
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < v.size(); ++k) {
    best = std::min(best, segment_distance(p, v[k], v[(k + 1) % v.size()]));
  }
  return best;
}

void expect_vec_near(const Vec3& a, const Vec3& b, double tol) {
  EXPECT_NEAR(a.x, b.x, tol);
  EXPECT_NEAR(a.y, b.y, tol);
  EXPECT_NEAR(a.z, b.z, tol);
}

std::string add_error(const std::vector<Vec3>& v) {
  FacetMesh mesh;
  try {
    mesh.add_polygon(v);
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

const std::vector<Vec3> unit_triangle{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};

TEST(FacetMesh, TriangleFaceRegionOnBothSides) {
  FacetMesh mesh;
  mesh.add_polygon(unit_triangle);
  const SurfacePoint above = mesh.closest_point(0, {0.2, 0.2, 0.5});
  EXPECT_EQ(above.feature, FacetFeature::Face);
  EXPECT_DOUBLE_EQ(above.distance, 0.5);
  expect_vec_near(above.point, {0.2, 0.2, 0.0}, 1e-15);
  expect_vec_near(above.normal, {0, 0, 1}, 0.0);

  const SurfacePoint below = mesh.closest_point(0, {0.2, 0.2, -0.3});
  EXPECT_EQ(below.feature, FacetFeature::Face);
  EXPECT_DOUBLE_EQ(below.distance, 0.3);
  expect_vec_near(below.normal, {0, 0, -1}, 0.0);
}

TEST(FacetMesh, TriangleEdgeAndVertexRegions) {
  FacetMesh mesh;
  mesh.add_polygon(unit_triangle);
  const SurfacePoint e0 = mesh.closest_point(0, {0.5, -1.0, 2.0});
  EXPECT_EQ(e0.feature, FacetFeature::Edge);
  EXPECT_DOUBLE_EQ(e0.distance, std::sqrt(5.0));
  expect_vec_near(e0.point, {0.5, 0.0, 0.0}, 1e-15);
  expect_vec_near(e0.normal, Vec3{0.0, -1.0, 2.0} / std::sqrt(5.0), 1e-15);

  const SurfacePoint hyp = mesh.closest_point(0, {1.0, 1.0, 0.0});
  EXPECT_EQ(hyp.feature, FacetFeature::Edge);
  EXPECT_NEAR(hyp.distance, std::sqrt(0.5), 1e-15);
  expect_vec_near(hyp.point, {0.5, 0.5, 0.0}, 1e-15);

  const SurfacePoint origin = mesh.closest_point(0, {-1.0, -1.0, 1.0});
  EXPECT_EQ(origin.feature, FacetFeature::Vertex);
  EXPECT_DOUBLE_EQ(origin.distance, std::sqrt(3.0));
  expect_vec_near(origin.point, {0, 0, 0}, 0.0);

  const SurfacePoint corner = mesh.closest_point(0, {2.0, -0.5, 0.0});
  EXPECT_EQ(corner.feature, FacetFeature::Vertex);
  EXPECT_DOUBLE_EQ(corner.distance, std::sqrt(1.25));
  expect_vec_near(corner.point, {1, 0, 0}, 0.0);

  const SurfacePoint in_plane = mesh.closest_point(0, {0.5, -0.25, 0.0});
  EXPECT_EQ(in_plane.feature, FacetFeature::Edge);
  EXPECT_DOUBLE_EQ(in_plane.distance, 0.25);
  expect_vec_near(in_plane.normal, {0, -1, 0}, 1e-15);
}

TEST(FacetMesh, PointsExactlyOnEdgesAndVertices) {
  FacetMesh mesh;
  mesh.add_polygon(unit_triangle);
  // Above a point of an edge: the face and edge regions meet, both give the same answer.
  const SurfacePoint over_edge = mesh.closest_point(0, {0.5, 0.0, 0.7});
  EXPECT_DOUBLE_EQ(over_edge.distance, 0.7);
  expect_vec_near(over_edge.point, {0.5, 0.0, 0.0}, 1e-15);
  expect_vec_near(over_edge.normal, {0, 0, 1}, 1e-15);

  const SurfacePoint on_edge = mesh.closest_point(0, {0.5, 0.0, 0.0});
  EXPECT_EQ(on_edge.distance, 0.0);
  expect_vec_near(on_edge.point, {0.5, 0.0, 0.0}, 0.0);
  EXPECT_DOUBLE_EQ(norm(on_edge.normal), 1.0);

  const SurfacePoint on_vertex = mesh.closest_point(0, {1.0, 0.0, 0.0});
  EXPECT_EQ(on_vertex.distance, 0.0);
  expect_vec_near(on_vertex.normal, {0, 0, 1}, 0.0);

  const SurfacePoint on_hypotenuse = mesh.closest_point(0, {0.25, 0.75, -2.0});
  EXPECT_NEAR(on_hypotenuse.distance, 2.0, 1e-15);
  expect_vec_near(on_hypotenuse.normal, {0, 0, -1}, 1e-15);
}

TEST(FacetMesh, SquareInGeneralPosition) {
  const RigidMotion m;
  const std::vector<Vec3> square{{0, 0, 0}, {2, 0, 0}, {2, 2, 0}, {0, 2, 0}};
  FacetMesh mesh;
  mesh.add_polygon(moved(square, m));
  EXPECT_NEAR(mesh.area(0), 4.0, 1e-14);
  expect_vec_near(mesh.normal(0), m.rotate({0, 0, 1}), 1e-15);
  expect_vec_near(mesh.centroid(0), m({1, 1, 0}), 1e-14);

  struct Case {
    Vec3 p;
    double distance;
    FacetFeature feature;
    Vec3 point;
  };
  const std::array<Case, 5> cases{{
      {{1.5, 0.5, -0.25}, 0.25, FacetFeature::Face, {1.5, 0.5, 0}},
      {{3.0, 1.0, 1.0}, std::sqrt(2.0), FacetFeature::Edge, {2, 1, 0}},
      {{1.0, -3.0, 4.0}, 5.0, FacetFeature::Edge, {1, 0, 0}},
      {{3.0, 3.0, 1.0}, std::sqrt(3.0), FacetFeature::Vertex, {2, 2, 0}},
      {{-1.0, 4.0, -2.0}, 3.0, FacetFeature::Vertex, {0, 2, 0}},
  }};
  for (const Case& c : cases) {
    const SurfacePoint sp = mesh.closest_point(0, m(c.p));
    EXPECT_EQ(sp.feature, c.feature);
    EXPECT_NEAR(sp.distance, c.distance, 1e-14);
    expect_vec_near(sp.point, m(c.point), 1e-14);
  }
}

TEST(FacetMesh, HexagonRegions) {
  FacetMesh mesh;
  mesh.add_polygon(regular_polygon(6, 1.0, 0.5));
  const SurfacePoint face = mesh.closest_point(0, {0.1, -0.2, -1.5});
  EXPECT_EQ(face.feature, FacetFeature::Face);
  EXPECT_NEAR(face.distance, 2.0, 1e-15);

  for (int k = 0; k < 6; ++k) {
    const double a = 2.0 * pi * k / 6.0;
    const SurfacePoint vertex = mesh.closest_point(0, {2.0 * std::cos(a), 2.0 * std::sin(a), 0.5});
    EXPECT_EQ(vertex.feature, FacetFeature::Vertex);
    EXPECT_NEAR(vertex.distance, 1.0, 1e-14);
    const double mid = a + pi / 6.0;
    const SurfacePoint edge =
        mesh.closest_point(0, {2.0 * std::cos(mid), 2.0 * std::sin(mid), 0.5 + 0.3});
    EXPECT_EQ(edge.feature, FacetFeature::Edge);
    const double in_plane = 2.0 - std::sqrt(3.0) / 2.0;
    EXPECT_NEAR(edge.distance, std::hypot(in_plane, 0.3), 1e-14);
  }
}

TEST(FacetMesh, RandomPointsMatchIndependentReference) {
  const RigidMotion m;
  const std::vector<std::vector<Vec3>> shapes{
      moved(unit_triangle, m),
      moved({{0, 0, 0}, {3, 0.5, 0}, {0.2, 0.1, 0}}, m), // a thin, obtuse triangle
      moved({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, m),
      moved(regular_polygon(6, 0.7), m),
      moved(regular_polygon(5, 1.3, 0.2), m),
      moved({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {2, 1, 0}, {0, 1, 0}}, m), // collinear vertices
  };
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  for (std::size_t s = 0; s < shapes.size(); ++s) {
    FacetMesh mesh;
    mesh.add_polygon(shapes[s]);
    for (int trial = 0; trial < 20000; ++trial) {
      // Mix in points exactly in the plane, where the in-plane tests decide everything.
      Vec3 p = shapes[s][0] + Vec3{u(rng), u(rng), u(rng)};
      if (trial % 4 == 0) {
        p -= dot(p - shapes[s][0], mesh.normal(0)) * mesh.normal(0);
      }
      const SurfacePoint sp = mesh.closest_point(0, p);
      ASSERT_NEAR(sp.distance, reference_distance(shapes[s], p), 1e-13) << "shape " << s;
      ASSERT_NEAR(norm(p - sp.point), sp.distance, 1e-13);
      ASSERT_NEAR(norm(sp.normal), 1.0, 1e-14);
      if (sp.distance > 1e-9) {
        ASSERT_NEAR(dot(sp.normal, p - sp.point), sp.distance, 1e-13);
      }
      // The closest point lies on the facet: in its plane and not outside it.
      ASSERT_NEAR(dot(sp.point - shapes[s][0], mesh.normal(0)), 0.0, 1e-13);
      ASSERT_LT(reference_distance(shapes[s], sp.point), 1e-13);
    }
  }
}

TEST(FacetMesh, RejectsInvalidPolygonsNamingTheFacet) {
  const auto contains = [](const std::string& s, const char* what) {
    return s.find(what) != std::string::npos;
  };
  std::string e = add_error({{0, 0, 0}, {1, 0, 0}});
  EXPECT_TRUE(contains(e, "facet 0") && contains(e, "at least 3")) << e;
  e = add_error({{0, 0, 0}, {1, 0, 0}, {0, std::nan(""), 0}});
  EXPECT_TRUE(contains(e, "vertex 2") && contains(e, "not finite")) << e;
  e = add_error({{0, 0, 0}, {1, 0, 0}, {1, 0, 0}});
  EXPECT_TRUE(contains(e, "edge 1") && contains(e, "zero length")) << e;
  e = add_error({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}});
  EXPECT_TRUE(contains(e, "zero area")) << e;
  e = add_error({{0, 0, 0}, {1, 0, 0}, {1, 1, 0.01}, {0, 1, 0}});
  EXPECT_TRUE(contains(e, "not planar")) << e;
  e = add_error({{0, 0, 0}, {2, 0, 0}, {1, 0.5, 0}, {2, 2, 0}, {0, 2, 0}});
  EXPECT_TRUE(contains(e, "not convex at vertex 2")) << e;
  e = add_error({{0, 0, 0}, {2, 0, 0}, {1, 0, 0}, {1, 1, 0}});
  EXPECT_TRUE(contains(e, "folds back")) << e;
  const std::vector<Vec3> p5 = regular_polygon(5, 1.0);
  e = add_error({p5[0], p5[2], p5[4], p5[1], p5[3]});
  EXPECT_TRUE(contains(e, "intersects itself")) << e;

  FacetMesh mesh;
  mesh.add_polygon(unit_triangle);
  try {
    mesh.add_polygon(std::vector<Vec3>{{0, 0, 0}, {1, 1, 1}, {2, 2, 2}});
    FAIL() << "expected an Error";
  } catch (const Error& err) {
    EXPECT_TRUE(contains(err.what(), "facet 1")) << err.what();
  }
  EXPECT_EQ(mesh.size(), 1u);
}

TEST(FacetMesh, BoundsAndMaxDistance) {
  FacetMesh mesh;
  EXPECT_EQ(mesh.max_distance_from({1, 2, 3}), 0.0);
  mesh.add_polygon(unit_triangle);
  mesh.add_polygon(regular_polygon(4, 1.0, 2.0));
  EXPECT_EQ(mesh.size(), 2u);
  EXPECT_EQ(mesh.vertices(1).size(), 4u);
  expect_vec_near(mesh.bounds(1).lo, {-1, -1, 2}, 1e-15);
  expect_vec_near(mesh.bounds(1).hi, {1, 1, 2}, 1e-15);
  expect_vec_near(mesh.bounds().lo, {-1, -1, 0}, 1e-15);
  expect_vec_near(mesh.bounds().hi, {1, 1, 2}, 1e-15);
  expect_vec_near(mesh.centroid(0), {1.0 / 3.0, 1.0 / 3.0, 0.0}, 1e-15);
  EXPECT_NEAR(mesh.max_distance_from({0, 0, 0}), std::sqrt(5.0), 1e-15);
}

/// A soup of random triangles and quads of mixed sizes, some far from each other.
FacetMesh random_mesh(std::mt19937_64& rng, int n) {
  std::uniform_real_distribution<double> pos(-1.0, 1.0);
  std::uniform_real_distribution<double> size(0.01, 0.6);
  FacetMesh mesh;
  while (static_cast<int>(mesh.size()) < n) {
    const Vec3 c{pos(rng), pos(rng), 0.5 * pos(rng)};
    const double s = size(rng);
    const Vec3 a{pos(rng), pos(rng), pos(rng)};
    const Vec3 b{pos(rng), pos(rng), pos(rng)};
    const std::vector<Vec3> tri{c, c + s * a, c + s * b};
    if (FacetMesh::polygon_problem(tri).empty()) {
      mesh.add_polygon(tri);
    }
  }
  return mesh;
}

std::vector<std::uint32_t> brute_force_within(const FacetMesh& mesh, const Vec3& p, double r) {
  std::vector<std::uint32_t> out;
  for (std::size_t f = 0; f < mesh.size(); ++f) {
    if (mesh.closest_point(f, p).distance <= r) {
      out.push_back(static_cast<std::uint32_t>(f));
    }
  }
  return out;
}

void expect_grid_never_misses(const FacetMesh& mesh, const FacetGrid& grid, std::mt19937_64& rng,
                              double r, double spread) {
  std::uniform_real_distribution<double> pos(-spread, spread);
  std::vector<std::uint32_t> found;
  for (int trial = 0; trial < 4000; ++trial) {
    const Vec3 p{pos(rng), pos(rng), pos(rng)};
    found.assign({7u, 7u}); // candidates appends: what was there must stay
    grid.candidates(p, r, found);
    ASSERT_EQ(found[0], 7u);
    ASSERT_EQ(found[1], 7u);
    std::vector<std::uint32_t> appended(found.begin() + 2, found.end());
    std::vector<std::uint32_t> sorted = appended;
    std::sort(sorted.begin(), sorted.end());
    ASSERT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end()) << "duplicate";
    for (const std::uint32_t f : brute_force_within(mesh, p, r)) {
      ASSERT_TRUE(std::binary_search(sorted.begin(), sorted.end(), f))
          << "missed facet " << f << " at distance " << mesh.closest_point(f, p).distance;
    }
  }
}

TEST(FacetGrid, NeverMissesAFacetWithinTheMargin) {
  std::mt19937_64 rng(99);
  const FacetMesh mesh = random_mesh(rng, 300);
  for (const double cell : {0.05, 0.2, 1.0}) {
    FacetGrid grid;
    grid.build(mesh, cell, 0.1);
    expect_grid_never_misses(mesh, grid, rng, 0.1, 1.5);
    expect_grid_never_misses(mesh, grid, rng, 0.03, 1.5);
  }
}

TEST(FacetGrid, NeverMissesBeyondTheMarginEither) {
  std::mt19937_64 rng(7);
  const FacetMesh mesh = random_mesh(rng, 200);
  FacetGrid grid;
  grid.build(mesh, 0.1, 0.02);
  expect_grid_never_misses(mesh, grid, rng, 0.25, 1.5);
}

TEST(FacetGrid, DrumMeshPointsOnTheWalls) {
  const FacetMesh drum = make_drum_mesh(0.2, 0.1, 24);
  FacetGrid grid;
  grid.build(drum, 0.01, 0.005);
  std::mt19937_64 rng(3);
  expect_grid_never_misses(drum, grid, rng, 0.005, 0.11);
  // Points on the facets themselves: every facet is a candidate at its own vertices.
  std::vector<std::uint32_t> found;
  for (std::size_t f = 0; f < drum.size(); ++f) {
    for (const Vec3& v : drum.vertices(f)) {
      found.clear();
      grid.candidates(v, 0.0, found);
      EXPECT_NE(std::find(found.begin(), found.end(), f), found.end());
    }
  }
}

TEST(FacetGrid, FarPointsAndEmptyGridsFindNothing) {
  std::vector<std::uint32_t> found;
  FacetGrid unbuilt;
  unbuilt.candidates({0, 0, 0}, 1.0, found);
  EXPECT_TRUE(found.empty());

  FacetMesh mesh;
  mesh.add_polygon(unit_triangle);
  FacetGrid grid;
  grid.build(mesh, 0.1, 0.05);
  grid.candidates({5, 5, 5}, 0.05, found);
  EXPECT_TRUE(found.empty());
  grid.candidates({std::nan(""), 0, 0}, 0.05, found);
  EXPECT_TRUE(found.empty());
  grid.candidates({0.3, 0.3, 0.04}, 0.05, found);
  EXPECT_EQ(found, std::vector<std::uint32_t>{0});
}

TEST(FacetGrid, LimitsTheCellCountAndChecksArguments) {
  const FacetMesh drum = make_drum_mesh(1.0, 1.0, 16);
  FacetGrid grid;
  grid.build(drum, 1e-6, 0.01);
  const auto n = grid.cell_counts();
  EXPECT_LE(n[0] * n[1] * n[2], FacetGrid::max_cells);
  EXPECT_GT(grid.cell_size(), 1e-6);
  std::mt19937_64 rng(5);
  expect_grid_never_misses(drum, grid, rng, 0.01, 0.6);

  EXPECT_THROW(grid.build(drum, 0.0, 0.01), Error);
  EXPECT_THROW(grid.build(drum, 0.1, -0.01), Error);
  EXPECT_THROW(grid.build(drum, std::nan(""), 0.01), Error);
}

} // namespace
} // namespace granudrum
