// Brute-force pair search used as the oracle in tests.
#include "granudrum/neighbor/brute_force.hpp"

#include <algorithm>

namespace granudrum {

std::vector<std::pair<ParticleId, ParticleId>> brute_force_pairs(const ParticleStore& particles,
                                                                 const NeighborRange& range) {
  std::vector<std::pair<ParticleId, ParticleId>> out;
  const auto pos = particles.position();
  const auto rad = particles.radius();
  const auto wet = particles.wet();
  const auto ids = particles.id();
  for (std::size_t i = 0; i < particles.size(); ++i) {
    for (std::size_t j = i + 1; j < particles.size(); ++j) {
      const bool wet_pair = wet[i] != 0 && wet[j] != 0;
      const double cut = rad[i] + rad[j] + range.skin + (wet_pair ? range.wet_range : 0.0);
      if (norm2(pos[i] - pos[j]) <= cut * cut)
        out.emplace_back(std::min(ids[i], ids[j]), std::max(ids[i], ids[j]));
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<std::pair<ParticleId, ParticleId>> list_pairs(const VerletList& list,
                                                          const ParticleStore& particles) {
  std::vector<std::pair<ParticleId, ParticleId>> out;
  const auto ids = particles.id();
  for (std::size_t i = 0; i < list.rows(); ++i) {
    for (std::uint32_t j : list.row(i))
      out.emplace_back(std::min(ids[i], ids[j]), std::max(ids[i], ids[j]));
  }
  std::sort(out.begin(), out.end());
  return out;
}

} // namespace granudrum
