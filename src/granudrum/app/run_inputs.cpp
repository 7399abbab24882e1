// The inputs of the program's fill and run (run_inputs.hpp): read on the writer, shared as text.
#include "granudrum/app/run_inputs.hpp"

#include <fmt/format.h>
#include <optional>

namespace granudrum {

namespace {

void log_to(const FillHooks& hooks, const std::string& s) {
  if (hooks.log)
    hooks.log(s);
}

void end_line(const FillHooks& hooks) {
  if (hooks.end_line)
    hooks.end_line();
}

} // namespace

Config load_config_everywhere(RunComm& processes, const std::filesystem::path& path,
                              const std::vector<std::string>& overrides) {
  std::optional<Config> config;
  std::string config_text;
  processes.on_writer([&] {
    config = load_config(path, overrides);
    if (processes.ranks() > 1)
      config_text = to_toml(*config);
  });
  processes.broadcast(config_text);
  if (!config)
    config = parse_config(config_text, path.string());
  return std::move(*config);
}

void fill_to_file(RunComm& processes, const Config& config, const std::filesystem::path& bed_path,
                  bool force, const FillHooks& hooks) {
  processes.on_writer([&] {            // the fill runs on one process
    check_bed_output(bed_path, force); // before the fill, not after it
    const Bed bed = make_bed(config, hooks.progress, hooks.stop_requested);
    end_line(hooks);
    write_bed(bed_path, bed);
    log_to(hooks, fmt::format("bed: {} particles in a drum of d_c = {:.6g} m, L = {:.6g} m; fill "
                              "level s_f = {:.4f}, packing fraction {:.4f}; written to {}",
                              bed.particles.size(), bed.drum_diameter_m, bed.drum_length_m,
                              bed.fill_level, bed.packing_fraction, bed_path.string()));
  });
}

Bed bed_or_fill(const Config& config, const std::filesystem::path& bed_path, int ranks,
                const FillHooks& hooks) {
  if (!bed_path.empty())
    return read_bed(bed_path);
  log_to(hooks, ranks > 1 ? "no --bed given: filling the drum first (on rank 0)"
                          : "no --bed given: filling the drum first");
  Bed bed = make_bed(config, hooks.progress, hooks.stop_requested);
  end_line(hooks);
  log_to(hooks, fmt::format("bed: fill level s_f = {:.4f}, packing fraction {:.4f}", bed.fill_level,
                            bed.packing_fraction));
  return bed;
}

Bed run_bed_everywhere(RunComm& processes, const Config& config, const RunStart& start,
                       const FillHooks& hooks) {
  std::optional<Bed> bed;
  std::string bed_text;
  processes.on_writer([&] {
    check_output_folder(start.out_path, start.force, start.inputs);
    bed = bed_or_fill(config, start.bed_path, processes.ranks(), hooks);
    if (processes.ranks() > 1)
      bed_text = format_bed(*bed);
  });
  processes.broadcast(bed_text);
  if (!bed) {
    bed =
        parse_bed(bed_text, start.bed_path.empty() ? "the bed of rank 0" : start.bed_path.string());
  }
  return std::move(*bed);
}

} // namespace granudrum
