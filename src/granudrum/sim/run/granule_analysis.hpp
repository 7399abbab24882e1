// The granule analysis of a wet drum run: the seed granule's tracker (mode "seed") or the
// population of granules with its events and size distribution (mode "population",
// granules.csv, events.csv, granule_psd.csv; docs/population.md), on the writer.
#pragma once

#include "granudrum/analysis/aggregation_kernel.hpp"
#include "granudrum/analysis/granule_population.hpp"
#include "granudrum/analysis/granule_tracker.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/liquid/wetting.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace granudrum {

/// The count classes of a population run: [m, 2m), [2m, 4m), ... up to the bed's particle count
/// (Hounslow et al. 1988's doubling grid), the last class open above.
SizeClasses population_classes(std::size_t min_granule_size, std::size_t particles);

/// The kernel estimate of a population run from its files (population.json): the samples of
/// granule_psd.csv, the granule sizes of granules.csv and the coalescences and breakages of
/// events.csv, so that a resumed run gives the same estimate as an uninterrupted one and
/// `granudrum fit` can redo it.
nlohmann::json population_estimate(const std::filesystem::path& outdir, const SizeClasses& classes);

/// The seed granule at a sample: the tracker's counts, and the volume, volume-weighted centre
/// and radius of gyration of its particles (zero without a tracker).
struct SeedGranuleSample {
  GranuleSample counts{};
  double volume_m3 = 0.0, rg_m = 0.0;
  Vec3 centre_m{};
};

class GranuleAnalysis {
public:
  /// `config` must outlive it; follow_population is RunOptions::follow_population.
  GranuleAnalysis(const Config& config, std::filesystem::path outdir, bool follow_population,
                  std::size_t bed_particles);

  /// granulation.mode = "population" (with granulation on).
  bool population_mode() const;
  /// The population's analysis and files: mode "population", and not switched off by the caller
  /// (RunOptions::follow_population, for a run that only steps the bed).
  bool follows_population() const { return population_mode() && follow_population_; }
  /// Granules are analysed at all: the seeded granule always, the population when followed.
  bool follows_granules() const { return !population_mode() || follow_population_; }

  /// The seed granule's size and the wet particles to draw (wet_particles' n_granule, n_wet):
  /// mode "population" has no seed granule and wets wet_fraction of the bed.
  std::size_t seed_size() const;
  std::size_t wet_count(std::size_t particles) const;
  /// After the wetting (where it ran): starts the tracker or the population; returns the
  /// start-up report's line.
  std::string start(const WettingResult& wetting);

  /// On the writer: the population files; append: go on with the files of a resumed run.
  void open_files(bool append);
  /// On the writer at a resume: cuts the population files back to `step` (Error when one is
  /// missing) and reopens them.
  void resume_files(std::uint64_t step);

  /// The bridges of the sample, gathered by the run (engine.gather_bonds).
  std::vector<GranuleTracker::Bond>& bonds() { return bonds_; }
  /// On the writer: the seed granule at this sample (the tracker updated).
  SeedGranuleSample sample_seed(const ParticleStore& p);
  /// On the writer: the population at this sample, one row per granule, per event part, and
  /// the size distribution.
  void sample_population(const ParticleStore& p, double time_s, std::uint64_t step, double n_r);
  bool has_population() const { return population_.has_value(); }

  /// The granule label of each particle by storage index: 0 for a member of the seed granule,
  /// the granule's id in mode "population", -1 otherwise.
  std::vector<std::int32_t> labels_of(const ParticleStore& particles) const;
  /// The restart text for a checkpoint, empty before wetting: GranuleTracker::serialize() in
  /// mode "seed", GranulePopulation::serialize() in mode "population". Made only here: the
  /// population's state is about 0.9 MB of text in a 20 000-particle bed, too dear to build
  /// every sample.
  std::string restart_text() const;
  void restore(const std::string& text);

private:
  SizeClasses size_classes() const;
  void write_population_rows(const std::vector<PopulationEvent>& events, double step, double t,
                             double n_r);

  const Config& config_;
  std::filesystem::path outdir_;
  bool follow_population_ = true;
  std::size_t bed_particles_ = 0;
  std::optional<GranuleTracker> tracker_;
  std::optional<GranulePopulation> population_; ///< mode "population", after wetting
  std::optional<CsvWriter> granules_csv_, events_csv_, psd_csv_;
  std::vector<ParticleId> wet_ids_;
  std::vector<GranuleTracker::Bond> bonds_;
  std::vector<PopulationParticle> pop_particles_;
  std::vector<GranulePopulation::Bond> pop_bonds_;
};

} // namespace granudrum
