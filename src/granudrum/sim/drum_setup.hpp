// The drum of docs/study.md §5 as a Wall, its sizing from a target fill level, and the filling
// procedure: random non-overlapping insertion, pouring under gravity and settling.
#pragma once

#include "granudrum/core/error.hpp"
#include "granudrum/core/rng.hpp"
#include "granudrum/sim/simulation.hpp"

#include <atomic>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace granudrum {

struct DrumGeometry {
  double diameter_m = 0.0;
  double length_m = 0.0;
  int n_facets = 96;
  double omega_rad_s = 0.0; ///< about +z (counter-clockwise seen from +z)
  /// An STL mesh used instead of the faceted cylinder (lifters, baffles, other shapes); it turns
  /// about the z axis like the drum. diameter_m and length_m still bound the insertion region.
  std::string stl_file;
  double stl_scale_to_m = 1.0;
};

/// omega = sqrt(2 g Fr / d_c), from Fr = omega^2 d_c / (2 g) (docs/study.md §5).
double omega_from_froude(double froude, double diameter_m, double gravity_m_s2);
/// N_r = omega t / (2 pi).
double rotations(double omega_rad_s, double time_s);

/// The drum wall: axis along z from 0 to L through x = y = 0, end caps turning with it; or the
/// STL mesh of drum.stl_file, turning about the same axis.
Wall make_drum_wall(const DrumGeometry& drum);

/// Diameter (m) of the drum that a bed of the given solid volume fills to s_f at the packing
/// fraction phi; with length_m = nullopt the drum is as long as it is wide (docs/study.md §5
/// default).
double drum_diameter_for_fill(double solid_volume_m3, double fill_level, double packing_fraction,
                              std::optional<double> length_m);

struct FillParameters {
  DrumGeometry drum;
  SimulationParameters sim; ///< contact laws, dt, gravity, skin
  double density_kg_m3 = 3500.0;
  double insertion_height_fraction =
      0.5;                          ///< insert above y = R (1 - 2 f): f = 0.5 is the upper half
  double ke_per_particle_J = 1e-18; ///< settled when the mean kinetic energy falls below
  double max_time_s = 0.05;         ///< give up settling after this simulated time
  std::uint64_t seed = 1;
  /// Set (by a SIGINT/SIGTERM/SIGHUP handler) to stop the fill within a step: it throws
  /// FillStopped. Null: the fill cannot be stopped.
  const std::atomic<bool>* stop_requested = nullptr;
};

/// A fill stopped on request (nothing is written: a fill has no checkpoint).
class FillStopped : public Error {
public:
  using Error::Error;
};

struct FillProgress {
  double time_s;
  std::size_t inserted;
  std::size_t total;
  double ke_per_particle_J;
};

struct FillResult {
  ParticleStore particles;
  double bed_height_m = 0.0;
  double fill_level = 0.0;
  double packing_fraction = 0.0;
  double time_s = 0.0;
  std::uint64_t steps = 0;
  double ke_per_particle_J = 0.0;
  bool settled = false;
};

/// Inserts the particles (largest first) at random without overlap in the upper part of the
/// still drum, pours them under gravity in batches until all are in, and settles the bed until
/// the kinetic energy per particle falls below the threshold. Throws Error when the particles
/// cannot all be inserted or the bed does not settle within max_time_s, FillStopped when
/// params.stop_requested is set.
FillResult fill_drum(const FillParameters& params, const std::vector<double>& diameters,
                     const std::function<void(const FillProgress&)>& progress = {});

} // namespace granudrum
