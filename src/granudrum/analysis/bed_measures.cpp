// Bed measures in the drum cross-section.
#include "granudrum/analysis/bed_measures.hpp"

#include "granudrum/core/circular_segment.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace granudrum {

double mean_speed(std::span<const Vec3> velocities) {
  double speed = 0.0;
  for (const Vec3& v : velocities)
    speed += norm(v);
  return speed / static_cast<double>(std::max<std::size_t>(1, velocities.size()));
}

double free_surface_angle(std::span<const Vec3> positions, std::span<const double> radii,
                          const Vec3& down) {
  Vec3 centroid{};
  double volume = 0.0;
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const double v = radii[i] * radii[i] * radii[i]; // weight by volume (the 4/3 pi cancels)
    centroid += positions[i] * v;
    volume += v;
  }
  if (!(volume > 0.0))
    return 0.0;
  centroid = centroid / volume;
  // In-plane frame: 'down' and 'side' = axis x down, i.e. +x for down = -y and axis z.
  const Vec3 axis{0.0, 0.0, 1.0};
  const Vec3 side = cross(down, axis) * -1.0;
  const double along_down = dot(centroid, down);
  const double along_side = dot(centroid, side);
  return std::atan2(along_side, along_down);
}

double bed_height(std::span<const Vec3> positions, std::span<const double> radii,
                  double drum_radius) {
  if (positions.empty())
    return 0.0;
  double r_min = radii[0], r_max = radii[0], z_lo = positions[0].z, z_hi = positions[0].z;
  for (std::size_t i = 0; i < positions.size(); ++i) {
    r_min = std::min(r_min, radii[i]);
    r_max = std::max(r_max, radii[i]);
    z_lo = std::min(z_lo, positions[i].z - radii[i]);
    z_hi = std::max(z_hi, positions[i].z + radii[i]);
  }
  // Solid-fraction profile phi(y) of the central column |x| < R/2, each sphere's volume split
  // exactly among the height bins it crosses (slice volume pi (r^2 t - t^3/3) between limits).
  const double R = drum_radius;
  const double bin = 0.25 * r_min;
  const auto nbins = static_cast<std::size_t>(std::ceil(2.0 * R / bin)) + 1;
  std::vector<double> solid(nbins, 0.0);
  const auto cap = [](double r, double t) {
    return pi * (r * r * t - t * t * t / 3.0);
  }; // t in [-r, r]
  for (std::size_t i = 0; i < positions.size(); ++i) {
    if (std::abs(positions[i].x) >= 0.5 * R)
      continue;
    const double r = radii[i], yc = positions[i].y;
    const auto b0 = static_cast<std::size_t>(
        std::clamp((yc - r + R) / bin, 0.0, static_cast<double>(nbins - 1)));
    const auto b1 = static_cast<std::size_t>(
        std::clamp((yc + r + R) / bin, 0.0, static_cast<double>(nbins - 1)));
    for (std::size_t b = b0; b <= b1; ++b) {
      const double lo = std::clamp(-R + static_cast<double>(b) * bin - yc, -r, r);
      const double hi = std::clamp(-R + static_cast<double>(b + 1) * bin - yc, -r, r);
      solid[b] += cap(r, hi) - cap(r, lo);
    }
  }
  const double length = std::max(z_hi - z_lo, 2.0 * r_max);
  std::vector<double> phi(nbins, 0.0);
  for (std::size_t b = 0; b < nbins; ++b) {
    const double y = -R + (static_cast<double>(b) + 0.5) * bin;
    const double half_width = std::min(0.5 * R, std::sqrt(std::max(0.0, R * R - y * y)));
    if (half_width > 0.0)
      phi[b] = solid[b] / (bin * 2.0 * half_width * length);
  }
  // Bulk value: the mean over the middle of the bed, between the lowest layers (wall ordering)
  // and the surface; the surface is where phi falls below half of it (scanning down from the top).
  std::size_t top = nbins - 1;
  while (top > 0 && phi[top] <= 0.0)
    --top;
  const auto first = static_cast<std::size_t>(std::ceil(2.0 * r_max / bin));
  if (top <= first + 1)
    return static_cast<double>(top + 1) * bin;
  double sum = 0.0;
  std::size_t count = 0;
  for (std::size_t b = first; b <= first + (top - first) / 2; ++b, ++count)
    sum += phi[b];
  const double half_bulk = 0.5 * sum / static_cast<double>(count);
  std::size_t b = top;
  while (b > first && phi[b] < half_bulk)
    --b;
  if (b == top)
    return static_cast<double>(top + 1) * bin;
  // Interpolate the crossing between bin b (>= half) and b + 1 (< half).
  const double frac = (phi[b] - half_bulk) / std::max(1e-300, phi[b] - phi[b + 1]);
  return (static_cast<double>(b) + 0.5 + frac) * bin;
}

double circular_segment_area(double radius, double height) {
  const double h = std::clamp(height, 0.0, 2.0 * radius);
  if (h < thin_segment_limit * radius)
    return radius * radius * thin_segment_area_ratio(h / radius);
  const double c = 1.0 - h / radius;
  return radius * radius * std::acos(c) -
         (radius - h) * std::sqrt(std::max(0.0, 2.0 * radius * h - h * h));
}

double circular_segment_height(double radius, double area) {
  const double full = pi * radius * radius;
  if (!(area >= 0.0) || area > full)
    throw Error("circular segment area out of range");
  double lo = 0.0, hi = 2.0 * radius;
  for (int k = 0; k < 100; ++k) {
    const double mid = 0.5 * (lo + hi);
    (circular_segment_area(radius, mid) < area ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double packing_fraction(std::span<const Vec3> positions, std::span<const double> radii,
                        double drum_radius, double drum_length, double bed_height_m,
                        double margin) {
  const double core_radius = drum_radius - margin;
  const double surface_y = bed_height_m - drum_radius - margin; // core top, in drum coordinates
  const double core_height = surface_y + core_radius;           // from the core's lowest point
  const double core_length = drum_length - 2.0 * margin;
  if (core_radius <= 0.0 || core_height <= 0.0 || core_length <= 0.0) {
    throw Error("packing fraction: the bed is too small for the margin; use a smaller margin");
  }
  double solid = 0.0;
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const Vec3& p = positions[i];
    if (p.z < margin || p.z > drum_length - margin || p.y > surface_y)
      continue;
    if (p.x * p.x + p.y * p.y > core_radius * core_radius)
      continue;
    solid += 4.0 / 3.0 * pi * radii[i] * radii[i] * radii[i];
  }
  return solid / (circular_segment_area(core_radius, core_height) * core_length);
}

} // namespace granudrum
