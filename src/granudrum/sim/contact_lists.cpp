// The neighbour and particle-facet lists, the spatial sort and the history remap by particle id
// (docs/ARCHITECTURE.md: history aligned with the list slots).
#include "granudrum/sim/contact_lists.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace granudrum {

namespace {
// Largest distance of a wall's vertices from its rotation axis (the line, not the point).
double reach_from_axis(const Wall& w) {
  double d2 = 0.0;
  for (std::size_t f = 0; f < w.mesh.size(); ++f) {
    for (const Vec3& v : w.mesh.vertices(f)) {
      const Vec3 rel = v - w.motion.axis_point();
      d2 = std::max(d2,
                    norm2(rel - w.motion.axis_direction() * dot(rel, w.motion.axis_direction())));
    }
  }
  return std::sqrt(d2);
}
} // namespace

void ensure_wall_grids(std::vector<Wall>& walls, const ParticleStore& particles, double skin_m) {
  const double reach_max = particles.max_radius() + skin_m;
  for (Wall& w : walls) {
    if (w.grid_margin < reach_max) {
      // Grid cells a few particle sizes wide; the margin covers the largest search radius.
      w.grid_margin = 2.0 * reach_max;
      w.grid.build(w.mesh, std::max(4.0 * reach_max, 2.0 * particles.min_radius()), w.grid_margin);
      w.reach_from_axis = reach_from_axis(w);
    }
  }
}

bool ContactLists::needs_rebuild(std::size_t particle_count, double max_displacement_m,
                                 const std::vector<Wall>& walls, double time_s) const {
  double wall_displacement = 0.0;
  for (const Wall& w : walls) {
    wall_displacement =
        std::max(wall_displacement,
                 std::abs(w.motion.omega()) * (time_s - wall_build_time_) * w.reach_from_axis);
  }
  return !valid_ || list_.positions_at_build().size() != particle_count ||
         list_.needs_rebuild_for(max_displacement_m, wall_displacement);
}

void ContactLists::rebuild(ParticleStore& particles, std::vector<Wall>& walls,
                           const ListSettings& settings) {
  // The old lists' active history by the ids they were built with, then the one remap.
  collect_history(list_.ids_at_build(), list_.rows(), old_pairs_, old_walls_);
  build(particles, walls, settings);
  place(particles, settings, old_pairs_, old_walls_);
  valid_ = true;
}

void ContactLists::rebuild_from(ParticleStore& particles, std::vector<Wall>& walls,
                                const ListSettings& settings,
                                std::span<const PairHistoryRecord> pairs,
                                std::span<const PairHistoryRecord> ghost_pairs,
                                std::span<const WallHistoryRecord> walls_history) {
  build(particles, walls, settings);
  place(particles, settings, pairs, {});
  place(particles, settings, ghost_pairs, walls_history);
  valid_ = true;
}

void ContactLists::collect_history(std::span<const ParticleId> ids, std::size_t rows,
                                   std::vector<PairHistoryRecord>& pairs,
                                   std::vector<WallHistoryRecord>& walls) const {
  pairs.clear();
  walls.clear();
  const auto offsets = list_.offsets();
  const auto nbr = list_.neighbors();
  for (std::size_t i = 0; i < std::min(rows, list_.rows()); ++i) {
    for (std::uint32_t s = offsets[i]; s < offsets[i + 1]; ++s) {
      if (pair_history_.state(s).active())
        pairs.push_back({ids[i], ids[nbr[s]], pair_history_.state(s), pair_history_.sweep(s)});
    }
  }
  const std::size_t wall_rows = wall_offsets_.empty() ? 0 : wall_offsets_.size() - 1;
  for (std::size_t i = 0; i < std::min(rows, wall_rows); ++i) {
    for (std::uint32_t s = wall_offsets_[i]; s < wall_offsets_[i + 1]; ++s) {
      if (wall_history_.state(s).active()) {
        walls.push_back({ids[i], wall_slots_[s].wall, wall_slots_[s].facet, wall_history_.state(s),
                         wall_history_.sweep(s)});
      }
    }
  }
}

