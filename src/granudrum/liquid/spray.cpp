// The rays of falling liquid, the particles they meet and the liquid they leave there.
#include "granudrum/liquid/spray.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/core/rng.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace granudrum {

namespace {
// A band of a large drum at the resolution of its smallest particles could need more rays than
// memory allows (16 bytes each while they are cast); beyond this the spacing grows instead.
constexpr double max_rays = 4.0 * 1024.0 * 1024.0;
} // namespace

FallRegion FallRegion::band(double x_min_m, double x_max_m, double z_min_m, double z_max_m,
                            double spacing_m) {
  FallRegion r;
  const double wx = x_max_m - x_min_m, wz = z_max_m - z_min_m;
  const double h = std::max(spacing_m, std::sqrt(wx * wz / max_rays));
  r.nx_ = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(wx / h)));
  r.nz_ = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(wz / h)));
  r.hx_ = wx / static_cast<double>(r.nx_);
  r.hz_ = wz / static_cast<double>(r.nz_);
  r.x0_ = x_min_m + 0.5 * r.hx_;
  r.z0_ = z_min_m + 0.5 * r.hz_;
  return r;
}

FallRegion FallRegion::disc(double x_m, double z_m, double radius_m, double spacing_m) {
  FallRegion r;
  const double h = std::max(spacing_m, radius_m * std::sqrt(pi / max_rays));
  const auto half = static_cast<std::size_t>(std::floor(radius_m / h));
  r.nx_ = r.nz_ = 2 * half + 1;
  r.hx_ = r.hz_ = h;
  r.x0_ = x_m - static_cast<double>(half) * h;
  r.z0_ = z_m - static_cast<double>(half) * h;
  r.disc_radius_m_ = radius_m;
  return r;
}

bool FallRegion::contains(std::size_t i, std::size_t k) const {
  if (disc_radius_m_ < 0.0)
    return true;
  // Measured in cells from the centre, so that the centre ray is always in.
  const double half = 0.5 * static_cast<double>(nx_ - 1);
  const double dx = (static_cast<double>(i) - half) * hx_,
               dz = (static_cast<double>(k) - half) * hz_;
  return dx * dx + dz * dz <= disc_radius_m_ * disc_radius_m_;
}

std::size_t FallRegion::ray_count() const {
  if (disc_radius_m_ < 0.0)
    return nx_ * nz_;
  std::size_t n = 0;
  for (std::size_t k = 0; k < nz_; ++k) {
    for (std::size_t i = 0; i < nx_; ++i)
      n += contains(i, k) ? 1 : 0;
  }
  return n;
}

