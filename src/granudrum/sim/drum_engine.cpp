// The one-process drum engine and the default (one-process) RunComm.
#include "granudrum/sim/drum_engine.hpp"

#include "granudrum/io/simulation_state.hpp"

namespace granudrum {

std::unique_ptr<DrumEngine> RunComm::make_engine(ParticleStore particles,
                                                 const SimulationParameters& params, Wall drum) {
  return std::make_unique<LocalDrumEngine>(std::move(particles), params, std::move(drum));
}

LocalDrumEngine::LocalDrumEngine(ParticleStore particles, const SimulationParameters& params,
                                 Wall drum)
    : sim_(std::move(particles), params) {
  sim_.add_wall(std::move(drum));
}

void LocalDrumEngine::modify_particles(const std::function<void(ParticleStore&)>& change) {
  change(sim_.particles());
  sim_.invalidate_lists();
  sim_.prepare(); // e.g. the bridges of the wet particles in contact form now
}

void LocalDrumEngine::gather_bonds(std::vector<GranuleTracker::Bond>& bonds) {
  bonds.clear();
  const auto ids = sim_.particles().id();
  const auto history = sim_.pair_history();
  for (const WetSlot& w : sim_.wet_slots()) {
    if (history[w.slot].bridged())
      bonds.push_back({ids[w.i], ids[w.j]});
  }
}

void LocalDrumEngine::load_state(BinaryReader& in) {
  // The exact state of a one-process run, or the portable state of a distributed one.
  if (PortableState::next_is_portable(in))
    sim_.restore(PortableState::load(in));
  else
    load_simulation_state(in, sim_);
}

void LocalDrumEngine::save_state(BinaryWriter& out) {
  save_simulation_state(out, sim_);
}

bool LocalDrumEngine::save_failed_state(BinaryWriter& out) const {
  save_simulation_state(out, sim_);
  return true;
}

} // namespace granudrum
