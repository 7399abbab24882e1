// The area of a thin circular segment without the cancellation of acos(1 - s) - (1 - s) sqrt(...):
// the drum's fill level and bed measures use it where the segment is a sliver of the circle.
#pragma once

#include <cmath>

namespace granudrum {

/// Below this fill level s = h/R the segment's area ratio is taken from its series: there
/// acos(1 - s) and (1 - s) sqrt(s (2 - s)) agree in more and more leading digits (at s = 1e-9 the
/// difference of the two is all round-off), while above it the two forms differ by round-off only.
inline constexpr double thin_segment_limit = 0.03;

/// A(s) / R^2 of the segment of height h = s R: with the central angle x = 4 asin(sqrt(s/2)),
/// A / R^2 = (x - sin x) / 2, summed as x^3/12 (1 - x^2/20 (1 - x^2/42 (1 - ...))), exact to
/// round-off for the x < 0.7 of s < thin_segment_limit.
inline double thin_segment_area_ratio(double s) {
  const double x = 4.0 * std::asin(std::sqrt(0.5 * s));
  const double x2 = x * x;
  double series = 1.0;
  for (int n = 8; n >= 2; --n) // the terms x^{2n-2} / ((2n)(2n+1)) nested, innermost first
    series = 1.0 - x2 / (2.0 * n * (2.0 * n + 1.0)) * series;
  return x2 * x / 12.0 * series;
}

} // namespace granudrum
