// FacetMesh: validation of convex planar facets, their precomputed edge frames and the exact
// closest-point query.
#include "granudrum/walls/facet_mesh.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace granudrum {

namespace {

std::size_t next_index(std::size_t k, std::size_t n) {
  return k + 1 == n ? 0 : k + 1;
}

/// Twice the vector area of a polygon (Newell's method), measured from vertex 0 so that the sum
/// keeps its precision for facets far from the origin.
Vec3 twice_vector_area(std::span<const Vec3> v) {
  Vec3 sum;
  for (std::size_t k = 1; k + 1 < v.size(); ++k) {
    sum += cross(v[k] - v[0], v[k + 1] - v[0]);
  }
  return sum;
}

FacetMesh::Box box_of(std::span<const Vec3> v) {
  FacetMesh::Box b{v[0], v[0]};
  for (const Vec3& p : v) {
    b.lo = {std::min(b.lo.x, p.x), std::min(b.lo.y, p.y), std::min(b.lo.z, p.z)};
    b.hi = {std::max(b.hi.x, p.x), std::max(b.hi.y, p.y), std::max(b.hi.z, p.z)};
  }
  return b;
}

double largest_extent(const FacetMesh::Box& b) {
  return std::max({b.hi.x - b.lo.x, b.hi.y - b.lo.y, b.hi.z - b.lo.z});
}

} // namespace

std::string FacetMesh::polygon_problem(std::span<const Vec3> v) {
  const std::size_t n = v.size();
  if (n < 3) {
    return fmt::format("it has {} vertices; a facet needs at least 3", n);
  }
  for (std::size_t k = 0; k < n; ++k) {
    if (!is_finite(v[k])) {
      return fmt::format("vertex {} = ({}, {}, {}) is not finite", k, v[k].x, v[k].y, v[k].z);
    }
  }
  // Every tolerance is relative to the polygon's own size, so the checks do not depend on units.
  const double size = largest_extent(box_of(v));
  for (std::size_t k = 0; k < n; ++k) {
    if (!(norm(v[next_index(k, n)] - v[k]) > degeneracy_tolerance * size)) {
      return fmt::format("edge {} (vertex {} to vertex {}) has zero length: the vertices coincide",
                         k, k, next_index(k, n));
    }
  }
  const Vec3 area2 = twice_vector_area(v);
  const double area2_norm = norm(area2);
  if (!(area2_norm > degeneracy_tolerance * size * size)) {
    return "it has zero area: its vertices are collinear";
  }
  const Vec3 normal = area2 / area2_norm;
  const double plane_tolerance = planarity_tolerance * size;
  for (std::size_t k = 1; k < n; ++k) {
    const double off = std::abs(dot(v[k] - v[0], normal));
    if (off > plane_tolerance) {
      return fmt::format("vertex {} lies {:.3g} off the plane of the polygon (tolerance {:.3g}): "
                         "it is not planar; split it into planar polygons",
                         k, off, plane_tolerance);
    }
  }
  // Convex and simple <=> every turn lies in [0, pi) and the turns add up to one full turn; a
  // star polygon turns the same way at every vertex but winds around more than once.
  double turning = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const Vec3 in = v[k] - v[k == 0 ? n - 1 : k - 1];
    const Vec3 out = v[next_index(k, n)] - v[k];
    const double s = dot(cross(in, out), normal);
    const double c = dot(in, out);
    const double sin_turn = s / (norm(in) * norm(out));
    if (sin_turn < -convexity_tolerance) {
      return fmt::format("it is not convex at vertex {} (a reflex corner); split it into convex "
                         "polygons",
                         k);
    }
    if (sin_turn <= convexity_tolerance && c < 0.0) {
      return fmt::format("it folds back on itself at vertex {}", k);
    }
    turning += std::atan2(s, c);
  }
  if (std::abs(turning - 2.0 * pi) > pi) {
    return fmt::format("its boundary winds {} times around its interior: it intersects itself",
                       std::lround(turning / (2.0 * pi)));
  }
  return {};
}

