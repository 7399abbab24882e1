// FacetMesh: a rigid wall made of convex planar polygons, stored flat, with the exact
// closest-point query that the sphere-facet contact runs in its hot loop (docs/study.md §5).
#pragma once

#include "granudrum/core/vec3.hpp"

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

namespace granudrum {

/// Which part of a facet a closest point lies on; the contact needs it to treat a particle that
/// touches two facets along their shared edge once, not twice.
enum class FacetFeature : std::uint8_t { Face, Edge, Vertex };

/// The point of a facet closest to a query point p.
struct SurfacePoint {
  Vec3 point;  ///< closest point on the facet (m)
  Vec3 normal; ///< unit vector from `point` toward p; the oriented facet normal when p lies on it
  double distance; ///< |p - point| (m)
  FacetFeature feature;
};

class FacetMesh {
public:
  /// Axis-aligned box (m).
  struct Box {
    Vec3 lo;
    Vec3 hi;
  };

  /// Relative tolerances of the facet checks, as fractions of the polygon's size.
  static constexpr double planarity_tolerance = 1e-8;
  static constexpr double convexity_tolerance = 1e-9; ///< on sin(turn angle) at a vertex
  static constexpr double degeneracy_tolerance = 1e-12;

  /// Adds one convex planar polygon; its normal follows the vertex winding (right-hand rule).
  /// Consecutive collinear vertices are allowed. Returns the facet index (facets are numbered in
  /// the order they are added). Throws Error naming the facet and the problem when the polygon
  /// has fewer than 3 vertices, a non-finite vertex, coincident vertices, zero area, a vertex off
  /// its plane, a reflex or folded-back vertex, or a self-intersecting boundary.
  std::size_t add_polygon(std::span<const Vec3> vertices);

  /// What makes `vertices` an invalid facet, or an empty string when it is valid.
  static std::string polygon_problem(std::span<const Vec3> vertices);

  void reserve(std::size_t facets, std::size_t vertices);

  std::size_t size() const { return facets_.size(); }
  bool empty() const { return facets_.empty(); }
  std::size_t vertex_count() const { return vertices_.size(); }

  std::span<const Vec3> vertices(std::size_t facet) const {
    const Facet& f = facets_[facet];
    return {vertices_.data() + f.first, f.count};
  }
  /// Unit normal from the vertex winding (counter-clockwise seen from the side it points to).
  const Vec3& normal(std::size_t facet) const { return facets_[facet].normal; }
  double area(std::size_t facet) const { return facets_[facet].area; }
  /// Area-weighted centroid of the polygon (m).
  Vec3 centroid(std::size_t facet) const;
  const Box& bounds(std::size_t facet) const { return facets_[facet].bounds; }
  /// Box around every facet; lo = +inf and hi = -inf while the mesh is empty.
  const Box& bounds() const { return bounds_; }

  /// Largest distance from `point` to any point of the mesh (a vertex, since facets are
  /// convex); 0 for an empty mesh.
  double max_distance_from(const Vec3& point) const;

  /// Exact (to round-off) closest point of the facet to p, without allocating. Precondition:
  /// facet < size().
  SurfacePoint closest_point(std::size_t facet, const Vec3& p) const;
  /// The closest point when it may lie within `reach` of p; otherwise (p is at least `reach`
  /// from the facet's plane, hence from the facet) only a lower bound: distance = the plane
  /// distance, which is >= reach. The contact loop's cheap rejection of far facets.
  /// Inline: the contact loop calls it for every wall slot at every step, and a call returning
  /// the point through the stack stalled on the copy that followed it.
  SurfacePoint closest_point_within(std::size_t facet, const Vec3& p, double reach) const {
    const Facet& f = facets_[facet];
    const double height = dot(p - vertices_[f.first], f.normal);
    if (std::abs(height) >= reach)
      return {p, height >= 0.0 ? f.normal : -f.normal, std::abs(height), FacetFeature::Face};
    return closest_point(facet, p);
  }

private:
  struct Facet {
    std::uint32_t first; ///< offset of the first vertex in vertices_ and edges_
    std::uint32_t count;
    Vec3 normal;
    double area;
    Box bounds;
    /// A point of the facet and the radius of a disc about it inside the polygon: a query whose
    /// projection falls in that disc is a face contact without testing the edges (big end caps).
    Vec3 centre;
    double inner_radius2;
  };
  /// Edge k of a facet runs from vertex k to vertex k+1 (wrapping); aligned with vertices_.
  struct Edge {
    Vec3 direction; ///< unit
    Vec3 inward;    ///< unit, in the facet plane, perpendicular to the edge, toward the interior
    double length;
  };

  std::vector<Vec3> vertices_;
  std::vector<Edge> edges_;
  std::vector<Facet> facets_;
  Box bounds_{{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
               std::numeric_limits<double>::infinity()},
              {-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
               -std::numeric_limits<double>::infinity()}};
};

} // namespace granudrum
