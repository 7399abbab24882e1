// Halo: what Simulation::prepare and step ask of the run's other processes at their exchange
// points. LocalHalo is one process (nothing to exchange); SlabHalo (parallel/mpi/) is MPI ranks.
#pragma once

#include "granudrum/integrate/stability.hpp"

#include <cstddef>
#include <functional>

namespace granudrum {

class Simulation;

/// The hooks are called a few times per step, never per pair or per particle (docs/ARCHITECTURE.md
/// "The step and its halo"). With other processes every hook is collective: every process calls
/// it, in the same order, and a failure on one becomes an error on all.
class Halo {
public:
  Halo() = default;
  Halo(const Halo&) = delete;
  Halo& operator=(const Halo&) = delete;
  virtual ~Halo() = default;

  // ---- prepare() -------------------------------------------------------------------------------
  /// First: spreads the particles over the processes (ranks: the decomposition, migration,
  /// ghosts and their history records, the clock of a restored run, the shared wet range).
  /// Returns whether the particles carry their forces already (a restored checkpoint's), so
  /// that prepare does not compute them.
  virtual bool distribute(Simulation& sim) = 0;
  /// The stability report of the whole run (checked before the lists are built).
  virtual StabilityReport stability(const Simulation& sim) = 0;
  /// Runs `work` on every process; a throw on any of them becomes an error on all.
  virtual void agree(const char* what, const std::function<void()>& work) = 0;
  /// Builds the lists of the current particles, ghosts included: in prepare (`migrate` false:
  /// distribute placed them) or at a rebuild of the step (`migrate`: ranks first move the
  /// particles that left their slab, rebalance, and exchange the ghosts and history records).
  virtual void rebuild_lists(Simulation& sim, bool migrate) = 0;
  /// Last, after the first forces (ranks: the end-of-step agreement and the liquid).
  virtual void prepared(Simulation& sim) = 0;

  // ---- step() ----------------------------------------------------------------------------------
  /// After the drift: refreshes the ghosts' positions and velocities; returns whether the lists
  /// must be rebuilt on every process, given this one's own decision.
  virtual bool after_drift(Simulation& sim, bool rebuild_here) = 0;
  /// Between the second half-kick and the sweep, only where exchanges(): the ghosts' velocities
  /// and their contact counts, which the sweep of an owned-ghost pair needs.
  virtual void after_second_kick(Simulation& sim) = 0;
  /// Between the reverse half of the owned pairs' sweep and the rest, only where exchanges():
  /// the ghosts' velocities after their owners' reverse half, which the owned-ghost pairs need.
  virtual void between_sweep_halves(Simulation& sim) = 0;
  /// Last: the state checks (ranks: agreed over all of them) and the liquid redistribution where
  /// it is not done in the force evaluation.
  virtual void end_step(Simulation& sim) = 0;

  // ---- queries ---------------------------------------------------------------------------------
  /// Whether there are other processes. Then the second half-kick and the sweep are three passes
  /// with after_second_kick and between_sweep_halves between (one pass on one process), and the
  /// liquid is redistributed by end_step, together, rather than inside the force evaluation.
  virtual bool exchanges() const = 0;
  /// Particles [0, owned) of the simulation's `particle_count` are owned here, the rest ghosts.
  virtual std::size_t owned_count(std::size_t particle_count) const = 0;
};

/// One process: every particle owned, no ghosts, no messages; the one-process step.
class LocalHalo final : public Halo {
public:
  bool distribute(Simulation& sim) override;
  StabilityReport stability(const Simulation& sim) override;
  void agree(const char* /*what*/, const std::function<void()>& work) override { work(); }
  void rebuild_lists(Simulation& sim, bool migrate) override;
  void prepared(Simulation& /*sim*/) override {}
  bool after_drift(Simulation& /*sim*/, bool rebuild_here) override { return rebuild_here; }
  void after_second_kick(Simulation& /*sim*/) override {}
  void between_sweep_halves(Simulation& /*sim*/) override {}
  void end_step(Simulation& sim) override;
  bool exchanges() const override { return false; }
  std::size_t owned_count(std::size_t particle_count) const override { return particle_count; }
};

} // namespace granudrum
