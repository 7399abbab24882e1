// DissipativePairList: one thread's pairs for the dissipative sweep, in fixed chunks that are kept
// from step to step, so that a growing list never copies itself nor holds twice its size.
#pragma once

#include "granudrum/integrate/dissipative_step.hpp"

#include <algorithm>
#include <cstddef>
#include <memory>
#include <span>
#include <vector>

namespace granudrum {

/// A list the force loop appends to and the sweep walks in order. A std::vector would double
/// its capacity as a bed's contacts grow (a pair record is 240 bytes, about one per particle in
/// a dense bed): up to half of it unused and, while it grows, old and new copies side by side
/// (docs/ARCHITECTURE.md, "Contact history").
class DissipativePairList {
public:
  static constexpr std::size_t chunk_pairs = 2048;

  void clear() { size_ = 0; }
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }

  void push_back(const DissipativePair& p) {
    if (size_ == chunks_.size() * chunk_pairs)
      chunks_.push_back(std::make_unique_for_overwrite<DissipativePair[]>(chunk_pairs));
    chunks_[size_ / chunk_pairs][size_ % chunk_pairs] = p;
    ++size_;
  }
  /// The pairs of chunk k, in the order they were added.
  std::span<const DissipativePair> chunk(std::size_t k) const {
    const std::size_t first = k * chunk_pairs;
    return {chunks_[k].get(), std::min(chunk_pairs, size_ - first)};
  }
  std::size_t chunk_count() const { return (size_ + chunk_pairs - 1) / chunk_pairs; }
  /// f(pair) for every pair, in order.
  template <class F>
  void for_each(F&& f) const {
    for (std::size_t k = 0; k < chunk_count(); ++k) {
      for (const DissipativePair& p : chunk(k))
        f(p);
    }
  }
  /// f(span) for each chunk's pairs, in order.
  template <class F>
  void for_each_chunk(F&& f) const {
    for (std::size_t k = 0; k < chunk_count(); ++k)
      f(chunk(k));
  }

private:
  std::vector<std::unique_ptr<DissipativePair[]>> chunks_;
  std::size_t size_ = 0;
};

/// The two passes of the sweep over a chunked list: the reverse half from the last pair to the
/// first (over h = dt / substeps), the forward pass in order (the whole
/// sweep in the middle substep, the normal decay of the network in the others); apply_dissipation
/// is both, as over one span. A sweep over
/// several lists runs the reverse halves of the lists last to first, then the forward passes
/// first to last, so that the whole stays one symmetric composition (docs/models.md).
inline void apply_reverse_half_decay(const DissipativePairList& pairs,
                                     const DissipativeState& state, double dt,
                                     SweepSubstep substep = {}) {
  for (std::size_t k = pairs.chunk_count(); k-- > 0;)
    apply_reverse_half_decay(pairs.chunk(k), state, dt, substep);
}
inline void apply_forward_sweep(const DissipativePairList& pairs, const DissipativeState& state,
                                double dt, SweepSubstep substep = {}) {
  pairs.for_each_chunk([&](std::span<const DissipativePair> c) {
    if (substep.middle())
      apply_forward_sweep(c, state, dt, substep);
    else
      apply_forward_normal(c, state, dt, substep);
  });
}
inline void apply_dissipation(const DissipativePairList& pairs, const DissipativeState& state,
                              double dt, SweepSubstep substep = {}) {
  apply_reverse_half_decay(pairs, state, dt, substep);
  apply_forward_sweep(pairs, state, dt, substep);
}
/// The explicit dashpots over a chunked list, chunk after chunk.
inline void add_explicit_damping(const DissipativePairList& pairs, std::span<const Vec3> velocity,
                                 std::span<const Vec3> angular_velocity, std::span<Vec3> force,
                                 std::span<Vec3> torque) {
  pairs.for_each_chunk([&](std::span<const DissipativePair> c) {
    add_explicit_damping(c, velocity, angular_velocity, force, torque);
  });
}

} // namespace granudrum