LiquidCatch catch_falling_liquid(std::span<const Vec3> positions, std::span<const double> radii,
                                 std::span<const ParticleId> ids, const FallRegion& region) {
  const std::size_t nx = region.nx(), nz = region.nz();
  LiquidCatch out;
  if (nx == 0 || nz == 0) // a region that was never made: no rays
    return out;
  const std::size_t none = std::numeric_limits<std::size_t>::max();
  std::vector<double> top(nx * nz, -std::numeric_limits<double>::infinity());
  std::vector<std::size_t> first(nx * nz, none);
  const double hx = region.spacing_x(), hz = region.spacing_z();
  // The grid indices whose rays may pass within r of c along one axis.
  const auto span_of = [](double c, double r, double first_ray, double h, std::size_t n) {
    const double lo = std::ceil((c - r - first_ray) / h), hi = std::floor((c + r - first_ray) / h);
    const double last = static_cast<double>(n - 1);
    return std::pair<std::size_t, std::size_t>{static_cast<std::size_t>(std::clamp(lo, 0.0, last)),
                                               static_cast<std::size_t>(std::clamp(hi, 0.0, last))};
  };
  for (std::size_t p = 0; p < positions.size(); ++p) {
    const Vec3& c = positions[p];
    const double r = radii[p];
    if (c.x + r < region.ray_x(0) || c.x - r > region.ray_x(nx - 1) || c.z + r < region.ray_z(0) ||
        c.z - r > region.ray_z(nz - 1))
      continue;
    const auto [i0, i1] = span_of(c.x, r, region.ray_x(0), hx, nx);
    const auto [k0, k1] = span_of(c.z, r, region.ray_z(0), hz, nz);
    for (std::size_t k = k0; k <= k1; ++k) {
      const double dz = region.ray_z(k) - c.z;
      for (std::size_t i = i0; i <= i1; ++i) {
        const double dx = region.ray_x(i) - c.x;
        const double d2 = dx * dx + dz * dz;
        if (d2 >= r * r || !region.contains(i, k))
          continue;
        // Where the ray meets the sphere from above.
        const double y = c.y + std::sqrt(r * r - d2);
        const std::size_t g = k * nx + i;
        if (y > top[g] || (y == top[g] && first[g] != none && ids[p] < ids[first[g]])) {
          top[g] = y;
          first[g] = p;
        }
      }
    }
  }
  std::vector<std::uint64_t> rays(positions.size(), 0);
  out.region_rays = region.ray_count();
  for (const std::size_t p : first) {
    if (p != none) {
      ++rays[p];
      ++out.hit_rays;
    }
  }
  for (std::size_t p = 0; p < rays.size(); ++p) {
    if (rays[p] > 0) {
      out.index.push_back(p);
      out.rays.push_back(rays[p]);
    }
  }
  return out;
}

double deposit_liquid(ParticleStore& particles, const LiquidCatch& c, double volume_m3) {
  if (c.hit_rays == 0 || !(volume_m3 > 0.0))
    return 0.0;
  auto liquid = particles.liquid_volume();
  auto wet = particles.wet();
  double added = 0.0;
  for (std::size_t q = 0; q < c.index.size(); ++q) {
    const double share =
        volume_m3 * (static_cast<double>(c.rays[q]) / static_cast<double>(c.hit_rays));
    liquid[c.index[q]] += share;
    wet[c.index[q]] = 1;
    added += share;
  }
  return added;
}

double SprayZone::volume_between(double t0_s, double t1_s) const {
  const double lo = std::max(t0_s, start_s);
  const double hi = stop_s > start_s ? std::min(t1_s, stop_s) : t1_s;
  return hi > lo ? rate_m3_s * (hi - lo) : 0.0;
}

std::array<double, 2> SprayZone::droplet_landing(std::uint64_t seed, std::uint64_t k) const {
  // One generator per droplet, seeded from (seed, k) through splitmix64 (Rng::reseed): the
  // points of different droplets are independent, and none depends on the droplets before it.
  Rng rng(seed ^ (0x9e3779b97f4a7c15ULL * (k + 1)));
  const double x = rng.uniform(x_min_m, x_max_m);
  return {x, rng.uniform(z_min_m, z_max_m)};
}

std::uint64_t SprayZone::whole_droplets(double& pending_m3, double volume_m3) const {
  pending_m3 += volume_m3;
  const auto n = static_cast<std::uint64_t>(std::floor(pending_m3 / droplet_volume_m3));
  // floor(p / v) v may exceed p by a rounding: never a negative rest.
  pending_m3 = std::max(0.0, pending_m3 - static_cast<double>(n) * droplet_volume_m3);
  return n;
}

std::size_t DripSchedule::due_by(double t_s, double tolerance_s) const {
  const double t = t_s + 0.5 * tolerance_s;
  if (drops == 0 || t < start_s)
    return 0;
  if (!(interval_s > 0.0))
    return drops;
  const double k = std::floor((t - start_s) / interval_s) + 1.0;
  return k >= static_cast<double>(drops) ? drops : static_cast<std::size_t>(k);
}

double drop_diameter_m(double volume_m3) {
  return std::cbrt(6.0 * volume_m3 / pi);
}

} // namespace granudrum