void ContactLists::build(ParticleStore& particles, std::vector<Wall>& walls,
                         const ListSettings& settings) {
  // The periodic spatial sort, then the lists of the current positions with an empty history.
  if (settings.sort_every_rebuilds > 0 && list_.builds() % settings.sort_every_rebuilds == 0)
    sort_particles(particles, settings.owned);
  NeighborRange range;
  range.skin = settings.skin_m;
  range.wet_range = settings.wet_range_m;
  list_.build(particles, range, settings.threads, settings.owned);
  pair_history_.assign(list_.size());
  build_wall_list(particles, walls, settings);
  wall_history_.assign(wall_slots_.size());
  wall_build_time_ = settings.time_s;
}

void ContactLists::place(const ParticleStore& particles, const ListSettings& settings,
                         std::span<const PairHistoryRecord> pairs,
                         std::span<const WallHistoryRecord> walls) {
  // The owner of a pair never changes, so each record is looked up in the new row of its owner;
  // rows are short (about ten), so a scan beats any hash. Each record has its own slot: records
  // are placed side by side.
  const auto offsets = list_.offsets();
  const auto nbr = list_.neighbors();
  const auto ids = particles.id();
  const std::size_t n = particles.size();
  const auto n_pairs = static_cast<std::ptrdiff_t>(pairs.size());
#pragma omp parallel for num_threads(settings.threads) schedule(static) if (n_pairs > 2048)
  for (std::ptrdiff_t k = 0; k < n_pairs; ++k) {
    const PairHistoryRecord& r = pairs[static_cast<std::size_t>(k)];
    const std::size_t owner = particles.index_of(r.owner);
    if (owner >= n)
      continue; // the owner left the simulation
    for (std::uint32_t s = offsets[owner]; s < offsets[owner + 1]; ++s) {
      if (ids[nbr[s]] == r.other) {
        pair_history_.set(s, r.state, r.sweep);
        break;
      }
    }
  }
  const auto n_walls = static_cast<std::ptrdiff_t>(walls.size());
#pragma omp parallel for num_threads(settings.threads) schedule(static) if (n_walls > 2048)
  for (std::ptrdiff_t k = 0; k < n_walls; ++k) {
    const WallHistoryRecord& r = walls[static_cast<std::size_t>(k)];
    const std::size_t i = particles.index_of(r.particle);
    if (i >= settings.owned)
      continue;
    for (std::uint32_t s = wall_offsets_[i]; s < wall_offsets_[i + 1]; ++s) {
      if (wall_slots_[s].wall == r.wall && wall_slots_[s].facet == r.facet) {
        wall_history_.set(s, r.state, r.sweep);
        break;
      }
    }
  }
}

