// LocalHalo: the halo of a one-process run, which has no other process to hear from: the
// checks and the list rebuild of the one-process step.
#include "granudrum/sim/halo.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/sim/simulation.hpp"

namespace granudrum {

bool LocalHalo::distribute(Simulation& sim) {
  if (sim.particles().empty())
    throw Error("the simulation has no particles");
  return false;
}

StabilityReport LocalHalo::stability(const Simulation& sim) {
  return sim.stability();
}

void LocalHalo::rebuild_lists(Simulation& sim, bool /*migrate*/) {
  sim.rebuild_lists();
}

void LocalHalo::end_step(Simulation& sim) {
  sim.check_state();
}

} // namespace granudrum
