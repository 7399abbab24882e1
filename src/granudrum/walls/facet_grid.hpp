// FacetGrid: a uniform cell grid over a FacetMesh, built once in the mesh's own frame, that
// lists for a point the few facets the wall contact has to measure.
#pragma once

#include "granudrum/core/vec3.hpp"
#include "granudrum/walls/facet_mesh.hpp"

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace granudrum {

class FacetGrid {
public:
  /// Upper bound on the number of cells; build() enlarges the cells to stay below it.
  static constexpr std::size_t max_cells = 2'000'000;

  /// Covers the mesh's box grown by `margin` (m) with cubic cells of at least `cell_size` (m);
  /// each cell lists every facet whose box, grown by `margin`, overlaps the cell. Throws Error
  /// for a non-positive cell_size or a negative margin. Query points must be in the mesh frame:
  /// for a moving wall, transform them rather than the mesh.
  void build(const FacetMesh& mesh, double cell_size, double margin);

  /// Appends to `out` (without clearing it) each facet whose grown box may lie within
  /// `search_radius` (m) of p, each at most once.
  /// Contract: no facet whose closest distance to p is <= search_radius is ever left out. The
  /// common case search_radius <= margin reads one cell, with no sorting; a larger radius reads
  /// a block of cells and deduplicates the appended range. The list may hold facets farther
  /// away: the caller measures each with FacetMesh::closest_point.
  void candidates(const Vec3& p, double search_radius, std::vector<std::uint32_t>& out) const;

  double cell_size() const { return cell_size_; }
  double margin() const { return margin_; }
  std::array<std::size_t, 3> cell_counts() const { return {nx_, ny_, nz_}; }
  /// Total number of (cell, facet) entries, a measure of the grid's memory.
  std::size_t entry_count() const { return cell_facets_.size(); }

private:
  std::size_t coordinate(double x, double lo, std::size_t n) const;
  std::size_t cell_index(std::size_t ix, std::size_t iy, std::size_t iz) const {
    return (iz * ny_ + iy) * nx_ + ix;
  }
  void append_cell(std::size_t cell, std::vector<std::uint32_t>& out) const;
  // build()'s steps: the cell size and counts over domain_, then the lists of each cell.
  void size_cells(double cell_size);
  void list_facets(const FacetMesh& mesh, const Vec3& pad, double requested_cell_size);
  // The cells a box grown by pad touches, inclusive on both ends.
  struct CellRange {
    std::size_t lo[3];
    std::size_t hi[3];
  };
  CellRange range_of(const FacetMesh::Box& box, const Vec3& pad) const;
  template <class Visit>
  void for_each_cell(const CellRange& r, Visit&& visit) const {
    for (std::size_t iz = r.lo[2]; iz <= r.hi[2]; ++iz) {
      for (std::size_t iy = r.lo[1]; iy <= r.hi[1]; ++iy) {
        for (std::size_t ix = r.lo[0]; ix <= r.hi[0]; ++ix)
          visit(cell_index(ix, iy, iz));
      }
    }
  }

  static constexpr double inf_ = std::numeric_limits<double>::infinity();
  // An empty box until build(), so that queries on an unbuilt grid find nothing.
  FacetMesh::Box domain_{{inf_, inf_, inf_}, {-inf_, -inf_, -inf_}};
  double cell_size_ = 0.0;
  double inv_cell_size_ = 0.0;
  double margin_ = 0.0;
  std::size_t nx_ = 0, ny_ = 0, nz_ = 0;
  std::vector<std::uint32_t> cell_start_; ///< CSR offsets, one per cell plus one
  std::vector<std::uint32_t> cell_facets_;
};

} // namespace granudrum
