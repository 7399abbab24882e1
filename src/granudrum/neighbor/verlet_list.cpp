// VerletList build: counting-sort particles into a uniform grid sized by the smallest
// particles, then let each owner scan the cells within its own reach.
#include "granudrum/neighbor/verlet_list.hpp"

#include "granudrum/core/error.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace granudrum {

namespace {

double pair_cutoff(double ri, double rj, bool wet_pair, const NeighborRange& range) {
  return ri + rj + range.skin + (wet_pair ? range.wet_range : 0.0);
}

// The uniform cell grid over the particles' bounding box.
struct CellGrid {
  Vec3 lo;
  std::size_t nx = 1, ny = 1, nz = 1;
  double inv_cell = 1.0;

  std::size_t cells() const { return nx * ny * nz; }
  // The cell coordinate along one axis, clamped into the grid.
  std::size_t coord(double v, double origin, std::size_t count) const {
    const double c = std::clamp((v - origin) * inv_cell, 0.0, static_cast<double>(count - 1));
    return static_cast<std::size_t>(c);
  }
  std::size_t cell_of(const Vec3& p) const {
    return (coord(p.z, lo.z, nz) * ny + coord(p.y, lo.y, ny)) * nx + coord(p.x, lo.x, nx);
  }
};

// Cells sized for the smallest pair, so that a small particle scans only its 27 neighbours, and
// coarsened until there are at most a few cells per particle.
CellGrid make_grid(std::span<const Vec3> pos, double min_radius, double skin) {
  const std::size_t n = pos.size();
  Vec3 lo = pos[0], hi = pos[0];
  for (const Vec3& p : pos) {
    if (!is_finite(p))
      throw SimulationError("non-finite particle position in neighbour build");
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  double cell = 2.0 * min_radius + skin;
  if (!(std::isfinite(cell) && cell > 0.0)) {
    throw SimulationError(fmt::format("neighbour build: a cell of {} m (smallest radius {} m, "
                                      "skin {} m) is not a positive length",
                                      cell, min_radius, skin));
  }
  // Counted in double so that a stray particle far away cannot overflow the conversion.
  const auto cells_along = [&](double extent, double h) { return std::floor(extent / h) + 1.0; };
  // Never more than a few cells per particle (a stray particle must not blow up the grid).
  const double max_cells = 8.0 * static_cast<double>(n) + 1000.0;
  while (cells_along(hi.x - lo.x, cell) * cells_along(hi.y - lo.y, cell) *
             cells_along(hi.z - lo.z, cell) >
         max_cells) {
    cell *= 1.5;
  }
  CellGrid grid;
  grid.lo = lo;
  grid.nx = static_cast<std::size_t>(cells_along(hi.x - lo.x, cell));
  grid.ny = static_cast<std::size_t>(cells_along(hi.y - lo.y, cell));
  grid.nz = static_cast<std::size_t>(cells_along(hi.z - lo.z, cell));
  grid.inv_cell = 1.0 / cell;
  return grid;
}

// Counting sort of the particles by cell: cell c holds cell_particles[cell_start[c] ..
// cell_start[c + 1]), in increasing index.
void bin_particles(const CellGrid& grid, std::span<const Vec3> pos,
                   std::vector<std::uint32_t>& cell_of, std::vector<std::uint32_t>& cell_start,
                   std::vector<std::uint32_t>& cell_particles) {
  const std::size_t n = pos.size();
  const std::size_t ncells = grid.cells();
  cell_of.resize(n);
  cell_start.assign(ncells + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t c = grid.cell_of(pos[i]);
    cell_of[i] = static_cast<std::uint32_t>(c);
    ++cell_start[c + 1];
  }
  for (std::size_t c = 0; c < ncells; ++c)
    cell_start[c + 1] += cell_start[c];
  cell_particles.resize(n);
  std::vector<std::uint32_t> fill(cell_start.begin(), cell_start.end() - 1);
  for (std::size_t i = 0; i < n; ++i)
    cell_particles[fill[cell_of[i]]++] = static_cast<std::uint32_t>(i);
}

// What the rows of one build read, and the offsets they write. Each owner's row depends only on
// the grid, so blocks of rows can be built side by side.
struct RowScan {
  std::span<const Vec3> pos;
  std::span<const double> rad;
  std::span<const std::uint8_t> wet;
  std::span<const ParticleId> ids;
  const NeighborRange& range;
  std::size_t owned;
  const CellGrid& grid;
  std::span<const std::uint32_t> cell_start;
  std::span<const std::uint32_t> cell_particles;
  std::span<std::uint32_t> offsets;

  // Rows first..last into out (cleared first); offsets are out's, plus base.
  void rows(std::size_t first, std::size_t last, std::vector<std::uint32_t>& out,
            std::uint32_t base) const {
    out.clear();
    for (std::size_t i = first; i < last; ++i) {
      row(i, out);
      offsets[i + 1] = base + static_cast<std::uint32_t>(out.size()); // block-local until joined
    }
  }

  void row(std::size_t i, std::vector<std::uint32_t>& out) const {
    const std::size_t nx = grid.nx, ny = grid.ny, nz = grid.nz;
    const bool wet_i = wet[i] != 0;
    const bool ghost_row = i >= owned; // a ghost owner keeps only its pairs with owned particles
    const double reach = 2.0 * rad[i] + range.skin + (wet_i ? range.wet_range : 0.0);
    const auto span = static_cast<std::ptrdiff_t>(
        std::min(std::ceil(reach * grid.inv_cell), static_cast<double>(nx + ny + nz)));
    const auto cx = static_cast<std::ptrdiff_t>(grid.coord(pos[i].x, grid.lo.x, nx));
    const auto cy = static_cast<std::ptrdiff_t>(grid.coord(pos[i].y, grid.lo.y, ny));
    const auto cz = static_cast<std::ptrdiff_t>(grid.coord(pos[i].z, grid.lo.z, nz));
    const auto clampi = [](std::ptrdiff_t v, std::size_t count) {
      return std::clamp<std::ptrdiff_t>(v, 0, static_cast<std::ptrdiff_t>(count) - 1);
    };
    const std::size_t row_begin = out.size();
    for (std::ptrdiff_t z = clampi(cz - span, nz); z <= clampi(cz + span, nz); ++z) {
      for (std::ptrdiff_t y = clampi(cy - span, ny); y <= clampi(cy + span, ny); ++y) {
        const std::size_t row0 =
            (static_cast<std::size_t>(z) * ny + static_cast<std::size_t>(y)) * nx;
        const std::size_t c0 = row0 + static_cast<std::size_t>(clampi(cx - span, nx));
        const std::size_t c1 = row0 + static_cast<std::size_t>(clampi(cx + span, nx));
        // Cells c0..c1 along x are contiguous, and so are their particles.
        for (std::uint32_t k = cell_start[c0]; k < cell_start[c1 + 1]; ++k) {
          const std::uint32_t j = cell_particles[k];
          if (!VerletList::owns(rad[i], ids[i], rad[j], ids[j]) || (ghost_row && j >= owned))
            continue;
          const double cut = pair_cutoff(rad[i], rad[j], wet_i && wet[j] != 0, range);
          if (norm2(pos[i] - pos[j]) <= cut * cut)
            out.push_back(j);
        }
      }
    }
    // Sorted rows: deterministic order and streaming access to the neighbours' data.
    std::sort(out.begin() + static_cast<std::ptrdiff_t>(row_begin), out.end());
  }
};

// Blocks of rows built side by side into their own buffers and then joined in order: the same
// list for any thread count.
void build_in_blocks(const RowScan& scan, std::size_t blocks,
                     std::vector<std::vector<std::uint32_t>>& block_neighbors,
                     std::vector<std::uint32_t>& neighbors) {
  const std::size_t n = scan.pos.size();
  block_neighbors.resize(blocks);
  const auto block_first = [&](std::size_t b) { return n * b / blocks; };
#pragma omp parallel for num_threads(static_cast <int>(blocks)) schedule(static, 1)
  for (std::size_t b = 0; b < blocks; ++b)
    scan.rows(block_first(b), block_first(b + 1), block_neighbors[b], 0);
  // Join: shift each block's offsets by the slots before it, then copy its rows.
  std::vector<std::uint32_t> block_start(blocks + 1, 0);
  for (std::size_t b = 0; b < blocks; ++b) {
    const std::size_t total = block_start[b] + block_neighbors[b].size();
    if (total >= std::numeric_limits<std::uint32_t>::max())
      throw Error("too many neighbour pairs for one list");
    block_start[b + 1] = static_cast<std::uint32_t>(total);
  }
  neighbors.resize(block_start[blocks]);
#pragma omp parallel for num_threads(static_cast <int>(blocks)) schedule(static, 1)
  for (std::size_t b = 0; b < blocks; ++b) {
    for (std::size_t i = block_first(b); i < block_first(b + 1); ++i)
      scan.offsets[i + 1] += block_start[b];
    std::copy(block_neighbors[b].begin(), block_neighbors[b].end(),
              neighbors.begin() + static_cast<std::ptrdiff_t>(block_start[b]));
  }
}

} // namespace

void VerletList::build(const ParticleStore& particles, const NeighborRange& range, int threads,
                       std::size_t owned) {
  const std::size_t n = particles.size();
  if (n >= std::numeric_limits<std::uint32_t>::max())
    throw Error("too many particles for one list");
  range_ = range;
  ++builds_;
  const auto pos = particles.position();
  const auto ids = particles.id();
  positions_at_build_.assign(pos.begin(), pos.end());
  ids_at_build_.assign(ids.begin(), ids.end());
  offsets_.assign(n + 1, 0);
  neighbors_.clear();
  if (n == 0)
    return;

  const CellGrid grid = make_grid(pos, particles.min_radius(), range.skin);
  bin_particles(grid, pos, cell_of_, cell_start_, cell_particles_);
  const RowScan scan{pos,  particles.radius(), particles.wet(), ids,     range, owned,
                     grid, cell_start_,        cell_particles_, offsets_};
  // Blocks only pay off beyond a few thousand rows (the join and the thread start cost ~10 us).
  const std::size_t blocks =
      std::clamp<std::size_t>(static_cast<std::size_t>(std::max(threads, 1)), 1, n / 2048 + 1);
  if (blocks == 1)
    scan.rows(0, n, neighbors_, 0);
  else
    build_in_blocks(scan, blocks, block_neighbors_, neighbors_);
}

void VerletList::save(BinaryWriter& out) const {
  out.put_vector(offsets_);
  out.put_vector(neighbors_);
  out.put_vector(positions_at_build_);
  out.put_vector(ids_at_build_);
  out.put(range_);
  out.put<std::uint64_t>(builds_);
}

void VerletList::load(BinaryReader& in, std::size_t particle_count) {
  auto offsets = in.get_vector<std::uint32_t>();
  auto neighbors = in.get_vector<std::uint32_t>();
  auto positions = in.get_vector<Vec3>();
  auto ids = in.get_vector<ParticleId>();
  const auto range = in.get<NeighborRange>();
  const auto builds = in.get<std::uint64_t>();
  if (offsets.size() != particle_count + 1 || positions.size() != particle_count ||
      ids.size() != particle_count) {
    in.fail("the neighbour list does not match the particles");
  }
  for (std::size_t i = 0; i < particle_count; ++i) {
    if (offsets[i] > offsets[i + 1])
      in.fail("neighbour list offsets decrease");
  }
  if (offsets.back() != neighbors.size())
    in.fail("neighbour list offsets do not match its length");
  for (std::uint32_t j : neighbors) {
    if (j >= particle_count)
      in.fail("a neighbour index is out of range");
  }
  offsets_ = std::move(offsets);
  neighbors_ = std::move(neighbors);
  positions_at_build_ = std::move(positions);
  ids_at_build_ = std::move(ids);
  range_ = range;
  builds_ = static_cast<std::size_t>(builds);
}

double VerletList::max_displacement(std::span<const Vec3> positions) const {
  if (positions.size() != positions_at_build_.size())
    return std::numeric_limits<double>::infinity();
  double d2 = 0.0;
  for (std::size_t i = 0; i < positions.size(); ++i)
    d2 = std::max(d2, norm2(positions[i] - positions_at_build_[i]));
  return std::sqrt(d2);
}

bool VerletList::needs_rebuild(std::span<const Vec3> positions, double extra_displacement) const {
  return builds_ == 0 || needs_rebuild_for(max_displacement(positions), extra_displacement);
}

} // namespace granudrum
