// DrumEngine and RunComm: what a drum run (sim/drum_run) needs of the engine that turns the drum
// and of the processes it runs on: one process (a Simulation, the default) or the ranks of an
// MPI job (parallel/mpi/distributed_drum), so that the run, its outputs and checkpoints are one
// code for both.
#pragma once

#include "granudrum/analysis/granule_tracker.hpp"
#include "granudrum/core/binary_io.hpp"
#include "granudrum/core/timer.hpp"
#include "granudrum/sim/simulation.hpp"

#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace granudrum {

/// The engine of one drum run. Calls marked collective are made by every process of the run,
/// in the same order; results marked "on the writer" are only there (the process that writes
/// the outputs: the one process, or rank 0).
class DrumEngine {
public:
  virtual ~DrumEngine() = default;

  /// Collective. Runs `change` on the whole particle store and rebuilds the lists and forces
  /// (wetting). Before prepare() every process holds the whole bed and runs it (it must then be
  /// deterministic); afterwards the writer runs it on the gathered particles.
  virtual void modify_particles(const std::function<void(ParticleStore&)>& change) = 0;
  /// Collective: lists and first forces (a no-op after load_state).
  virtual void prepare() = 0;
  /// Collective.
  virtual void run(std::uint64_t steps) = 0;
  virtual std::uint64_t step_count() const = 0;
  virtual double time() const = 0;
  /// All particles of the run (on every process).
  virtual std::size_t particle_count() const = 0;

  /// Collective: every particle, on the writer (nullptr elsewhere); valid until the next call.
  virtual const ParticleStore* gather_particles() = 0;
  /// Collective: the bridged pairs, by ids, each once, on the writer (empty elsewhere).
  virtual void gather_bonds(std::vector<GranuleTracker::Bond>& bonds) = 0;
  // Collective sums over the run, on every process.
  virtual Energies energies() = 0;
  virtual LiquidBalance liquid_balance() = 0;
  virtual std::size_t pair_contacts() = 0;
  virtual std::size_t wall_contacts() = 0;
  /// Collective: the stability report of the whole run.
  virtual StabilityReport stability() = 0;
  /// The drum (the same on every process).
  virtual const Wall& drum_wall() const = 0;

  /// Collective: the engine's part of a checkpoint, written into `out` on the writer. One
  /// process writes its exact state (the resumed run is bit-identical); the distributed engine
  /// writes the portable state (docs/mpi.md).
  virtual void save_state(BinaryWriter& out) = 0;
  /// Collective: every process reads the same bytes; either kind of state is accepted, so a run
  /// continues on another number of processes.
  virtual void load_state(BinaryReader& in) = 0;
  /// After a SimulationError: this process's failed state, if it can save one (writer).
  virtual bool save_failed_state(BinaryWriter& out) const = 0;
  /// This process's diagnostic of the last SimulationError, if it found the failure.
  virtual const std::optional<Diagnostic>& diagnostic() const = 0;

  /// Seconds in each phase of the step (the writer's own, for the summary).
  virtual double phase_seconds(Phase phase) const = 0;
  virtual std::uint64_t neighbor_builds() const = 0;
  /// Adds what the engine wants in summary.json (e.g. "mpi": ranks, imbalance, messages).
  virtual void describe(nlohmann::json& summary) const { (void)summary; }
};

/// The processes of a run. The default is one process: nothing to share.
class RunComm {
public:
  virtual ~RunComm() = default;
  virtual int ranks() const { return 1; }
  /// The process that reads the inputs and writes the outputs.
  virtual bool writer() const { return true; }
  /// Collective: runs `work` on the writer only. When it throws, the writer rethrows it and every
  /// other process throws PeerStopped, so that no process waits for one that stopped.
  virtual void on_writer(const std::function<void()>& work) { work(); }
  /// Collective: the writer's `bytes` to every process.
  virtual void broadcast(std::string& bytes) { (void)bytes; }
  /// Collective: whether any process passes true.
  virtual bool any(bool flag) { return flag; }
  /// The engine of a run of these particles (every process passes the same) with the drum.
  virtual std::unique_ptr<DrumEngine> make_engine(ParticleStore particles,
                                                  const SimulationParameters& params, Wall drum);
};

/// One process: a Simulation.
class LocalDrumEngine final : public DrumEngine {
public:
  LocalDrumEngine(ParticleStore particles, const SimulationParameters& params, Wall drum);

  void modify_particles(const std::function<void(ParticleStore&)>& change) override;
  void prepare() override { sim_.prepare(); }
  void run(std::uint64_t steps) override { sim_.run(steps); }
  std::uint64_t step_count() const override { return sim_.step_count(); }
  double time() const override { return sim_.time(); }
  std::size_t particle_count() const override { return sim_.particles().size(); }
  const ParticleStore* gather_particles() override { return &sim_.particles(); }
  void gather_bonds(std::vector<GranuleTracker::Bond>& bonds) override;
  Energies energies() override { return sim_.energies(); }
  LiquidBalance liquid_balance() override { return sim_.liquid_balance(); }
  std::size_t pair_contacts() override { return sim_.pair_contacts(); }
  std::size_t wall_contacts() override { return sim_.wall_contacts(); }
  StabilityReport stability() override { return sim_.stability(); }
  const Wall& drum_wall() const override { return sim_.walls()[0]; }
  void save_state(BinaryWriter& out) override;
  void load_state(BinaryReader& in) override;
  bool save_failed_state(BinaryWriter& out) const override;
  const std::optional<Diagnostic>& diagnostic() const override { return sim_.diagnostic(); }
  double phase_seconds(Phase phase) const override { return sim_.timers().seconds(phase); }
  std::uint64_t neighbor_builds() const override { return sim_.neighbor_list().builds(); }

  const Simulation& simulation() const { return sim_; }

private:
  Simulation sim_;
};

} // namespace granudrum
