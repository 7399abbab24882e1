// SlabDecomposition: count-balanced cuts (exact from positions, interpolated from a histogram),
// owner and halo look-ups, the imbalance figure.
#include "granudrum/parallel/slab_decomposition.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/neighbor/verlet_list.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <numeric>

namespace granudrum {

namespace {

constexpr double infinity = std::numeric_limits<double>::infinity();

void check_settings(const SlabSettings& s) {
  if (s.ranks < 1)
    throw Error(fmt::format("slab decomposition: {} ranks (need at least 1)", s.ranks));
  if (!std::isfinite(s.halo_width_m) || s.halo_width_m < 0.0) {
    throw Error(
        fmt::format("slab decomposition: halo width {} m must be finite and >= 0", s.halo_width_m));
  }
  if (!std::isfinite(s.min_slab_width_m) || s.min_slab_width_m < 0.0) {
    throw Error(fmt::format("slab decomposition: minimum slab width {} m must be finite and >= 0",
                            s.min_slab_width_m));
  }
  if (!std::isfinite(s.rebalance_threshold) || s.rebalance_threshold < 1.0) {
    throw Error(fmt::format("slab decomposition: rebalance threshold {} must be finite and >= 1 "
                            "(max count / mean count)",
                            s.rebalance_threshold));
  }
  const auto axis = static_cast<unsigned>(s.axis);
  if (axis > 2)
    throw Error(fmt::format("slab decomposition: axis {} is not x, y or z", axis));
}

} // namespace

double halo_width_for(double max_radius_m, const NeighborRange& range) {
  return 2.0 * max_radius_m + range.skin + range.wet_range;
}

AxisHistogram::AxisHistogram(double lo, double hi, std::size_t bins) : lo_m(lo), hi_m(hi) {
  if (!std::isfinite(lo) || !std::isfinite(hi) || lo > hi || bins == 0) {
    throw Error(fmt::format("axis histogram: need finite lo <= hi and at least one bin (lo {} m, "
                            "hi {} m, {} bins)",
                            lo, hi, bins));
  }
  weight.assign(bins, 0.0);
}

void AxisHistogram::add(std::span<const Vec3> positions, SlabAxis axis,
                        std::span<const double> weights) {
  if (!weights.empty() && weights.size() != positions.size()) {
    throw Error("axis histogram: one weight per position needed");
  }
  const double bins = static_cast<double>(weight.size());
  const double scale = hi_m > lo_m ? bins / (hi_m - lo_m) : 0.0;
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const double x = axis_coordinate(positions[i], axis);
    const double b = std::clamp((x - lo_m) * scale, 0.0, bins - 1.0); // NaN -> 0.0 below
    weight[std::isnan(b) ? 0 : static_cast<std::size_t>(b)] += weights.empty() ? 1.0 : weights[i];
  }
}

SlabDecomposition SlabDecomposition::uniform(const SlabSettings& settings, double lo_m,
                                             double hi_m) {
  check_settings(settings);
  if (!std::isfinite(lo_m) || !std::isfinite(hi_m) || lo_m > hi_m) {
    throw Error(
        fmt::format("slab decomposition: need finite lo <= hi (lo {} m, hi {} m)", lo_m, hi_m));
  }
  std::vector<double> cuts(static_cast<std::size_t>(settings.ranks - 1));
  for (std::size_t k = 0; k < cuts.size(); ++k) {
    cuts[k] = lo_m + (hi_m - lo_m) * static_cast<double>(k + 1) / settings.ranks;
  }
  SlabDecomposition d(settings);
  d.cuts_ = std::move(cuts);
  d.spread_cuts();
  return d;
}

SlabDecomposition::SlabDecomposition(const SlabSettings& settings) : settings_(settings) {
  check_settings(settings_);
}

SlabDecomposition::SlabDecomposition(const SlabSettings& settings, std::vector<double> cuts_m)
    : SlabDecomposition(settings) {
  set_cuts(std::move(cuts_m));
}

void SlabDecomposition::check_cuts(std::span<const double> cuts) const {
  if (cuts.size() != static_cast<std::size_t>(settings_.ranks - 1)) {
    throw Error(fmt::format("slab decomposition: {} cuts given for {} ranks (need {})", cuts.size(),
                            settings_.ranks, settings_.ranks - 1));
  }
  for (std::size_t k = 0; k < cuts.size(); ++k) {
    if (!std::isfinite(cuts[k]))
      throw Error(fmt::format("slab decomposition: cut {} is not finite", k));
    if (k > 0 && cuts[k] - cuts[k - 1] < settings_.min_cut_spacing_m()) {
      throw Error(fmt::format("slab decomposition: cuts {} and {} ({} m, {} m) are closer than the "
                              "halo width or minimum slab width {} m: a rank would need ghosts "
                              "from beyond its neighbours (use fewer ranks)",
                              k - 1, k, cuts[k - 1], cuts[k], settings_.min_cut_spacing_m()));
    }
  }
}

void SlabDecomposition::set_cuts(std::vector<double> cuts_m) {
  check_cuts(cuts_m);
  cuts_ = std::move(cuts_m);
}

void SlabDecomposition::spread_cuts() {
  const double spacing = settings_.min_cut_spacing_m();
  for (std::size_t k = 1; k < cuts_.size(); ++k) {
    cuts_[k] = std::max(cuts_[k], cuts_[k - 1] + spacing);
    // The sum rounds: step up until the spacing as computed is the minimum.
    while (cuts_[k] - cuts_[k - 1] < spacing)
      cuts_[k] = std::nextafter(cuts_[k], infinity);
  }
}

