// The bench cases of bench.hpp over MPI ranks: the same beds, configuration and wetting,
// stepped by DistributedSimulation, timed on every rank and reduced to one result on rank 0.
#pragma once

#include "granudrum/parallel/mpi/distributed_simulation.hpp"
#include "granudrum/sim/simulation.hpp"
#include "harness/bench.hpp"

#include <functional>
#include <vector>

#include <mpi.h>

namespace granudrum::bench {

/// Runs every selected case (bench::selected_cases) on the ranks of `comm`; collective: every
/// rank calls it with the same options. Rank 0 alone prepares each bed (bench::prepare_bed: so
/// only it fills or writes the cache), wets it and sends each rank its slab (equal counts along
/// the axis) before any timing; every rank builds the same case configuration and the drum
/// wall. Each repeat is a fresh DistributedSimulation (implicit scheme): warm-up, then the timed
/// steps between two MPI_Barriers, with the run's sampling (energies, speed, surface angle,
/// liquid, reduced over the ranks) timed as `output`.
///
/// Returns the results on rank 0 (`on_result` sees each one there, as soon as its case is
/// done); on the other ranks the results hold the case name, ranks and `error` only. A
/// SimulationError on any rank (an engine guard, a particle that left the drum) becomes the
/// case's `error` on every rank, with every failing rank's own message, and the other cases
/// still run. Any other failure (a bad bed file, a configuration error) is thrown as an Error
/// on every rank alike. A failure inside the engine that the engine does not agree over the
/// ranks (an allocation failure in a force loop) leaves the others waiting: a program should
/// MPI_Abort when this throws anything on one rank only.
std::vector<BenchResult>
run_bench_distributed(MPI_Comm comm, const BenchOptions& options,
                      const std::function<void(const BenchResult&)>& on_result = {});

/// The active bridges of every rank (DistributedSimulation::gather_bridged_pairs: each bridge
/// once), on rank 0 in rank order; empty on the other ranks. Collective.
std::vector<BridgedPair> gather_bridged_pairs(DistributedSimulation& sim);

} // namespace granudrum::bench
