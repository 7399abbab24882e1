// Probe and random wetting of docs/study.md §7.
#include "granudrum/liquid/wetting.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"

#include <algorithm>
#include <fmt/format.h>
#include <numeric>

namespace granudrum {

WettingResult wet_particles(ParticleStore& particles, std::size_t n_granule, std::size_t n_wet,
                            double liquid_content, std::uint64_t seed) {
  const std::size_t n = particles.size();
  if (n_granule > n_wet) {
    throw Error(
        fmt::format("granulation.n_granule = {} exceeds granulation.n_wet = {}", n_granule, n_wet));
  }
  if (n_wet > n)
    throw Error(
        fmt::format("granulation.n_wet = {} exceeds the {} particles of the bed", n_wet, n));
  if (!(liquid_content >= 0.0))
    throw Error(fmt::format("liquid.liquid_content = {} must be >= 0", liquid_content));
  const auto x = particles.position();
  const auto r = particles.radius();
  const auto ids = particles.id();
  // Work in id order so the result does not depend on the storage order.
  std::vector<std::size_t> by_id(n);
  std::iota(by_id.begin(), by_id.end(), std::size_t{0});
  std::sort(by_id.begin(), by_id.end(),
            [&](std::size_t a, std::size_t b) { return ids[a] < ids[b]; });
  Vec3 com{};
  double mass = 0.0;
  for (std::size_t k : by_id) {
    com += x[k] * particles.mass()[k];
    mass += particles.mass()[k];
  }
  com = com / mass;
  std::vector<std::size_t> order = by_id;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return norm2(x[a] - com) < norm2(x[b] - com);
  });
  WettingResult result;
  auto wet = particles.wet();
  auto liquid = particles.liquid_volume();
  const auto make_wet = [&](std::size_t k) {
    wet[k] = 1;
    liquid[k] = liquid_content * 4.0 / 3.0 * pi * r[k] * r[k] * r[k]; // V_l = w V_g
    result.total_liquid_m3 += liquid[k];
  };
  for (std::size_t q = 0; q < n_granule; ++q) {
    make_wet(order[q]);
    result.granule.push_back(ids[order[q]]);
  }
  if (n_granule > 0) {
    // The probe radius: halfway between the last centre inside and the first outside.
    const double inside = norm(x[order[n_granule - 1]] - com);
    result.probe_radius_m =
        n_granule < n ? 0.5 * (inside + norm(x[order[n_granule]] - com)) : inside;
  }
  // Random draw among the rest that do not touch the granule (partial Fisher-Yates in id
  // order): a free wet particle is free, not accreted before the drum turns.
  std::vector<std::size_t> rest;
  for (auto it = order.begin() + static_cast<std::ptrdiff_t>(n_granule); it != order.end(); ++it) {
    bool touches = false;
    for (std::size_t q = 0; q < n_granule && !touches; ++q) {
      const std::size_t g = order[q];
      const double reach = r[*it] + r[g];
      touches = norm2(x[*it] - x[g]) <= reach * reach;
    }
    if (!touches)
      rest.push_back(*it);
  }
  if (rest.size() < n_wet - n_granule) {
    throw Error(fmt::format(
        "granulation.n_wet = {}: only {} particles outside the granule do not touch it; use a "
        "smaller n_wet or a larger bed",
        n_wet, rest.size() + n_granule));
  }
  std::sort(rest.begin(), rest.end(),
            [&](std::size_t a, std::size_t b) { return ids[a] < ids[b]; });
  Rng rng(seed);
  for (std::size_t q = 0; q < n_wet - n_granule; ++q) {
    const std::size_t pick = q + static_cast<std::size_t>(rng.below(rest.size() - q));
    std::swap(rest[q], rest[pick]);
    make_wet(rest[q]);
    result.free_wet.push_back(ids[rest[q]]);
  }
  return result;
}

} // namespace granudrum
