// SummaryWriter: summary.json, written at each end of a run segment (completed, stopped, failed).
#include "granudrum/sim/run/summary_writer.hpp"

#include "granudrum/core/source_id.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/drum_engine.hpp"

namespace granudrum {

namespace {
nlohmann::json stability_part(const StabilityReport& stability) {
  nlohmann::json entries = nlohmann::json::array();
  for (const auto& e : stability.entries)
    entries.push_back({{"name", e.name}, {"measure", e.measure}, {"value", e.value}});
  return {{"dt_s", stability.dt}, {"entries", entries}};
}

nlohmann::json phases_part(const DrumEngine& engine) {
  nlohmann::json phases;
  for (std::size_t k = 0; k < phase_names.size(); ++k)
    phases[std::string(phase_names[k])] = engine.phase_seconds(static_cast<Phase>(k));
  return phases;
}
} // namespace

SummaryWriter::SummaryWriter(std::filesystem::path outdir, const Config& config, const Bed& bed,
                             const DrumGeometry& drum, double dt_s, std::uint64_t total_steps,
                             int ranks)
    : outdir_(std::move(outdir)), config_(config), bed_(bed), drum_(drum), dt_s_(dt_s),
      total_steps_(total_steps), ranks_(ranks) {}

nlohmann::json SummaryWriter::run_part(const DrumEngine& engine) const {
  nlohmann::json summary;
  summary["version"] = GRANUDRUM_VERSION;
  summary["commit"] = source_id();
  summary["config"] = to_json(config_);
  summary["seed"] = config_.run.seed;
  summary["bed"] = {{"fill_level", bed_.fill_level},
                    {"packing_fraction", bed_.packing_fraction},
                    {"seed", bed_.seed},
                    {"particles", bed_.particles.size()}};
  summary["drum"] = {{"diameter_m", drum_.diameter_m},
                     {"length_m", drum_.length_m},
                     {"n_facets", drum_.n_facets},
                     {"omega_rad_s", drum_.omega_rad_s},
                     {"angle_rad", engine.drum_wall().motion.angle()}};
  summary["steps"] = engine.step_count();
  summary["completed"] = engine.step_count() >= total_steps_;
  summary["dt_s"] = dt_s_;
  summary["rotations"] = rotations(drum_.omega_rad_s, engine.time());
  summary["granulation_enabled"] = config_.granulation.enabled;
  summary["ranks"] = ranks_;
  return summary;
}

void SummaryWriter::write(const DrumEngine& engine, const StabilityReport& stability,
                          const RunTimes& times, const nlohmann::json& parts) const {
  nlohmann::json summary = run_part(engine);
  summary["wall_time_s"] = times.wall_s;
  summary["ns_per_particle_step"] = times.ns_per_particle_step;
  summary["checkpoint_seconds"] = times.checkpoint_s;
  if (times.population_s)
    summary["population_seconds"] = *times.population_s;
  summary["stability"] = stability_part(stability);
  summary["phase_seconds"] = phases_part(engine);
  summary["neighbor_builds"] = engine.neighbor_builds();
  for (const auto& [key, value] : parts.items())
    summary[key] = value;
  engine.describe(summary);
  write_json_atomic(outdir_ / "summary.json", summary);
}

} // namespace granudrum
