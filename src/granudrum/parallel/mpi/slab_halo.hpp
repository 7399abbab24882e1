// SlabHalo: the halo of one MPI rank of a run cut into slabs along the drum axis: the messages
// between neighbour ranks and the collectives at the exchange points of Simulation's step.
#pragma once

#include "granudrum/io/portable_state.hpp"
#include "granudrum/parallel/local_domain.hpp"
#include "granudrum/parallel/mpi/slab_exchange.hpp"
#include "granudrum/parallel/slab_decomposition.hpp"
#include "granudrum/sim/halo.hpp"

#include <chrono>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include <mpi.h>

namespace granudrum {

struct DistributedSettings {
  SlabAxis axis = SlabAxis::z;      ///< the drum axis
  double rebalance_threshold = 1.1; ///< rebalance at a rebuild when max / mean owned exceeds it
  /// The starting cuts (m, ranks - 1 of them); empty: balanced by particle count.
  std::vector<double> initial_cuts_m;
};

/// What the distributed run did, as seen from this rank.
struct DistributedStats {
  std::uint64_t rebuilds = 0;   ///< collective neighbour rebuilds (each with a migration)
  std::uint64_t sent = 0;       ///< particles this rank sent in migrations
  std::uint64_t rebalances = 0; ///< rebuilds at which the cuts were moved
  double imbalance = 1.0;       ///< max owned / mean owned after the last rebuild
  double max_imbalance = 1.0;   ///< the largest imbalance met at a rebuild, before rebalancing
  double comm_seconds = 0.0;    ///< wall time of this rank in messages and collectives (s)
};

/// Times a scope into a seconds counter (DistributedStats::comm_seconds).
class CommTimer {
public:
  explicit CommTimer(double& seconds)
      : seconds_(seconds), start_(std::chrono::steady_clock::now()) {}
  ~CommTimer() {
    seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  CommTimer(const CommTimer&) = delete;
  CommTimer& operator=(const CommTimer&) = delete;

private:
  double& seconds_;
  std::chrono::steady_clock::time_point start_;
};

/// The Simulation it serves holds the owned particles and the ghosts (its store); the domain
/// borrows the store for the messages (a swap of vectors, no copy) and keeps the history
/// records between a rebuild's collection and the new lists. The decomposition is made at the
/// first prepare and kept up by the rebuilds (migration, rebalance). The implicit dissipative
/// scheme only (DistributedSimulation checks).
class SlabHalo final : public Halo {
public:
  /// `domain`: this rank's starting share (owned particles and their records). A `restored_clock`
  /// is set on the simulation at the first prepare (when its walls are known); with
  /// `forces_from_state` that prepare keeps the particles' saved forces.
  SlabHalo(MPI_Comm comm, LocalDomain domain, DistributedSettings settings,
           std::optional<RunClock> restored_clock = std::nullopt, bool forces_from_state = false);

  bool distribute(Simulation& sim) override;
  StabilityReport stability(const Simulation& sim) override;
  void agree(const char* what, const std::function<void()>& work) override;
  void rebuild_lists(Simulation& sim, bool migrate) override;
  void prepared(Simulation& sim) override { end_step(sim); }
  bool after_drift(Simulation& sim, bool rebuild_here) override;
  void after_second_kick(Simulation& sim) override;
  void between_sweep_halves(Simulation& sim) override;
  void end_step(Simulation& sim) override;
  bool exchanges() const override { return true; }
  std::size_t owned_count(std::size_t /*particle_count*/) const override { return owned_; }

  // ---- For DistributedSimulation's gathers and portable states --------------------------------
  int rank() const { return exchange_.rank(); }
  int size() const { return exchange_.size(); }
  /// The decomposition (after the first prepare).
  const SlabDecomposition& slabs() const;
  /// The halo width (m): the largest interaction reach, fixed at the first prepare.
  double halo_width_m() const { return halo_m_; }
  const DistributedStats& stats() const { return stats_; }
  /// The communication time counter, for a CommTimer.
  double& comm_seconds() { return stats_.comm_seconds; }
  /// Moves every owned particle, with the records it owns, to the rank owning its position
  /// (with the current cuts) and leaves the records in domain(); the ghosts are dropped.
  void migrate_all(Simulation& sim);
  LocalDomain& domain() { return domain_; }
  /// Every rank's values, summed in rank order on every rank: the same bits everywhere, whatever
  /// reduction algorithm the MPI library picks.
  std::vector<double> gather_sum(std::span<const double> mine);

private:
  /// The figures every rank must share, reduced over all of them at the first prepare.
  struct GlobalFigures {
    double max_radius_m = 0.0;
    double wet_range_m = 0.0; ///< rupture distance of the largest bridge of the smallest particles
    double lo_m = 0.0, hi_m = 0.0; ///< extent along the axis
  };
  GlobalFigures global_figures(const Simulation& sim);
  /// The slabs (uniform or the starting cuts) and the halo width.
  void decompose(const Simulation& sim, const GlobalFigures& figures);
  /// Hands the particles to the simulation and spreads them: balance, migration, ghosts.
  void spread(Simulation& sim);
  /// The exchange of a rebuild: the history to records, migration, rebalance, ghosts, records.
  void exchange_for_rebuild(Simulation& sim);
  /// Runs `f` with the simulation's particle store lent to the domain.
  template <class F>
  void with_domain(Simulation& sim, F&& f);
  /// Runs `f` on every rank; a throw on any rank becomes an error on all (the thrower's own).
  template <class F>
  void agreed(const char* what, F&& f);
  void redistribute_liquid(Simulation& sim);

  MPI_Comm comm_;
  SlabExchange exchange_;
  LocalDomain domain_;
  DistributedSettings settings_;
  std::optional<SlabDecomposition> slabs_;
  double halo_m_ = 0.0;
  std::size_t owned_ = 0;
  std::optional<RunClock> restored_clock_; ///< set on the simulation at the first prepare
  bool forces_from_state_ = false;
  DistributedStats stats_;
  std::vector<double> values_; ///< scratch of the ghost value exchange
};

} // namespace granudrum