void SlabDecomposition::balance(std::span<const Vec3> positions, std::span<const double> weights) {
  if (!weights.empty() && weights.size() != positions.size()) {
    throw Error("slab decomposition: one weight per position needed");
  }
  if (cuts_.empty() || positions.empty())
    return;
  std::vector<std::size_t> order(positions.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::vector<double> x(positions.size());
  for (std::size_t i = 0; i < positions.size(); ++i) {
    x[i] = axis_coordinate(positions[i], settings_.axis);
    if (!std::isfinite(x[i])) {
      throw Error(fmt::format("slab decomposition: position {} is not finite", i));
    }
  }
  std::sort(order.begin(), order.end(),
            [&x](std::size_t a, std::size_t b) { return x[a] < x[b] || (x[a] == x[b] && a < b); });
  // cumulative[m] = weight of the m lowest coordinates.
  std::vector<double> cumulative(positions.size() + 1, 0.0);
  for (std::size_t m = 0; m < order.size(); ++m) {
    const double w = weights.empty() ? 1.0 : weights[order[m]];
    if (!std::isfinite(w) || w < 0.0)
      throw Error("slab decomposition: weights must be finite and >= 0");
    cumulative[m + 1] = cumulative[m] + w;
  }
  const double total = cumulative.back();
  if (!(total > 0.0))
    return;
  std::vector<double> cuts(cuts_.size());
  for (std::size_t k = 0; k < cuts.size(); ++k) {
    const double target = total * static_cast<double>(k + 1) / settings_.ranks;
    // The split m (first m coordinates below the cut) whose weight is nearest the target.
    const auto it = std::lower_bound(cumulative.begin(), cumulative.end(), target);
    auto m = static_cast<std::size_t>(it - cumulative.begin());
    if (m > 0 && (m == cumulative.size() || target - cumulative[m - 1] <= cumulative[m] - target))
      --m;
    if (m == 0) {
      cuts[k] = x[order.front()];
    } else if (m == order.size()) {
      const double last = x[order.back()];
      cuts[k] = std::nextafter(last, infinity);
    } else {
      const double a = x[order[m - 1]], b = x[order[m]];
      cuts[k] = a + 0.5 * (b - a);
      if (!(cuts[k] > a) && b > a)
        cuts[k] = b; // adjacent doubles: the cut at the upper one
    }
  }
  cuts_ = std::move(cuts);
  spread_cuts();
}

void SlabDecomposition::balance(const AxisHistogram& h) {
  if (cuts_.empty())
    return;
  double total = 0.0;
  for (double w : h.weight) {
    if (!std::isfinite(w) || w < 0.0)
      throw Error("slab decomposition: histogram weights must be finite and >= 0");
    total += w;
  }
  if (!(total > 0.0))
    return;
  const double width = (h.hi_m - h.lo_m) / static_cast<double>(h.weight.size());
  std::vector<double> cuts(cuts_.size());
  std::size_t b = 0;
  double below = 0.0; // weight of the bins before b
  for (std::size_t k = 0; k < cuts.size(); ++k) {
    const double target = total * static_cast<double>(k + 1) / settings_.ranks;
    while (b + 1 < h.weight.size() && below + h.weight[b] < target)
      below += h.weight[b++];
    const double fraction =
        h.weight[b] > 0.0 ? std::clamp((target - below) / h.weight[b], 0.0, 1.0) : 0.0;
    cuts[k] = h.lo_m + (static_cast<double>(b) + fraction) * width;
  }
  cuts_ = std::move(cuts);
  spread_cuts();
}

int SlabDecomposition::owner(double coordinate_m) const {
  if (!std::isfinite(coordinate_m)) {
    throw SimulationError(fmt::format("slab decomposition: coordinate {} has no owner rank (not "
                                      "finite)",
                                      coordinate_m));
  }
  return static_cast<int>(std::upper_bound(cuts_.begin(), cuts_.end(), coordinate_m) -
                          cuts_.begin());
}

HaloRanks SlabDecomposition::halo_ranks(double coordinate_m) const {
  const int r = owner(coordinate_m);
  HaloRanks h;
  if (r > 0 && coordinate_m - slab_lo(r) <= settings_.halo_width_m)
    h.below = r - 1;
  if (r + 1 < settings_.ranks && slab_hi(r) - coordinate_m <= settings_.halo_width_m)
    h.above = r + 1;
  return h;
}

double SlabDecomposition::slab_lo(int rank) const {
  return rank <= 0 ? -infinity : cuts_[static_cast<std::size_t>(rank - 1)];
}

double SlabDecomposition::slab_hi(int rank) const {
  return rank >= settings_.ranks - 1 ? infinity : cuts_[static_cast<std::size_t>(rank)];
}

double SlabDecomposition::imbalance(std::span<const std::size_t> counts) {
  if (counts.empty())
    return 1.0;
  std::size_t total = 0, largest = 0;
  for (std::size_t c : counts) {
    total += c;
    largest = std::max(largest, c);
  }
  if (total == 0)
    return 1.0;
  return static_cast<double>(largest) * static_cast<double>(counts.size()) /
         static_cast<double>(total);
}

} // namespace granudrum
