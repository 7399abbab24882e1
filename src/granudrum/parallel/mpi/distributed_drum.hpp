// The drum run on MPI ranks: MpiRunComm (the processes of the run: rank 0 writes, failures and
// stop requests agreed) and DistributedDrumEngine (a DistributedSimulation behind DrumEngine),
// so that `granudrum run` under mpirun is the one-process run with the same outputs.
#pragma once

#include "granudrum/parallel/mpi/distributed_simulation.hpp"
#include "granudrum/sim/drum_engine.hpp"

#include <array>
#include <memory>
#include <mpi.h>
#include <optional>

namespace granudrum {

class MpiRunComm final : public RunComm {
public:
  explicit MpiRunComm(MPI_Comm comm, DistributedSettings settings = {});
  int ranks() const override { return size_; }
  bool writer() const override { return rank_ == 0; }
  void on_writer(const std::function<void()>& work) override;
  void broadcast(std::string& bytes) override;
  bool any(bool flag) override;
  std::unique_ptr<DrumEngine> make_engine(ParticleStore particles,
                                          const SimulationParameters& params, Wall drum) override;

private:
  MPI_Comm comm_;
  DistributedSettings settings_;
  int rank_ = 0, size_ = 1;
};

/// One rank's engine. Until prepare() every rank holds the whole bed (the same on all); then a
/// DistributedSimulation holds this rank's slab. Checkpoints are portable states gathered on
/// rank 0. Each run() starts with a canonical restart: the particles migrate to the ranks that
/// own their positions, each rank continues from its share in id order with fresh lists and
/// the history put back by ids — exactly the start of a run resumed from a checkpoint taken
/// there on the same number of ranks, so that a stopped and resumed run is bit-identical to an
/// uninterrupted one (docs/mpi.md). It costs about one neighbour rebuild per call. Wetting
/// during the run is done on rank 0's gathered particles.
class DistributedDrumEngine final : public DrumEngine {
public:
  DistributedDrumEngine(MpiRunComm& processes, MPI_Comm comm, ParticleStore particles,
                        const SimulationParameters& params, Wall drum,
                        DistributedSettings settings);

  void modify_particles(const std::function<void(ParticleStore&)>& change) override;
  void prepare() override;
  void run(std::uint64_t steps) override;
  std::uint64_t step_count() const override;
  double time() const override;
  std::size_t particle_count() const override { return particle_count_; }
  const ParticleStore* gather_particles() override;
  void gather_bonds(std::vector<GranuleTracker::Bond>& bonds) override;
  Energies energies() override;
  LiquidBalance liquid_balance() override;
  std::size_t pair_contacts() override;
  std::size_t wall_contacts() override;
  StabilityReport stability() override;
  const Wall& drum_wall() const override;
  void save_state(BinaryWriter& out) override;
  void load_state(BinaryReader& in) override;
  bool save_failed_state(BinaryWriter& out) const override;
  const std::optional<Diagnostic>& diagnostic() const override;
  double phase_seconds(Phase phase) const override;
  std::uint64_t neighbor_builds() const override;
  void describe(nlohmann::json& summary) const override;

  /// This rank's simulation (after prepare).
  const DistributedSimulation& distributed() const;

private:
  /// Replaces the simulation by one continued from this rank's `share`, the old one's timers
  /// and counters added to the totals.
  void continue_from(PortableState share, bool forces_from_state);
  /// Continues from `state` (whole on rank 0, the clock elsewhere).
  void restart_from(PortableState state, bool forces_from_state);
  /// The canonical restart from the ranks' own shares.
  void restart_canonical();

  MpiRunComm& processes_;
  MPI_Comm comm_;
  SimulationParameters params_;
  Wall drum_;
  DistributedSettings settings_;
  int rank_ = 0, size_ = 1;
  std::size_t particle_count_ = 0;
  std::optional<ParticleStore> whole_bed_; ///< until prepare: the whole bed, on every rank
  std::unique_ptr<DistributedSimulation> sim_;
  ParticleStore gathered_;
  std::vector<std::pair<ParticleId, ParticleId>> pairs_;
  std::optional<Diagnostic> no_diagnostic_;
  // Totals of the simulations replaced at checkpoints and wettings.
  std::array<double, static_cast<std::size_t>(Phase::Count)> retired_phase_seconds_{};
  std::uint64_t retired_builds_ = 0;
  DistributedStats retired_stats_;
  std::uint64_t restarts_ = 0;
  bool canonical_ = false; ///< the simulation is a canonical restart that has not stepped yet
};

} // namespace granudrum
