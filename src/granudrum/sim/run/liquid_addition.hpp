// The liquid a drum run adds while it turns ([spray] and [drip], docs/population.md): a spray
// zone (a film or droplets) and drops at given times, onto the particles each ray meets first.
#pragma once

#include "granudrum/core/binary_io.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/liquid/spray.hpp"
#include "granudrum/sim/drum_setup.hpp"

#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace granudrum {

class DrumEngine;

class LiquidAddition {
public:
  /// The spray zone and the drip in the drum's own size (R, L), their rays d_min/8 apart
  /// (min_radius / 4): the smallest particle's disc holds about 50 of them. `config` must
  /// outlive it.
  LiquidAddition(const Config& config, const DrumGeometry& drum, double period_s,
                 double min_radius_m);

  bool active() const { return spray_.has_value() || drip_.has_value(); }
  /// The start-up report's lines (none when neither is on).
  std::vector<std::string> report(std::uint64_t sample_every, double dt_s) const;
  /// Collective: the liquid the spray and the drops add since the last call, up to the
  /// engine's time, on the writer; the engine then rebuilds its lists and shares the new
  /// liquid among the bridges as the liquid model does.
  void add(DrumEngine& engine, double dt_s);

  /// What reached the particles (m^3), for the time series.
  double added_m3() const { return sprayed_m3_ + dropped_m3_; }
  /// summary.json's "liquid_added".
  nlohmann::json summary() const;
  void save(BinaryWriter& w) const;
  void load(BinaryReader& r);

private:
  std::string spray_report(std::uint64_t sample_every, double dt_s) const;
  double fall(ParticleStore& p, const FallRegion& region, double volume_m3);

  const Config& config_;
  std::optional<SprayZone> spray_;   ///< [spray], when on
  std::optional<DripSchedule> drip_; ///< [drip], when on
  FallRegion spray_region_, drop_region_;
  double ray_spacing_m_ = 0.0;
  // The liquid added so far, on the writer: what reached the particles, and what found none
  // under it (a zone or a drop over no particle).
  double sprayed_m3_ = 0.0, dropped_m3_ = 0.0, missed_m3_ = 0.0;
  double sprayed_until_s_ = 0.0;  ///< the spray's liquid is added up to this time
  double spray_pending_m3_ = 0.0; ///< droplets: sprayed, short of a whole droplet
  std::uint64_t drops_fallen_ = 0, droplets_fallen_ = 0;
};

} // namespace granudrum
