// Liquid added during a run from above (docs/population.md, "Spraying and dripping"): liquid
// falling along gravity (-y) onto a region of the horizontal plane is caught by the first
// particles it meets, each in proportion to the area of the region it covers from above.
#pragma once

#include "granudrum/core/vec3.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace granudrum {

/// Where liquid falls: vertical rays on a regular grid of the horizontal (x, z) plane, each
/// standing for the same area. A band is a rectangle; a drop's footprint is a disc.
class FallRegion {
public:
  /// The rectangle [x_min, x_max] x [z_min, z_max] (m), rays at the centres of cells about
  /// `spacing_m` wide (the cell count rounded up, so that the cells fit the rectangle exactly).
  static FallRegion band(double x_min_m, double x_max_m, double z_min_m, double z_max_m,
                         double spacing_m);
  /// The disc of the given radius (m) about (x, z), rays `spacing_m` apart with one at the
  /// centre (a disc narrower than the spacing is that one ray).
  static FallRegion disc(double x_m, double z_m, double radius_m, double spacing_m);

  std::size_t nx() const { return nx_; }
  std::size_t nz() const { return nz_; }
  double ray_x(std::size_t i) const { return x0_ + static_cast<double>(i) * hx_; }
  double ray_z(std::size_t k) const { return z0_ + static_cast<double>(k) * hz_; }
  double spacing_x() const { return hx_; }
  double spacing_z() const { return hz_; }
  /// Whether the grid point (i, k) is a ray of the region (every point of a band is).
  bool contains(std::size_t i, std::size_t k) const;
  /// The rays of the region.
  std::size_t ray_count() const;

private:
  double x0_ = 0.0, z0_ = 0.0, hx_ = 1.0, hz_ = 1.0;
  std::size_t nx_ = 0, nz_ = 0;
  double disc_radius_m_ = -1.0; ///< < 0: a band
};

/// The particles that liquid falling onto a region meets first: for each ray the particle whose
/// surface it reaches highest (ties to the smaller id, so that the result does not depend on the
/// storage order).
struct LiquidCatch {
  std::vector<std::size_t> index;  ///< storage indices of the particles hit, increasing
  std::vector<std::uint64_t> rays; ///< the rays each of them caught
  std::uint64_t hit_rays = 0;      ///< rays that met a particle (the sum of `rays`)
  std::uint64_t region_rays = 0;   ///< rays of the region
};

LiquidCatch catch_falling_liquid(std::span<const Vec3> positions, std::span<const double> radii,
                                 std::span<const ParticleId> ids, const FallRegion& region);

/// Adds `volume_m3` to the particles of `c`, each the share rays/hit_rays of it, and marks them
/// wet. Returns the liquid added: the sum of the shares, `volume_m3` to round-off, or 0 when no
/// ray met a particle (nothing is added then).
double deposit_liquid(ParticleStore& particles, const LiquidCatch& c, double volume_m3);

/// A spray zone: a band of the free surface receiving `rate_m3_s` from `start_s` to `stop_s`,
/// as a film over the whole band or as droplets of `droplet_volume_m3` landing at random in it.
struct SprayZone {
  double x_min_m = 0.0, x_max_m = 0.0, z_min_m = 0.0, z_max_m = 0.0;
  double rate_m3_s = 0.0;
  double start_s = 0.0;
  double stop_s = 0.0;            ///< <= start_s: no stop
  double droplet_volume_m3 = 0.0; ///< 0: a film over the whole band

  /// The liquid sprayed in [t0_s, t1_s]: the rate times the part of the interval within
  /// [start, stop].
  double volume_between(double t0_s, double t1_s) const;
  /// Where the k-th droplet lands, (x, z), uniform over the band: a function of the seed and k
  /// alone, so that a resumed run draws the same points.
  std::array<double, 2> droplet_landing(std::uint64_t seed, std::uint64_t k) const;
  /// The whole droplets in `pending_m3` (liquid sprayed and not landed yet) plus `volume_m3`;
  /// `pending_m3` keeps the rest, less than one droplet.
  std::uint64_t whole_droplets(double& pending_m3, double volume_m3) const;
};

/// Dripping: `drops` drops of `drop_volume_m3`, the k-th at start_s + k interval_s, landing at
/// (x, z); each falls as a disc of its own diameter.
struct DripSchedule {
  double x_m = 0.0, z_m = 0.0;
  double drop_volume_m3 = 0.0;
  std::size_t drops = 0;
  double start_s = 0.0;
  double interval_s = 0.0;

  /// The drops due by time t_s (to within half of `tolerance_s`, the time step: a drop due at a
  /// step is due at that step, whatever the round-off of the two times).
  std::size_t due_by(double t_s, double tolerance_s) const;
};

/// The diameter (m) of a spherical drop of the given volume (m^3): (6 V / pi)^(1/3). A drop (or a
/// droplet of a spray) falls as a disc of this diameter.
double drop_diameter_m(double volume_m3);

} // namespace granudrum
