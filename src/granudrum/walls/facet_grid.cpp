// FacetGrid: building the cell -> facet lists (CSR) and the candidate query.
#include "granudrum/walls/facet_grid.hpp"

#include "granudrum/core/error.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace granudrum {

std::size_t FacetGrid::coordinate(double x, double lo, std::size_t n) const {
  // Clamped in floating point before the conversion, so far-away points cannot overflow it.
  // The same monotone formula serves build() and the queries, so a point inside a grown box
  // always maps into that box's cell range, even on a cell boundary.
  const double c = std::floor((x - lo) * inv_cell_size_);
  return static_cast<std::size_t>(std::clamp(c, 0.0, static_cast<double>(n - 1)));
}

void FacetGrid::build(const FacetMesh& mesh, double cell_size, double margin) {
  if (!(cell_size > 0.0 && std::isfinite(cell_size))) {
    throw Error(fmt::format("FacetGrid: cell_size = {} m must be positive and finite", cell_size));
  }
  if (!(margin >= 0.0 && std::isfinite(margin))) {
    throw Error(
        fmt::format("FacetGrid: margin = {} m must be zero or positive and finite", margin));
  }
  *this = FacetGrid{};
  margin_ = margin;
  cell_size_ = cell_size;
  inv_cell_size_ = 1.0 / cell_size;
  if (mesh.empty()) {
    return;
  }
  const FacetMesh::Box& bounds = mesh.bounds();
  // A relative padding on top of the margin absorbs the round-off of the box arithmetic and of
  // closest_point, so the contract holds for computed distances, not only exact ones.
  const double grow = margin + 1e-9 * std::max(norm(bounds.hi - bounds.lo), margin);
  const Vec3 pad{grow, grow, grow};
  domain_ = {bounds.lo - pad, bounds.hi + pad};
  size_cells(cell_size);
  list_facets(mesh, pad, cell_size);
}

void FacetGrid::size_cells(double cell_size) {
  const Vec3 extent = domain_.hi - domain_.lo;
  double h = std::max(cell_size,
                      std::cbrt(extent.x * extent.y * extent.z / static_cast<double>(max_cells)));
  const auto cells_along = [&h](double length) { return std::max(1.0, std::ceil(length / h)); };
  while (cells_along(extent.x) * cells_along(extent.y) * cells_along(extent.z) >
         static_cast<double>(max_cells)) {
    h *= 1.1;
  }
  cell_size_ = h;
  inv_cell_size_ = 1.0 / h;
  nx_ = static_cast<std::size_t>(cells_along(extent.x));
  ny_ = static_cast<std::size_t>(cells_along(extent.y));
  nz_ = static_cast<std::size_t>(cells_along(extent.z));
}

FacetGrid::CellRange FacetGrid::range_of(const FacetMesh::Box& box, const Vec3& pad) const {
  const Vec3 lo = box.lo - pad;
  const Vec3 hi = box.hi + pad;
  return CellRange{{coordinate(lo.x, domain_.lo.x, nx_), coordinate(lo.y, domain_.lo.y, ny_),
                    coordinate(lo.z, domain_.lo.z, nz_)},
                   {coordinate(hi.x, domain_.lo.x, nx_), coordinate(hi.y, domain_.lo.y, ny_),
                    coordinate(hi.z, domain_.lo.z, nz_)}};
}

void FacetGrid::list_facets(const FacetMesh& mesh, const Vec3& pad, double requested_cell_size) {
  // Two passes (count, then fill) give the CSR arrays without per-cell vectors.
  std::vector<std::size_t> count(nx_ * ny_ * nz_ + 1, 0);
  for (std::size_t f = 0; f < mesh.size(); ++f) {
    for_each_cell(range_of(mesh.bounds(f), pad), [&count](std::size_t cell) { ++count[cell + 1]; });
  }
  for (std::size_t c = 1; c < count.size(); ++c) {
    count[c] += count[c - 1];
  }
  if (count.back() > std::numeric_limits<std::uint32_t>::max()) {
    *this = FacetGrid{};
    throw Error(fmt::format("FacetGrid: {} (cell, facet) entries are too many; use a larger "
                            "cell_size than {} m",
                            count.back(), requested_cell_size));
  }
  cell_start_.assign(count.begin(), count.end());
  cell_facets_.resize(count.back());
  for (std::size_t f = 0; f < mesh.size(); ++f) {
    for_each_cell(range_of(mesh.bounds(f), pad), [&](std::size_t cell) {
      cell_facets_[count[cell]++] = static_cast<std::uint32_t>(f);
    });
  }
}

void FacetGrid::append_cell(std::size_t cell, std::vector<std::uint32_t>& out) const {
  out.insert(out.end(), cell_facets_.begin() + cell_start_[cell],
             cell_facets_.begin() + cell_start_[cell + 1]);
}

void FacetGrid::candidates(const Vec3& p, double search_radius,
                           std::vector<std::uint32_t>& out) const {
  // A facet within search_radius of p has a point of its grown box within
  // (search_radius - margin) of p in every coordinate; within the margin that is p's own cell.
  const double reach = search_radius > margin_ ? search_radius - margin_ : 0.0;
  // Written so that a NaN coordinate also finds nothing.
  if (!(p.x + reach >= domain_.lo.x && p.x - reach <= domain_.hi.x && p.y + reach >= domain_.lo.y &&
        p.y - reach <= domain_.hi.y && p.z + reach >= domain_.lo.z &&
        p.z - reach <= domain_.hi.z)) {
    return;
  }
  if (reach == 0.0) {
    // Each cell lists a facet once, so one cell needs no deduplication.
    append_cell(cell_index(coordinate(p.x, domain_.lo.x, nx_), coordinate(p.y, domain_.lo.y, ny_),
                           coordinate(p.z, domain_.lo.z, nz_)),
                out);
    return;
  }
  const std::size_t first = out.size();
  const std::size_t x0 = coordinate(p.x - reach, domain_.lo.x, nx_);
  const std::size_t x1 = coordinate(p.x + reach, domain_.lo.x, nx_);
  const std::size_t y0 = coordinate(p.y - reach, domain_.lo.y, ny_);
  const std::size_t y1 = coordinate(p.y + reach, domain_.lo.y, ny_);
  const std::size_t z0 = coordinate(p.z - reach, domain_.lo.z, nz_);
  const std::size_t z1 = coordinate(p.z + reach, domain_.lo.z, nz_);
  for (std::size_t iz = z0; iz <= z1; ++iz) {
    for (std::size_t iy = y0; iy <= y1; ++iy) {
      for (std::size_t ix = x0; ix <= x1; ++ix) {
        append_cell(cell_index(ix, iy, iz), out);
      }
    }
  }
  const auto tail = out.begin() + static_cast<std::ptrdiff_t>(first);
  std::sort(tail, out.end());
  out.erase(std::unique(tail, out.end()), out.end());
}

} // namespace granudrum
