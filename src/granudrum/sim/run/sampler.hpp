// The drum run's sampler: one row of timeseries.csv per sample (the engine's sums, the bed's
// measures, the liquid added, the seed granule), and the means and velocity profile of the
// second half of the run.
#pragma once

#include "granudrum/core/binary_io.hpp"
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/particles/particle_store.hpp"
#include "granudrum/sim/run/checkpoint_writer.hpp"
#include "granudrum/sim/run/granule_analysis.hpp"
#include "granudrum/sim/run/velocity_profile.hpp"
#include "granudrum/sim/simulation.hpp"

#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <filesystem>
#include <optional>

namespace granudrum {

/// The engine's collective sums at a sample (on every process).
struct EngineSums {
  Energies energies;
  LiquidBalance liquid;
  std::size_t contacts = 0, wall_contacts = 0;
};

/// What a sample's row holds besides the sums.
struct SampleRow {
  std::uint64_t step = 0;
  double time_s = 0.0, n_r = 0.0;
  double speed_m_s = 0.0, beta_rad = 0.0;
  double liquid_added_m3 = 0.0;
  SeedGranuleSample granule;
};

class Sampler {
public:
  /// The late means start at N_r >= late_from_rotations (half the run); the profile's bins
  /// span the drum's diameter.
  Sampler(std::filesystem::path outdir, double late_from_rotations, double drum_radius_m,
          double bin_width_m);

  /// On the writer: timeseries.csv, new.
  void open();
  /// On the writer at a resume: timeseries.csv cut back to `kept` (the rows up to the
  /// checkpoint; read from the file when not given) and reopened for appending.
  void resume(std::optional<SeriesText> kept, std::uint64_t step);
  /// On the writer: the row, flushed whole.
  void write_row(const EngineSums& sums, const SampleRow& row);
  /// On the writer: in the second half, the sample enters the means and the profile.
  void add_late(const ParticleStore& p, const SampleRow& row, double band_half_width_m);

  /// summary.json's beta_deg and mean_speed_m_s: null (not 0) until the second half started.
  nlohmann::json summary() const;
  void write_profile() const;
  // The checkpoint's parts, in its order: the means early, the profile later.
  void save_means(BinaryWriter& w) const;
  void load_means(BinaryReader& r);
  void save_profile(BinaryWriter& w) const { profile_.save(w); }
  void load_profile(BinaryReader& r) { profile_.load(r); }

private:
  std::filesystem::path outdir_;
  double late_from_rotations_ = 0.0;
  std::optional<CsvWriter> series_;
  double beta_sum_ = 0.0, speed_sum_ = 0.0; ///< degrees, m/s
  std::uint64_t late_samples_ = 0;
  VelocityProfile profile_;
};

} // namespace granudrum
