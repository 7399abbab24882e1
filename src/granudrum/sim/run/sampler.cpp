// Sampler: the time series row of each sample, the late means and the velocity profile.
#include "granudrum/sim/run/sampler.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/io/json_file.hpp"

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace granudrum {

namespace {
const std::vector<std::string>& series_columns() {
  static const std::vector<std::string> columns = {"step",
                                                   "t_s",
                                                   "N_r",
                                                   "kinetic_energy_J",
                                                   "mean_speed_m_s",
                                                   "beta_deg",
                                                   "contacts",
                                                   "wall_contacts",
                                                   "bridges",
                                                   "liquid_total_m3",
                                                   "liquid_added_m3",
                                                   "N_g",
                                                   "N_g_plus",
                                                   "N_g_minus",
                                                   "granule_volume_m3",
                                                   "granule_x_m",
                                                   "granule_y_m",
                                                   "granule_z_m",
                                                   "granule_rg_m",
                                                   "free_wet",
                                                   "clusters"};
  return columns;
}
} // namespace

Sampler::Sampler(std::filesystem::path outdir, double late_from_rotations, double drum_radius_m,
                 double bin_width_m)
    : outdir_(std::move(outdir)), late_from_rotations_(late_from_rotations) {
  profile_.configure(drum_radius_m, bin_width_m);
}

void Sampler::open() {
  series_.emplace(outdir_ / "timeseries.csv", series_columns(), false);
}

void Sampler::resume(std::optional<SeriesText> kept, std::uint64_t step) {
  // The samples written after the checkpoint are dropped, so that the series continues as if
  // the run had never stopped.
  const std::filesystem::path csv = outdir_ / "timeseries.csv";
  if (!kept)
    kept = series_up_to(csv, step);
  if (kept)
    write_file_atomic(csv, kept->text);
  series_.emplace(csv, series_columns(), true);
}

void Sampler::write_row(const EngineSums& sums, const SampleRow& r) {
  const GranuleSample& g = r.granule.counts;
  const double row[] = {static_cast<double>(r.step),
                        r.time_s,
                        r.n_r,
                        sums.energies.translational + sums.energies.rotational,
                        r.speed_m_s,
                        r.beta_rad * 180.0 / pi,
                        static_cast<double>(sums.contacts),
                        static_cast<double>(sums.wall_contacts),
                        static_cast<double>(sums.liquid.bridges),
                        sums.liquid.total(),
                        r.liquid_added_m3,
                        static_cast<double>(g.size),
                        static_cast<double>(g.accreted_total),
                        static_cast<double>(g.eroded_total),
                        r.granule.volume_m3,
                        r.granule.centre_m.x,
                        r.granule.centre_m.y,
                        r.granule.centre_m.z,
                        r.granule.rg_m,
                        static_cast<double>(g.free_wet),
                        static_cast<double>(g.clusters)};
  series_->row(row);
  series_->flush();
}

void Sampler::add_late(const ParticleStore& p, const SampleRow& row, double band_half_width_m) {
  if (!(row.n_r >= late_from_rotations_))
    return;
  beta_sum_ += row.beta_rad * 180.0 / pi;
  speed_sum_ += row.speed_m_s;
  ++late_samples_;
  profile_.add(p, row.beta_rad, band_half_width_m);
}

nlohmann::json Sampler::summary() const {
  nlohmann::json j;
  if (late_samples_ > 0) {
    j["beta_deg"] = beta_sum_ / static_cast<double>(late_samples_);
    j["mean_speed_m_s"] = speed_sum_ / static_cast<double>(late_samples_);
  } else {
    j["beta_deg"] = nullptr;
    j["mean_speed_m_s"] = nullptr;
  }
  return j;
}

void Sampler::write_profile() const {
  profile_.write(outdir_ / "velocity_profile.csv");
}

void Sampler::save_means(BinaryWriter& w) const {
  w.put(beta_sum_);
  w.put(speed_sum_);
  w.put(late_samples_);
}

void Sampler::load_means(BinaryReader& r) {
  beta_sum_ = r.get<double>();
  speed_sum_ = r.get<double>();
  late_samples_ = r.get<std::uint64_t>();
}

} // namespace granudrum
