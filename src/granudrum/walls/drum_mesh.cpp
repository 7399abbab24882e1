// make_drum_mesh: the vertices of the polygonal drum and its facets, wound to face inward.
#include "granudrum/walls/drum_mesh.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <vector>

namespace granudrum {

namespace {

void check_diameter(double diameter_m) {
  if (!(diameter_m > 0.0 && std::isfinite(diameter_m))) {
    throw Error(fmt::format("drum diameter_m = {} is out of range: it must be positive and "
                            "finite (m)",
                            diameter_m));
  }
}

void check_facet_count(int n_facets) {
  if (n_facets < 3 || n_facets > max_drum_facets) {
    throw Error(fmt::format("drum n_facets = {} is out of range: it must be an integer in [3, {}]",
                            n_facets, max_drum_facets));
  }
}

} // namespace

FacetMesh make_drum_mesh(double diameter_m, double length_m, int n_facets, bool end_caps) {
  check_diameter(diameter_m);
  if (!(length_m > 0.0 && std::isfinite(length_m))) {
    throw Error(fmt::format("drum length_m = {} is out of range: it must be positive and finite "
                            "(m)",
                            length_m));
  }
  check_facet_count(n_facets);
  const auto n = static_cast<std::size_t>(n_facets);
  const double radius = 0.5 * diameter_m;
  // The vertices lie on the circle of radius R, so the flat facets sit inside it: their
  // inscribed radius is R cos(pi / n). Each vertex is computed once and shared by its facets, so
  // neighbouring facets meet exactly.
  std::vector<Vec3> ring(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double angle = 2.0 * pi * static_cast<double>(k) / static_cast<double>(n);
    ring[k] = {radius * std::cos(angle), radius * std::sin(angle), 0.0};
  }
  const Vec3 up{0.0, 0.0, length_m};
  FacetMesh mesh;
  mesh.reserve(n + 2, 4 * n + 2 * n);
  for (std::size_t k = 0; k < n; ++k) {
    const Vec3& a = ring[k];
    const Vec3& b = ring[k + 1 == n ? 0 : k + 1];
    // Counter-clockwise seen from the axis, so the normal points inward.
    const std::array<Vec3, 4> side{a, a + up, b + up, b};
    mesh.add_polygon(side);
  }
  if (end_caps) {
    // Increasing angle winds counter-clockwise about +z: inward for the cap at z = 0.
    mesh.add_polygon(ring);
    std::vector<Vec3> top(ring.rbegin(), ring.rend());
    for (Vec3& v : top) {
      v += up;
    }
    mesh.add_polygon(top);
  }
  return mesh;
}

double drum_inscribed_radius(double diameter_m, int n_facets) {
  check_diameter(diameter_m);
  check_facet_count(n_facets);
  return 0.5 * diameter_m * std::cos(pi / static_cast<double>(n_facets));
}

} // namespace granudrum
