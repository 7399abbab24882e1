// GranuleAnalysis: the seed granule's tracker or the population of granules at each sample,
// their files and restart text; the population's kernel estimate from its files.
#include "granudrum/sim/run/granule_analysis.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/run/checkpoint_writer.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <nlohmann/json.hpp>

namespace granudrum {

namespace {

// granulation.mode = "population" (docs/population.md, docs/outputs.md): the three files, one
// row per granule, per event part and per sample, each starting with the step so that a resume
// trims them like timeseries.csv.
constexpr std::string_view granules_file = "granules.csv";
constexpr std::string_view events_file = "events.csv";
constexpr std::string_view psd_file = "granule_psd.csv";
constexpr std::array<std::string_view, 3> population_files = {granules_file, events_file, psd_file};

const std::vector<std::string>& granules_columns() {
  static const std::vector<std::string> columns = {"step",  "t_s",       "N_r",       "granule",
                                                   "count", "volume_m3", "liquid_m3", "x_m",
                                                   "y_m",   "z_m",       "rg_m",      "born_s"};
  return columns;
}

const std::vector<std::string>& events_columns() {
  static const std::vector<std::string> columns = {
      "step",  "t_s",       "previous_t_s", "event",        "kind",       "granule",
      "count", "volume_m3", "particle",     "part_granule", "part_count", "part_volume_m3"};
  return columns;
}

std::vector<std::string> psd_columns(const SizeClasses& classes) {
  std::vector<std::string> columns = {"step",    "t_s",   "N_r",   "granules", "free_wet",
                                      "largest", "d10_m", "d50_m", "d90_m"};
  const auto edges = [&](std::size_t k) {
    return k + 1 < classes.count() ? fmt::format("{}_{}", classes.edge(k), classes.edge(k + 1))
                                   : fmt::format("{}_inf", classes.edge(k));
  };
  for (std::size_t k = 0; k < classes.count(); ++k)
    columns.push_back("number_" + edges(k));
  for (std::size_t k = 0; k < classes.count(); ++k)
    columns.push_back("volume_m3_" + edges(k));
  return columns;
}

} // namespace

SizeClasses population_classes(std::size_t min_granule_size, std::size_t particles) {
  std::size_t n = 1;
  while (static_cast<double>(min_granule_size) * std::pow(2.0, static_cast<double>(n)) <=
         static_cast<double>(particles))
    ++n;
  return SizeClasses(static_cast<double>(min_granule_size), 2.0, n);
}

nlohmann::json population_estimate(const std::filesystem::path& outdir,
                                   const SizeClasses& classes) {
  std::vector<std::string> psd_header;
  const auto psd = read_csv_numeric(outdir / std::string(psd_file), &psd_header);
  const auto granules = read_csv_numeric(outdir / std::string(granules_file));
  const auto events = read_csv_numeric(outdir / std::string(events_file));
  // Columns by position: the headers are this file's own (granules_columns, events_columns).
  KernelEstimator estimator(classes, SizeMeasure::Count);
  std::size_t g = 0, e = 0;
  std::array<std::uint64_t, 6> kinds{};
  std::vector<double> sizes, parts;
  for (const auto& row : psd) {
    const double step = row[0];
    sizes.clear();
    while (g < granules.size() && granules[g][0] < step)
      ++g;
    for (; g < granules.size() && granules[g][0] == step; ++g)
      sizes.push_back(granules[g][4]);
    estimator.add_sample(row[1], sizes);
    while (e < events.size() && events[e][0] < step)
      ++e;
    while (e < events.size() && events[e][0] == step) {
      const double event = events[e][3];
      const auto kind = static_cast<std::size_t>(events[e][4]);
      if (kind >= kinds.size())
        throw Error(fmt::format("'{}' has an event of unknown kind {}",
                                (outdir / std::string(events_file)).string(), events[e][4]));
      ++kinds[kind];
      const double parent = events[e][6];
      parts.clear();
      for (; e < events.size() && events[e][0] == step && events[e][3] == event; ++e)
        parts.push_back(events[e][10]);
      if (kind == static_cast<std::size_t>(PopulationEventKind::Coalescence))
        estimator.add_coalescence(parts);
      else if (kind == static_cast<std::size_t>(PopulationEventKind::Breakage))
        estimator.add_breakage(parent);
    }
  }
  nlohmann::json j =
      psd.empty() ? nlohmann::json::object() : to_json(estimator.estimate(), classes);
  j["size_measure"] = "count";
  j["samples"] = psd.size();
  // The population at the last sample (psd_columns: step, t_s, N_r, granules, free_wet,
  // largest, d10_m, d50_m, d90_m), so that a sweep tables where the run ended.
  if (!psd.empty()) {
    const auto& last = psd.back();
    j["final"] = {{"N_r", last[2]},     {"granules", last[3]}, {"free_wet", last[4]},
                  {"largest", last[5]}, {"d10_m", last[6]},    {"d50_m", last[7]},
                  {"d90_m", last[8]}};
  }
  nlohmann::json counts = nlohmann::json::object();
  for (std::size_t k = 0; k < kinds.size(); ++k)
    counts[std::string(to_string(static_cast<PopulationEventKind>(k)))] = kinds[k];
  j["events"] = counts;
  return j;
}

GranuleAnalysis::GranuleAnalysis(const Config& config, std::filesystem::path outdir,
                                 bool follow_population, std::size_t bed_particles)
    : config_(config), outdir_(std::move(outdir)), follow_population_(follow_population),
      bed_particles_(bed_particles) {}

bool GranuleAnalysis::population_mode() const {
  return config_.granulation.enabled && config_.granulation.mode == GranulationMode::population;
}

std::size_t GranuleAnalysis::seed_size() const {
  return population_mode() ? 0 : config_.granulation.n_granule;
}

// Mode "population": wet_fraction of the bed, rounded, at least one; none at wet_fraction = 0
// (a bed that only the spray or the drops wet).
std::size_t GranuleAnalysis::wet_count(std::size_t particles) const {
  if (!population_mode())
    return config_.granulation.n_wet;
  const double fraction = config_.granulation.wet_fraction;
  const auto n = static_cast<std::size_t>(std::llround(fraction * static_cast<double>(particles)));
  return fraction > 0.0 ? std::max<std::size_t>(1, n) : 0;
}

std::string GranuleAnalysis::start(const WettingResult& w) {
  const GranulationConfig& gc = config_.granulation;
  if (population_mode()) {
    if (follow_population_)
      population_.emplace(gc.min_granule_size);
    return fmt::format("wetting: {} random wet particles ({} of the bed), {:.4g} m^3 of liquid; "
                       "granules of {} particles or more",
                       w.free_wet.size(), gc.wet_fraction, w.total_liquid_m3, gc.min_granule_size);
  }
  tracker_ = GranuleTracker(w.granule, gc.disappear_threshold);
  return fmt::format(
      "wetting: {} granule particles (probe radius {:.4g} m) and {} free wet particles, "
      "{:.4g} m^3 of liquid",
      w.granule.size(), w.probe_radius_m, w.free_wet.size(), w.total_liquid_m3);
}

SizeClasses GranuleAnalysis::size_classes() const {
  return population_classes(config_.granulation.min_granule_size, bed_particles_);
}

void GranuleAnalysis::open_files(bool append) {
  if (!follows_population())
    return;
  granules_csv_.emplace(outdir_ / std::string(granules_file), granules_columns(), append);
  events_csv_.emplace(outdir_ / std::string(events_file), events_columns(), append);
  psd_csv_.emplace(outdir_ / std::string(psd_file), psd_columns(size_classes()), append);
}

void GranuleAnalysis::resume_files(std::uint64_t step) {
  if (!follows_population())
    return;
  for (const std::string_view name : population_files) {
    const std::filesystem::path file = outdir_ / std::string(name);
    const std::optional<SeriesText> kept = series_up_to(file, step);
    if (!kept) {
      throw Error(fmt::format("cannot resume '{}': its {} is missing, and the population's "
                              "records cannot go on without a gap; put it back, or start "
                              "the run again in a new folder (-o NEW)",
                              outdir_.string(), name));
    }
    write_file_atomic(file, kept->text);
  }
  open_files(true);
}

SeedGranuleSample GranuleAnalysis::sample_seed(const ParticleStore& p) {
  SeedGranuleSample s;
  if (!tracker_)
    return s;
  wet_ids_.clear();
  const auto wet = p.wet();
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (wet[i])
      wet_ids_.push_back(p.id()[i]);
  }
  s.counts = tracker_->update(wet_ids_, bonds_);
  // Volume, centre and radius of gyration of the granule's particles.
  double total = 0.0;
  for (ParticleId id : tracker_->members()) {
    const std::size_t i = p.index_of(id);
    const double v = 4.0 / 3.0 * pi * std::pow(p.radius()[i], 3);
    s.volume_m3 += v;
    s.centre_m += p.position()[i] * v;
    total += v;
  }
  if (total > 0.0) {
    s.centre_m = s.centre_m / total;
    for (ParticleId id : tracker_->members()) {
      const std::size_t i = p.index_of(id);
      s.rg_m += 4.0 / 3.0 * pi * std::pow(p.radius()[i], 3) * norm2(p.position()[i] - s.centre_m);
    }
    s.rg_m = std::sqrt(s.rg_m / total);
  }
  return s;
}

