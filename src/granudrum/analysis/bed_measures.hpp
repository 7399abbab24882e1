// Measures of a drum bed in its cross-section: free-surface angle beta, fill level
// s_f = 2h/d_c and packing fraction (docs/study.md §5, issue 3). The drum axis is the z axis.
#pragma once

#include "granudrum/core/vec3.hpp"

#include <span>

namespace granudrum {

/// Free-surface angle beta (rad) from the centroid of the bed's solid volume in the
/// cross-section: for a flat free surface the centroid of a circular segment lies on the
/// perpendicular to the chord through the axis, so the centroid's angle from the downward
/// vertical is the surface's angle from the horizontal. Uses every particle, so it is robust to
/// saltating particles and surface noise; for an S-shaped surface it is the mean inclination.
/// Positive when the surface rises toward +x (a drum turning counter-clockwise about +z).
/// `down` is the unit gravity direction, perpendicular to the axis.
double free_surface_angle(std::span<const Vec3> positions, std::span<const double> radii,
                          const Vec3& down = {0.0, -1.0, 0.0});

/// Mean particle speed (m/s): the average of |v| over the particles (0 for none).
double mean_speed(std::span<const Vec3> velocities);

/// Height h (m) of the free surface above the drum's lowest point (y = -R) at rest: the height
/// where the solid fraction of the central column |x| < R/2 falls to half its bulk value. The
/// profile splits each sphere's volume exactly among thin height bins, so h is free of the
/// one-particle bias of 'highest particle' estimates.
double bed_height(std::span<const Vec3> positions, std::span<const double> radii,
                  double drum_radius);

/// Fill level s_f = 2 h / d_c.
inline double fill_level(double bed_height_m, double drum_diameter_m) {
  return 2.0 * bed_height_m / drum_diameter_m;
}

/// Solid fraction inside the bed, away from the walls and the surface by `margin` (m): the
/// volume of the particles whose centres lie in that core region divided by its volume.
double packing_fraction(std::span<const Vec3> positions, std::span<const double> radii,
                        double drum_radius, double drum_length, double bed_height_m, double margin);

/// Area of the circular segment of height h in a circle of radius R (m^2).
double circular_segment_area(double radius, double height);
/// Height of the circular segment of radius R with the given area (inverse of the above).
double circular_segment_height(double radius, double area);

} // namespace granudrum
