// DistributedSimulation: one MPI rank's part of a run cut into slabs along the drum axis: a
// Simulation of its owned particles and their ghosts with a SlabHalo; the gathers and states.
#pragma once

#include "granudrum/io/portable_state.hpp"
#include "granudrum/parallel/mpi/slab_halo.hpp"
#include "granudrum/sim/simulation.hpp"

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <mpi.h>

namespace granudrum {

/// Refuses what the distributed step cannot run yet: substeps of the sweep (docs/mpi.md), with
/// the key and the way out. DistributedSimulation and DistributedDrumEngine both check it.
void require_no_sweep_substeps(const SimulationParameters& params);

/// Every call but the accessors and add_wall is collective: every rank calls it, in the same
/// order. The step is the one-process step (docs/models.md) with ghosts, LAMMPS-style "newton
/// off" (docs/mpi.md): a pair of an owned particle and a ghost is computed on both ranks, each
/// keeping the force on its own particle; the dissipative sweep handles such pairs in the middle
/// of its symmetric order (last of the reverse half, first of the forward pass), in id order,
/// identically on both ranks, so that their history (tangential spring, bridge) stays the same
/// bits on both and the whole is one symmetric Gauss-Seidel sweep of all pairs in another order
/// than one process's. A failure on one rank becomes an error on every rank. The step is
/// Simulation::step itself: its SlabHalo does the messages at the step's exchange points.
class DistributedSimulation {
public:
  /// `particles`: this rank's starting share, any split (all on rank 0 and none elsewhere is
  /// fine); ids must be unique over the ranks. Every rank passes the same parameters. The
  /// implicit dissipative scheme only.
  DistributedSimulation(MPI_Comm comm, ParticleStore particles, SimulationParameters params,
                        DistributedSettings settings = {});
  /// Continues a run from this rank's share of a portable state (e.g. the whole state on rank 0
  /// and only its clock elsewhere): the records must belong to the share's particles, the clock
  /// must be the same on every rank. With `forces_from_state` the first step uses the saved
  /// forces and torques (a checkpoint: prepare does not recompute them); without, prepare
  /// computes them (the particles were changed, e.g. wetted).
  DistributedSimulation(MPI_Comm comm, PortableState share, SimulationParameters params,
                        bool forces_from_state, DistributedSettings settings = {});

  /// Adds a rigid wall (the same walls on every rank, before the first step); returns its index.
  std::size_t add_wall(Wall wall) { return sim_.add_wall(std::move(wall)); }

  /// Decomposes, migrates, exchanges the ghosts, builds the lists and computes the first forces
  /// (done by the first step otherwise; once).
  void prepare();
  void step();
  void run(std::uint64_t steps);

  /// This rank's simulation: particles [0, owned()) are owned here, the rest are ghosts.
  const Simulation& simulation() const { return sim_; }
  std::size_t owned() const { return sim_.owned_count(); }
  int rank() const { return halo_.rank(); }
  int size() const { return halo_.size(); }
  /// The decomposition (after prepare).
  const SlabDecomposition& slabs() const { return halo_.slabs(); }
  /// The halo width (m): the largest interaction reach, fixed at prepare.
  double halo_width_m() const { return halo_.halo_width_m(); }
  const DistributedStats& stats() const { return halo_.stats(); }

  /// Collective: the whole run's portable state on rank 0 (in canonical order); the other ranks
  /// get its clock only.
  PortableState export_state();
  /// Collective: migrates every particle to the rank owning its position (with the current cuts)
  /// and hands this rank's share over as a portable state (owned particles, the records they
  /// own, the clock, the cuts). The simulation is spent: a new one continues from the shares
  /// (the canonical restart of docs/mpi.md).
  PortableState release_local_state();
  /// Collective: every particle (all fields, by id) in `all` on rank 0; `all` is emptied elsewhere.
  void gather_particles(ParticleStore& all);
  /// Collective: the bridged pairs (owner id, other id), each once, on rank 0; emptied elsewhere.
  void gather_bridged_pairs(std::vector<std::pair<ParticleId, ParticleId>>& pairs);
  /// Collective: the stability report of the whole run (the lightest and smallest particles and
  /// the stiffest liquid terms over all ranks).
  StabilityReport stability();

  // Sums over the ranks (collective), each in rank order, so every rank gets the same bits.
  std::size_t global_count();
  /// Liquid in bridges (each bridge once, by the rank owning its owner particle) and on the
  /// unbridged wet particles.
  LiquidBalance liquid_balance();
  Energies energies();
  /// Total linear momentum sum m v of the owned particles (kg m/s).
  Vec3 momentum();
  /// Overlapping pairs (each once).
  std::size_t pair_contacts();
  /// Particle-facet contacts.
  std::size_t wall_contacts();

private:
  /// Every rank's bytes, concatenated in rank order, on rank 0 (empty elsewhere); timed as
  /// communication.
  std::string gather_bytes(const std::string& mine);

  MPI_Comm comm_;
  Simulation sim_;
  SlabHalo& halo_; ///< sim_'s halo
  bool released_ = false;
};

} // namespace granudrum