void GranuleAnalysis::sample_population(const ParticleStore& p, double t, std::uint64_t step_count,
                                        double n_r) {
  pop_particles_.clear();
  const auto wet = p.wet();
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (wet[i]) {
      pop_particles_.push_back({p.id()[i], 4.0 / 3.0 * pi * std::pow(p.radius()[i], 3),
                                p.liquid_volume()[i], p.position()[i]});
    }
  }
  pop_bonds_.clear();
  for (const GranuleTracker::Bond& b : bonds_)
    pop_bonds_.push_back({b.a, b.b});
  const auto& events = population_->update(t, pop_particles_, pop_bonds_);
  write_population_rows(events, static_cast<double>(step_count), t, n_r);
}

void GranuleAnalysis::write_population_rows(const std::vector<PopulationEvent>& events, double step,
                                            double t, double n_r) {
  std::size_t in_granules = 0, largest = 0;
  for (const Granule& g : population_->granules()) {
    in_granules += g.count;
    largest = std::max(largest, g.count);
    granules_csv_->row({step, t, n_r, static_cast<double>(g.id), static_cast<double>(g.count),
                        g.volume_m3, g.liquid_m3, g.centre_m.x, g.centre_m.y, g.centre_m.z,
                        g.radius_of_gyration_m, g.born_s});
  }
  for (std::size_t k = 0; k < events.size(); ++k) {
    const PopulationEvent& e = events[k];
    const double particle = e.particle == invalid_particle_id ? -1.0 : e.particle;
    const auto row = [&](double part_granule, double part_count, double part_volume) {
      events_csv_->row({step, t, e.previous_time_s, static_cast<double>(k),
                        static_cast<double>(static_cast<int>(e.kind)),
                        static_cast<double>(e.granule), static_cast<double>(e.count), e.volume_m3,
                        particle, part_granule, part_count, part_volume});
    };
    if (e.parts.empty())
      row(-1.0, -1.0, -1.0);
    for (const GranulePart& part : e.parts)
      row(static_cast<double>(part.granule), static_cast<double>(part.count), part.volume_m3);
  }
  const GranuleSizeDistribution d =
      size_distribution(population_->granules(), size_classes(), SizeMeasure::Count);
  std::vector<double> psd = {step,
                             t,
                             n_r,
                             static_cast<double>(d.granules),
                             static_cast<double>(pop_particles_.size() - in_granules),
                             static_cast<double>(largest),
                             d.d10_m,
                             d.d50_m,
                             d.d90_m};
  for (std::size_t n : d.number)
    psd.push_back(static_cast<double>(n));
  for (double v : d.volume_m3)
    psd.push_back(v);
  psd_csv_->row(psd);
  granules_csv_->flush();
  events_csv_->flush();
  psd_csv_->flush();
}

std::vector<std::int32_t> GranuleAnalysis::labels_of(const ParticleStore& particles) const {
  std::vector<std::int32_t> labels(particles.size(), -1);
  if (tracker_) {
    for (ParticleId id : tracker_->members())
      labels[particles.index_of(id)] = 0;
  }
  if (population_) {
    // Capped at int32's largest value, far beyond the ids of a run.
    for (const Granule& g : population_->granules()) {
      const auto label = static_cast<std::int32_t>(
          std::min<GranuleId>(g.id, std::numeric_limits<std::int32_t>::max()));
      for (ParticleId id : g.members)
        labels[particles.index_of(id)] = label;
    }
  }
  return labels;
}

std::string GranuleAnalysis::restart_text() const {
  if (population_)
    return population_->serialize();
  if (tracker_)
    return tracker_->serialize();
  return {};
}

void GranuleAnalysis::restore(const std::string& text) {
  if (text.empty())
    return;
  if (population_mode())
    population_ = GranulePopulation::deserialize(text);
  else
    tracker_ = GranuleTracker::deserialize(text);
}

} // namespace granudrum
