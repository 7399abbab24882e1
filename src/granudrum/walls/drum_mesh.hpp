// The study's drum as a FacetMesh: a polygonal cylinder of flat facets closed by two end caps
// (docs/study.md §5).
#pragma once

#include "granudrum/walls/facet_mesh.hpp"

namespace granudrum {

/// Largest n_facets make_drum_mesh accepts; each end cap is one n-gon, whose closest-point
/// query costs O(n_facets).
inline constexpr int max_drum_facets = 100'000;

/// A drum with its axis along z from z = 0 to z = length_m, centred on x = y = 0. Facets
/// 0 .. n_facets-1 are the rectangular side facets, facet k spanning the angles 2 pi k / n to
/// 2 pi (k+1) / n, with their vertices on the circle of radius R = diameter_m / 2; then, when
/// end_caps is true, facet n_facets is the cap at z = 0 and facet n_facets + 1 the cap at
/// z = length_m, each one convex n-gon. Every normal points into the drum. Throws Error naming
/// the parameter and its allowed range when an argument is out of range.
FacetMesh make_drum_mesh(double diameter_m, double length_m, int n_facets, bool end_caps = true);

/// Distance from the axis to the middle of each flat side facet, R cos(pi / n): the radius of
/// the largest cylinder that fits inside the drum. Same checks as make_drum_mesh.
double drum_inscribed_radius(double diameter_m, int n_facets);

} // namespace granudrum
