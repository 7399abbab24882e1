// LiquidBridges: the liquid bookkeeping of a run's bridges (docs/study.md §3): the wet-wet slots
// of the neighbour list, when the bridge volumes must be redistributed, and the redistribution
// on one process or in the pieces that the ranks of a distributed run share (docs/mpi.md).
#pragma once

#include "granudrum/contact/contact_state.hpp"
#include "granudrum/liquid/bridge_liquid.hpp"
#include "granudrum/liquid/liquid_model.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

namespace granudrum {

/// One rank's share of the global liquid distribution (docs/mpi.md): the liquid of its owned wet
/// particles that hold at least one bridge, and the bridges it owns (VerletList::owns).
struct LiquidShare {
  double pool_m3 = 0.0;
  std::uint64_t bridges = 0;
};

/// The bridges live in the pair history (ContactState::bridge_volume); this holds which slots
/// are wet-wet pairs and whether their volumes are due. Particles [0, owned) are owned, the rest
/// ghosts (all owned on one process).
class LiquidBridges {
public:
  explicit LiquidBridges(const LiquidParameters& params) : params_(params) {}

  /// The wet-wet slots of a new neighbour list (CSR `offsets`, `neighbors`); the volumes are
  /// then due.
  void rebuild_slots(std::span<const std::uint32_t> offsets,
                     std::span<const std::uint32_t> neighbors, std::span<const std::uint8_t> wet);
  std::span<const WetSlot> slots() const { return slots_; }

  /// Largest gap at which the neighbour list keeps a wet-wet pair beyond contact (m): fixed, or
  /// from the largest liquid of a wet particle (every rank of a distributed run fixes one).
  double wet_range(const ParticleStore& particles) const;
  void fix_wet_range(double wet_range_m) { fixed_wet_range_ = wet_range_m; }

  /// A bridge formed or broke (or the lists were rebuilt) since the last redistribution.
  bool pending() const { return pending_; }
  void mark_pending() { pending_ = true; }
  /// The volumes in the history are current (they came with a checkpoint).
  void mark_current() { pending_ = false; }

  /// One process: every bridge's volume from the liquid of the particles (the run's mode).
  void redistribute(std::span<ContactState> history, std::span<const double> liquid_volume);
  /// The owned share of the liquid held in bridges (owner owned) and on owned wet particles
  /// without a bridge (a bridge to a ghost counts).
  LiquidBalance balance(std::span<const ContactState> history, std::span<const std::uint8_t> wet,
                        std::span<const double> liquid_volume, std::size_t owned) const;
  /// This rank's share of the global distribution; also counts each particle's bridges.
  LiquidShare share(std::span<const ContactState> history, std::span<const double> liquid_volume,
                    std::size_t owned);
  /// Global mode: every bridge gets V_b (m^3).
  void set_bridge_volume(std::span<ContactState> history, double v_b_m3);
  /// Local mode: V_b = V_li/n_i + V_lj/n_j with each particle's bridge count (`counts`).
  void set_local_bridge_volumes(std::span<ContactState> history,
                                std::span<const double> liquid_volume,
                                std::span<const double> counts);
  /// Each particle's bridges (of the last share()).
  std::span<const std::uint32_t> bridge_counts() const { return bridge_count_; }
  /// The smallest volume of a bridge, or `start` when it is smaller or none exists (m^3).
  double smallest_bridge_volume(std::span<const ContactState> history, double start) const;

private:
  LiquidParameters params_;
  std::vector<WetSlot> slots_;
  std::vector<std::uint32_t> bridge_count_;
  bool pending_ = false;
  std::optional<double> fixed_wet_range_;
};

} // namespace granudrum
