// The exact state of a one-process Simulation for checkpoints (magic "GNDS"): particles, lists,
// histories, wall angles, time and counters, so that a resumed run continues bit for bit.
#pragma once

#include "granudrum/core/binary_io.hpp"

namespace granudrum {

class Simulation;

/// Writes the state of `sim` (one process: a simulation with ghosts is refused).
void save_simulation_state(BinaryWriter& out, const Simulation& sim);
/// Reads a state into `sim`, built with the same parameters and walls as the one that saved it;
/// it then continues bit for bit as that one. An Error naming the offset when the bytes do not
/// match the run (version, dt, walls, list sizes).
void load_simulation_state(BinaryReader& in, Simulation& sim);

} // namespace granudrum
