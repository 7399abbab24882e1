// LiquidAddition: the spray's film or droplets and the drip's drops, added at each sample.
#include "granudrum/sim/run/liquid_addition.hpp"

#include "granudrum/sim/drum_engine.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace granudrum {

LiquidAddition::LiquidAddition(const Config& config, const DrumGeometry& drum, double period_s,
                               double min_radius_m)
    : config_(config), ray_spacing_m_(0.25 * min_radius_m) {
  const double radius = 0.5 * drum.diameter_m, length = drum.length_m;
  const double spacing = ray_spacing_m_;
  const SprayConfig& sc = config.spray;
  if (sc.rate_m3_s > 0.0) {
    SprayZone z;
    z.x_min_m = (sc.x_over_radius - 0.5 * sc.width_over_radius) * radius;
    z.x_max_m = (sc.x_over_radius + 0.5 * sc.width_over_radius) * radius;
    z.z_min_m = sc.axial_start_fraction * length;
    z.z_max_m = sc.axial_end_fraction * length;
    z.rate_m3_s = sc.rate_m3_s;
    z.start_s = sc.start_rotations * period_s;
    z.stop_s = sc.stop_rotations * period_s;
    z.droplet_volume_m3 = sc.droplet_volume_m3;
    spray_ = z;
    spray_region_ = FallRegion::band(z.x_min_m, z.x_max_m, z.z_min_m, z.z_max_m, spacing);
  }
  const DripConfig& dc = config.drip;
  if (dc.drops > 0) {
    DripSchedule d;
    d.x_m = dc.x_over_radius * radius;
    d.z_m = dc.axial_fraction * length;
    d.drop_volume_m3 = dc.drop_volume_m3;
    d.drops = dc.drops;
    d.start_s = dc.start_rotations * period_s;
    d.interval_s = dc.interval_rotations * period_s;
    drip_ = d;
    drop_region_ = FallRegion::disc(d.x_m, d.z_m, 0.5 * drop_diameter_m(d.drop_volume_m3), spacing);
  }
}

std::string LiquidAddition::spray_report(std::uint64_t sample_every, double dt_s) const {
  const SprayZone& z = *spray_;
  const double per_sample = z.rate_m3_s * static_cast<double>(sample_every) * dt_s;
  const std::string how =
      z.droplet_volume_m3 > 0.0
          ? fmt::format("as droplets of {:.4g} m^3 (diameter {:.4g} m, {:.3g} a sample)",
                        z.droplet_volume_m3, drop_diameter_m(z.droplet_volume_m3),
                        per_sample / z.droplet_volume_m3)
          : fmt::format("as a film ({} x {} rays)", spray_region_.nx(), spray_region_.nz());
  return fmt::format(
      "spray: {:.4g} m^3/s onto x in [{:.4g}, {:.4g}] m, z in [{:.4g}, {:.4g}] m "
      "{}, from N_r = {}{}, added at every sample",
      z.rate_m3_s, z.x_min_m, z.x_max_m, z.z_min_m, z.z_max_m, how, config_.spray.start_rotations,
      z.stop_s > z.start_s ? fmt::format(" to N_r = {}", config_.spray.stop_rotations)
                           : std::string());
}

std::vector<std::string> LiquidAddition::report(std::uint64_t sample_every, double dt_s) const {
  std::vector<std::string> lines;
  if (spray_)
    lines.push_back(spray_report(sample_every, dt_s));
  if (drip_) {
    const DripSchedule& d = *drip_;
    lines.push_back(fmt::format(
        "drip: {} drops of {:.4g} m^3 (diameter {:.4g} m, {} rays) at x = {:.4g} m, "
        "z = {:.4g} m, from N_r = {} every {} rotations, each at the first sample at or "
        "after its time",
        d.drops, d.drop_volume_m3, drop_diameter_m(d.drop_volume_m3), drop_region_.ray_count(),
        d.x_m, d.z_m, config_.drip.start_rotations, config_.drip.interval_rotations));
  }
  return lines;
}

double LiquidAddition::fall(ParticleStore& p, const FallRegion& region, double volume_m3) {
  const double added =
      deposit_liquid(p, catch_falling_liquid(p.position(), p.radius(), p.id(), region), volume_m3);
  if (added == 0.0)
    missed_m3_ += volume_m3;
  return added;
}

void LiquidAddition::add(DrumEngine& engine, double dt_s) {
  const double t = engine.time();
  double film = spray_ ? spray_->volume_between(sprayed_until_s_, t) : 0.0;
  sprayed_until_s_ = t;
  std::uint64_t droplets = 0;
  if (spray_ && spray_->droplet_volume_m3 > 0.0) {
    // The spray's liquid lands as whole droplets; the rest waits for the next sample.
    droplets = spray_->whole_droplets(spray_pending_m3_, film);
    film = 0.0;
  }
  const std::uint64_t due = drip_ ? drip_->due_by(t, dt_s) : 0;
  const std::uint64_t drops = due - drops_fallen_;
  drops_fallen_ = due;
  if (!(film > 0.0) && droplets == 0 && drops == 0)
    return;
  const std::uint64_t first_droplet = droplets_fallen_;
  droplets_fallen_ += droplets;
  engine.modify_particles([&](ParticleStore& p) {
    if (film > 0.0)
      sprayed_m3_ += fall(p, spray_region_, film);
    const double droplet_radius =
        droplets > 0 ? 0.5 * drop_diameter_m(spray_->droplet_volume_m3) : 0.0;
    for (std::uint64_t k = first_droplet; k < first_droplet + droplets; ++k) {
      const auto [x, z] = spray_->droplet_landing(config_.run.seed, k);
      sprayed_m3_ += fall(p, FallRegion::disc(x, z, droplet_radius, ray_spacing_m_),
                          spray_->droplet_volume_m3);
    }
    for (std::uint64_t k = 0; k < drops; ++k)
      dropped_m3_ += fall(p, drop_region_, drip_->drop_volume_m3);
  });
}

nlohmann::json LiquidAddition::summary() const {
  return {{"spray_m3", sprayed_m3_},
          {"droplets", droplets_fallen_},
          {"spray_pending_m3", spray_pending_m3_},
          {"drops", drops_fallen_},
          {"drops_m3", dropped_m3_},
          {"missed_m3", missed_m3_}};
}

void LiquidAddition::save(BinaryWriter& w) const {
  w.put(sprayed_m3_);
  w.put(dropped_m3_);
  w.put(missed_m3_);
  w.put(sprayed_until_s_);
  w.put(spray_pending_m3_);
  w.put(drops_fallen_);
  w.put(droplets_fallen_);
}

void LiquidAddition::load(BinaryReader& r) {
  sprayed_m3_ = r.get<double>();
  dropped_m3_ = r.get<double>();
  missed_m3_ = r.get<double>();
  sprayed_until_s_ = r.get<double>();
  spray_pending_m3_ = r.get<double>();
  drops_fallen_ = r.get<std::uint64_t>();
  droplets_fallen_ = r.get<std::uint64_t>();
}

} // namespace granudrum
