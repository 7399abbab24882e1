// UnionFind: disjoint sets over the indices 0..n-1 (path halving, union by size), used to group
// wet particles connected by active liquid bridges into clusters (docs/study.md §7).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace granudrum {

/// Disjoint-set forest. Indices are stored as 32 bits, which halves the memory traffic against
/// size_t and covers any set of particles (ParticleId is 32 bits too). Once sized, reset() to
/// the same or a smaller n reuses the storage, so running it every sample allocates nothing.
class UnionFind {
public:
  UnionFind() = default;
  explicit UnionFind(std::size_t n) { reset(n); }

  /// Makes n singletons {0}, ..., {n-1}. Throws Error when n does not fit in 32 bits.
  void reset(std::size_t n);

  /// Number of elements.
  std::size_t size() const { return parent_.size(); }
  /// Number of disjoint sets.
  std::size_t set_count() const { return sets_; }

  /// Representative of x's set. Path halving (every node on the way points to its grandparent)
  /// keeps the trees flat in one pass and without recursion.
  std::size_t find(std::size_t x) {
    std::uint32_t i = static_cast<std::uint32_t>(x);
    while (parent_[i] != i) {
      parent_[i] = parent_[parent_[i]];
      i = parent_[i];
    }
    return i;
  }

  /// Merges the sets of a and b; returns false when they were already one set. The smaller
  /// tree goes under the larger, so trees stay O(log n) deep even before path halving.
  bool unite(std::size_t a, std::size_t b);

  /// Number of elements in x's set.
  std::size_t size_of(std::size_t x) { return size_[find(x)]; }

  bool same(std::size_t a, std::size_t b) { return find(a) == find(b); }

private:
  std::vector<std::uint32_t> parent_;
  std::vector<std::uint32_t> size_; // valid at representatives only
  std::size_t sets_ = 0;
};

} // namespace granudrum