void ContactLists::build_wall_list(const ParticleStore& particles, std::vector<Wall>& walls,
                                   const ListSettings& settings) {
  const std::size_t n = particles.size();
  const std::size_t owned = settings.owned; // ghosts have no facet contacts here
  wall_offsets_.assign(n + 1, 0);
  wall_slots_.clear();
  const auto pos = particles.position();
  const auto rad = particles.radius();
  ensure_wall_grids(walls, particles, settings.skin_m);
  // The facets within reach of each particle, blocks of particles side by side (each with its
  // own slots and candidate scratch), joined in order: the same list for any thread count.
  const std::size_t blocks =
      std::clamp<std::size_t>(static_cast<std::size_t>(settings.threads), 1, n / 2048 + 1);
  wall_blocks_.resize(blocks);
  const auto block_first = [&](std::size_t b) { return n * b / blocks; };
#pragma omp parallel for num_threads(static_cast <int>(blocks)) schedule(static, 1)
  for (std::size_t b = 0; b < blocks; ++b) {
    WallBlock& block = wall_blocks_[b];
    block.slots.clear();
    for (std::size_t i = block_first(b); i < block_first(b + 1); ++i) {
      const double search = rad[i] + settings.skin_m;
      for (std::uint32_t wi = 0; i < owned && wi < walls.size(); ++wi) {
        const Wall& w = walls[wi];
        const Vec3 body = w.motion.to_body(pos[i]);
        block.candidates.clear();
        w.grid.candidates(body, search, block.candidates);
        // A facet whose plane lies beyond the search distance is out at the cost of one dot
        // product (closest_point_within); `reach` just above `search` keeps the test exact.
        const double reach = std::nextafter(search, std::numeric_limits<double>::infinity());
        for (std::uint32_t f : block.candidates) {
          if (w.mesh.closest_point_within(f, body, reach).distance <= search)
            block.slots.push_back({wi, f});
        }
      }
      wall_offsets_[i + 1] = static_cast<std::uint32_t>(block.slots.size()); // block-local
    }
  }
  std::vector<std::uint32_t> block_start(blocks + 1, 0);
  for (std::size_t b = 0; b < blocks; ++b)
    block_start[b + 1] = block_start[b] + static_cast<std::uint32_t>(wall_blocks_[b].slots.size());
  wall_slots_.resize(block_start[blocks]);
  for (std::size_t b = 0; b < blocks; ++b) {
    for (std::size_t i = block_first(b); i < block_first(b + 1); ++i)
      wall_offsets_[i + 1] += block_start[b];
    std::copy(wall_blocks_[b].slots.begin(), wall_blocks_[b].slots.end(),
              wall_slots_.begin() + block_start[b]);
  }
}

void ContactLists::sort_particles(ParticleStore& particles, std::size_t owned) {
  // Storage order along the cells of a grid a few particles wide, so that neighbours in space
  // are neighbours in memory: the pair, wall and dissipative loops then stream through caches.
  // With ghosts only the owned particles are sorted; the ghosts stay where they are.
  const auto x = particles.position().first(owned);
  const std::size_t n = x.size();
  if (n < 2)
    return;
  Vec3 lo = x[0], hi = x[0];
  for (const Vec3& p : x) {
    if (!is_finite(p))
      return; // the neighbour build that follows stops the run, naming it
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  // Cells a few particles wide, but never more than 2^20 along an axis: a particle flung far
  // away (a hostile checkpoint) must not overflow the keys. The order is only for the caches, so
  // positions too far apart to subtract are left unsorted.
  const double widest = std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z});
  if (!std::isfinite(widest))
    return;
  const double cell = std::max({4.0 * particles.min_radius(), 1e-300, widest / 1048576.0});
  const auto count = [&](double extent) { return static_cast<std::uint64_t>(extent / cell) + 1; };
  const std::uint64_t nx = count(hi.x - lo.x), ny = count(hi.y - lo.y);
  std::vector<std::pair<std::uint64_t, std::size_t>> keys(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto ix = static_cast<std::uint64_t>((x[i].x - lo.x) / cell);
    const auto iy = static_cast<std::uint64_t>((x[i].y - lo.y) / cell);
    const auto iz = static_cast<std::uint64_t>((x[i].z - lo.z) / cell);
    keys[i] = {(iz * ny + iy) * nx + ix, i};
  }
  std::sort(keys.begin(), keys.end());
  std::vector<std::size_t> order(particles.size());
  for (std::size_t k = 0; k < n; ++k)
    order[k] = keys[k].second;
  for (std::size_t k = n; k < order.size(); ++k)
    order[k] = k;
  particles.permute(order);
  ++sorts_;
}

void ContactLists::adopt(VerletList list, ContactTable pair_history,
                         std::vector<std::uint32_t> wall_offsets, std::vector<WallSlot> wall_slots,
                         ContactTable wall_history, double wall_build_time, std::uint64_t sorts,
                         bool valid) {
  list_ = std::move(list);
  pair_history_.swap(pair_history);
  wall_offsets_ = std::move(wall_offsets);
  wall_slots_ = std::move(wall_slots);
  wall_history_.swap(wall_history);
  wall_build_time_ = wall_build_time;
  sorts_ = sorts;
  valid_ = valid;
}

} // namespace granudrum
