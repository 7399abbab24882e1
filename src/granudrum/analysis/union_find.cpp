// UnionFind: sizing and merging of the disjoint-set forest.
#include "granudrum/analysis/union_find.hpp"

#include "granudrum/core/error.hpp"

#include <algorithm>
#include <fmt/format.h>
#include <limits>
#include <numeric>
#include <utility>

namespace granudrum {

void UnionFind::reset(std::size_t n) {
  if (n > std::numeric_limits<std::uint32_t>::max()) {
    throw Error(fmt::format("UnionFind: {} elements do not fit its 32-bit indices", n));
  }
  // resize() within the capacity already held does not allocate.
  parent_.resize(n);
  size_.resize(n);
  std::iota(parent_.begin(), parent_.end(), std::uint32_t{0});
  std::fill(size_.begin(), size_.end(), std::uint32_t{1});
  sets_ = n;
}

bool UnionFind::unite(std::size_t a, std::size_t b) {
  std::size_t ra = find(a);
  std::size_t rb = find(b);
  if (ra == rb)
    return false;
  if (size_[ra] < size_[rb])
    std::swap(ra, rb);
  parent_[rb] = static_cast<std::uint32_t>(ra);
  size_[ra] += size_[rb];
  --sets_;
  return true;
}

} // namespace granudrum
