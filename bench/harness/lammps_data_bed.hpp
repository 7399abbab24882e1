// The reader of the peers' settled bed for `granudrum bench --peer-bed` (bench/compare/): a
// LAMMPS data file of a drum centred on z, turned into a granudrum bed.
#pragma once

#include "granudrum/io/bed_file.hpp"

#include <filesystem>
#include <vector>

namespace granudrum::bench {

/// A bed read from a LAMMPS data file (atom_style granular/sphere: id type diameter density x y z)
/// of a drum centred on z, shifted by +length/2 into granudrum's drum (z from 0 to length).
/// `marked` receives the ids (granudrum's, 0-based in file order) of the type-2 particles.
Bed read_lammps_data_bed(const std::filesystem::path& path, double diameter_m, double length_m,
                         int n_facets, std::vector<ParticleId>* marked = nullptr);

} // namespace granudrum::bench