std::size_t FacetMesh::add_polygon(std::span<const Vec3> v) {
  if (std::string why = polygon_problem(v); !why.empty()) {
    throw Error(fmt::format("facet {}: {}", facets_.size(), why));
  }
  constexpr std::size_t max_index = std::numeric_limits<std::uint32_t>::max();
  if (vertices_.size() + v.size() > max_index || facets_.size() >= max_index) {
    throw Error(fmt::format("facet {}: the mesh would exceed {} vertices or facets", facets_.size(),
                            max_index));
  }
  const std::size_t n = v.size();
  const Vec3 area2 = twice_vector_area(v);
  const double area2_norm = norm(area2);
  const Vec3 normal = area2 / area2_norm;
  const Box box = box_of(v);
  facets_.push_back({static_cast<std::uint32_t>(vertices_.size()), static_cast<std::uint32_t>(n),
                     normal, 0.5 * area2_norm, box, Vec3{}, 0.0});
  for (std::size_t k = 0; k < n; ++k) {
    const Vec3 e = v[next_index(k, n)] - v[k];
    const double length = norm(e);
    const Vec3 direction = e / length;
    // cross(normal, direction) is exactly in the plane and, for a counter-clockwise winding about
    // the normal, points into the polygon.
    const Vec3 inward = cross(normal, direction);
    vertices_.push_back(v[k]);
    edges_.push_back({direction, inward / norm(inward), length});
  }
  {
    // The inscribed disc about the centroid: its radius is the distance to the nearest edge line,
    // shrunk slightly so that round-off never calls a point outside the polygon a face point.
    Facet& f = facets_.back();
    f.centre = centroid(facets_.size() - 1);
    double r = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < n; ++k) {
      r = std::min(r, dot(f.centre - vertices_[f.first + k], edges_[f.first + k].inward));
    }
    r *= 1.0 - 1e-9;
    f.inner_radius2 = r > 0.0 ? r * r : 0.0;
  }
  bounds_.lo = {std::min(bounds_.lo.x, box.lo.x), std::min(bounds_.lo.y, box.lo.y),
                std::min(bounds_.lo.z, box.lo.z)};
  bounds_.hi = {std::max(bounds_.hi.x, box.hi.x), std::max(bounds_.hi.y, box.hi.y),
                std::max(bounds_.hi.z, box.hi.z)};
  return facets_.size() - 1;
}

void FacetMesh::reserve(std::size_t facets, std::size_t vertices) {
  facets_.reserve(facets);
  vertices_.reserve(vertices);
  edges_.reserve(vertices);
}

Vec3 FacetMesh::centroid(std::size_t facet) const {
  const std::span<const Vec3> v = vertices(facet);
  const Vec3& n = facets_[facet].normal;
  // Fan of triangles from vertex 0, each weighted by its (positive, by convexity) area.
  Vec3 weighted;
  double total = 0.0;
  for (std::size_t k = 1; k + 1 < v.size(); ++k) {
    const double a = dot(cross(v[k] - v[0], v[k + 1] - v[0]), n);
    weighted += a * (v[0] + v[k] + v[k + 1]) / 3.0;
    total += a;
  }
  return weighted / total;
}

double FacetMesh::max_distance_from(const Vec3& point) const {
  double d2 = 0.0;
  for (const Vec3& v : vertices_) {
    d2 = std::max(d2, norm2(v - point));
  }
  return std::sqrt(d2);
}

SurfacePoint FacetMesh::closest_point(std::size_t facet, const Vec3& p) const {
  const Facet& f = facets_[facet];
  const Vec3* v = vertices_.data() + f.first;
  const Edge* e = edges_.data() + f.first;
  const std::uint32_t n = f.count;
  const double height = dot(p - v[0], f.normal);
  const Vec3 side_normal = height >= 0.0 ? f.normal : -f.normal;
  if (norm2(p - f.centre) - height * height <= f.inner_radius2) {
    return {p - height * f.normal, side_normal, std::abs(height), FacetFeature::Face};
  }

  // If p lies inside every edge's half-plane its projection is inside the polygon. Otherwise, by
  // convexity, the closest point lies on an edge whose half-plane excludes p, so only those edges
  // are measured: this is the exact answer, not an approximation.
  double best_d2 = std::numeric_limits<double>::infinity();
  Vec3 best_point = p;
  FacetFeature feature = FacetFeature::Face;
  for (std::uint32_t k = 0; k < n; ++k) {
    const Vec3 rel = p - v[k];
    if (dot(rel, e[k].inward) >= 0.0) {
      continue;
    }
    const double t = dot(rel, e[k].direction);
    Vec3 c = v[k];
    FacetFeature on = FacetFeature::Vertex;
    if (t >= e[k].length) {
      c = v[k + 1 == n ? 0 : k + 1];
    } else if (t > 0.0) {
      c += t * e[k].direction;
      on = FacetFeature::Edge;
    }
    const double d2 = norm2(p - c);
    if (d2 < best_d2) {
      best_d2 = d2;
      best_point = c;
      feature = on;
    }
  }
  if (feature == FacetFeature::Face) {
    return {p - height * f.normal, side_normal, std::abs(height), FacetFeature::Face};
  }
  const double distance = std::sqrt(best_d2);
  // On the boundary itself (p - point = 0) the direction is undefined; the facet normal on p's
  // side is the continuous choice from the face region.
  const Vec3 normal =
      distance > std::numeric_limits<double>::min() ? (p - best_point) / distance : side_normal;
  return {best_point, normal, distance, feature};
}

} // namespace granudrum
