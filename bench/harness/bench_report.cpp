// The result formats of `granudrum bench` (bench.hpp): the lines of one result, the table of
// all, and the JSON of the whole run.
#include "harness/bench.hpp"

#include <algorithm>
#include <cstdlib>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <thread>
#include <unistd.h>

namespace granudrum::bench {

namespace {
constexpr std::array<Phase, 8> shown_phases = {
    Phase::Neighbor,  Phase::PairForces, Phase::WallForces, Phase::Dissipative,
    Phase::Integrate, Phase::Liquid,     Phase::Analysis,   Phase::Output};
} // namespace

namespace {
// "threads=T" on one process, "ranks=R threads=T" on MPI.
std::string layout(const BenchResult& r) {
  return r.mpi ? fmt::format("ranks={} threads={}", r.ranks, r.threads)
               : fmt::format("threads={}", r.threads);
}

std::string format_clusters(const BridgeClusters& c) {
  return fmt::format("{} bridges, {} clusters >= 2, {} >= 10, largest {}", c.bridges, c.at_least_2,
                     c.at_least_10, c.largest);
}
} // namespace

std::string format_result(const BenchResult& r) {
  if (!r.error.empty()) {
    return fmt::format("{}  params={}  {}  {} particles ({} wet): FAILED: {}\n", r.case_name,
                       r.params, layout(r), r.particles, r.wet_particles, r.error);
  }
  std::string s =
      fmt::format("{}  params={} (gamma {:g} N s/m, dt {:g} s)  {}  {} particles ({} wet), "
                  "drum {:g} mm long, {} steps after {} warm-up, bed: {}\n",
                  r.case_name, r.params, r.gamma_Ns_m, r.dt_s, layout(r), r.particles,
                  r.wet_particles, r.drum_length_m * 1e3, r.steps, r.warmup, r.bed_source);
  std::string samples;
  for (double w : r.wall_seconds_samples) {
    samples +=
        fmt::format("{}{:.1f}", samples.empty() ? "" : " ",
                    w * 1e9 / (static_cast<double>(r.steps) * static_cast<double>(r.particles)));
  }
  s += fmt::format("  {:.4g} particle-steps/s   {:.1f} ns/particle-step{}   {:.3g} rotations/hour  "
                   " peak RSS {:.1f} MiB\n",
                   r.particle_steps_per_second, r.ns_per_particle_step,
                   r.wall_seconds_samples.size() > 1
                       ? fmt::format(" (median of {}: {})", r.wall_seconds_samples.size(), samples)
                       : "",
                   r.rotations_per_hour, r.peak_rss_mib);
  s += "  phases, ns/particle-step (% of the timed loop):";
  const double per = 1e9 / (static_cast<double>(r.steps) * static_cast<double>(r.particles));
  for (Phase p : shown_phases) {
    const double sec = r.phase_seconds[static_cast<std::size_t>(p)];
    s += fmt::format(" {} {:.1f} ({:.0f}%)", phase_names[static_cast<std::size_t>(p)], sec * per,
                     100.0 * sec / r.wall_seconds);
  }
  s += fmt::format(" other {:.1f} ({:.0f}%)\n", r.other_seconds * per,
                   100.0 * r.other_seconds / r.wall_seconds);
  s += fmt::format("  neighbour builds {} (every {:.0f} steps), list slots {} ({:.1f} per "
                   "particle), wall slots {}, "
                   "contacts {}, wall contacts {}, bridges {}, "
                   "max speed {:.3g} m/s, CPU/wall {:.2f} (CPU time {:.1f} ns/particle-step)\n",
                   r.neighbor_builds,
                   r.neighbor_builds
                       ? static_cast<double>(r.steps) / static_cast<double>(r.neighbor_builds)
                       : 0.0,
                   r.neighbor_slots,
                   static_cast<double>(r.neighbor_slots) /
                       static_cast<double>(std::max<std::size_t>(1, r.particles)),
                   r.wall_slots, r.contacts, r.wall_contacts, r.bridges, r.max_speed_m_s,
                   r.cpu_seconds / r.wall_seconds, r.cpu_ns_per_particle_step);
  if (r.wet_particles > 0) {
    s += fmt::format("  bridge clusters: start {}; end {}\n", format_clusters(r.clusters_start),
                     format_clusters(r.clusters_end));
  }
  if (r.mpi) {
    std::string owned;
    for (const RankFigures& f : r.per_rank)
      owned += fmt::format("{}{}+{}", owned.empty() ? "" : " ", f.owned, f.ghosts);
    s += fmt::format(
        "  MPI: {:.1f} core-ns/particle-step ({} ranks x {} threads), comm max {:.3g} s "
        "mean {:.3g} s ({:.0f}% of the wall time), imbalance {:.3f} (max {:.3f}), "
        "{} rebalances, {} particles migrated, halo {:.3g} um, owned+ghosts per rank {}, "
        "peak RSS max {:.1f} MiB sum {:.1f} MiB\n",
        r.core_ns_per_particle_step, r.ranks, r.threads, r.comm_seconds_max, r.comm_seconds_mean,
        100.0 * r.comm_seconds_max / r.wall_seconds, r.imbalance, r.max_imbalance, r.rebalances,
        r.migrated, r.halo_width_m * 1e6, owned, r.peak_rss_mib, r.peak_rss_sum_mib);
  }
  return s;
}

std::string format_table(std::span<const BenchResult> results) {
  std::string s = fmt::format("{:<14} {:<6} {:>5} {:>3} {:>9} {:>9} {:>7} {:>11} {:>8} {:>8}",
                              "case", "params", "ranks", "thr", "particles", "ns/p-step", "CPU ns",
                              "p-steps/s", "rot/h", "RSS MiB");
  for (Phase p : shown_phases) {
    if (p == Phase::Analysis)
      continue;
    s += fmt::format(" {:>7.7}", phase_names[static_cast<std::size_t>(p)]);
  }
  s += fmt::format(" {:>7}\n", "other");
  for (const BenchResult& r : results) {
    if (!r.error.empty()) {
      s += fmt::format("{:<14} {:<6} {:>5} {:>3} {:>9} FAILED (see above)\n", r.case_name, r.params,
                       r.ranks, r.threads, r.particles);
      continue;
    }
    s += fmt::format("{:<14} {:<6} {:>5} {:>3} {:>9} {:>9.1f} {:>7.1f} {:>11.4g} {:>8.3g} {:>8.1f}",
                     r.case_name, r.params, r.ranks, r.threads, r.particles, r.ns_per_particle_step,
                     r.cpu_ns_per_particle_step, r.particle_steps_per_second, r.rotations_per_hour,
                     r.peak_rss_mib);
    const double per = 1e9 / (static_cast<double>(r.steps) * static_cast<double>(r.particles));
    for (Phase p : shown_phases) {
      if (p == Phase::Analysis)
        continue;
      s += fmt::format(" {:>7.1f}", r.phase_seconds[static_cast<std::size_t>(p)] * per);
    }
    s += fmt::format(" {:>7.1f}\n", r.other_seconds * per);
  }
  s += "(phase columns: wall-clock ns per particle-step; 'CPU ns': CPU time of all threads per "
       "particle-step; "
       "'output' is the per-sample analysis of a run";
  if (std::any_of(results.begin(), results.end(),
                  [](const BenchResult& r) { return r.mpi && r.ranks > 1; })) {
    s += "; on several ranks: CPU ns and RSS of all ranks together, each phase the slowest rank's";
  }
  s += ")\n";
  return s;
}

nlohmann::json to_json(const BenchResult& r) {
  nlohmann::json phases;
  for (std::size_t k = 0; k < phase_names.size(); ++k)
    phases[std::string(phase_names[k])] = r.phase_seconds[k];
  phases["other"] = r.other_seconds;
  const auto clusters = [](const BridgeClusters& c) {
    return nlohmann::json{{"bridges", c.bridges},
                          {"at_least_2", c.at_least_2},
                          {"at_least_10", c.at_least_10},
                          {"largest", c.largest}};
  };
  nlohmann::json ranks = nlohmann::json::array();
  for (const RankFigures& f : r.per_rank) {
    ranks.push_back({{"owned", f.owned},
                     {"ghosts", f.ghosts},
                     {"wall_seconds", f.wall_seconds},
                     {"compute_seconds", f.compute_seconds},
                     {"comm_seconds", f.comm_seconds},
                     {"sent", f.sent},
                     {"peak_rss_mib", f.peak_rss_mib}});
  }
  return {{"case", r.case_name},
          {"params", r.params},
          {"ranks", r.ranks},
          {"mpi", r.mpi},
          {"threads", r.threads},
          {"particles", r.particles},
          {"wet_particles", r.wet_particles},
          {"drum_length_m", r.drum_length_m},
          {"dt_s", r.dt_s},
          {"gamma_Ns_m", r.gamma_Ns_m},
          {"omega_rad_s", r.omega_rad_s},
          {"steps", r.steps},
          {"warmup", r.warmup},
          {"bed_source", r.bed_source},
          {"bed_prepare_seconds", r.bed_prepare_seconds},
          {"wall_seconds_samples", r.wall_seconds_samples},
          {"wall_seconds", r.wall_seconds},
          {"cpu_seconds", r.cpu_seconds},
          {"particle_steps_per_second", r.particle_steps_per_second},
          {"ns_per_particle_step", r.ns_per_particle_step},
          {"cpu_ns_per_particle_step", r.cpu_ns_per_particle_step},
          {"rotations_per_hour", r.rotations_per_hour},
          {"phase_seconds", phases},
          {"neighbor_builds", r.neighbor_builds},
          {"contacts", r.contacts},
          {"wall_contacts", r.wall_contacts},
          {"bridges", r.bridges},
          {"neighbor_slots", r.neighbor_slots},
          {"wall_slots", r.wall_slots},
          {"max_speed_m_s", r.max_speed_m_s},
          {"peak_rss_mib", r.peak_rss_mib},
          {"peak_rss_sum_mib", r.peak_rss_sum_mib},
          {"core_ns_per_particle_step", r.core_ns_per_particle_step},
          {"clusters_start", clusters(r.clusters_start)},
          {"clusters_end", clusters(r.clusters_end)},
          {"comm_seconds_max", r.comm_seconds_max},
          {"comm_seconds_mean", r.comm_seconds_mean},
          {"imbalance", r.imbalance},
          {"max_imbalance", r.max_imbalance},
          {"rebalances", r.rebalances},
          {"migrated", r.migrated},
          {"halo_width_m", r.halo_width_m},
          {"per_rank", ranks},
          {"error", r.error}};
}

nlohmann::json results_json(std::span<const BenchResult> results, const BenchOptions& options) {
  char host[256] = {};
  gethostname(host, sizeof(host) - 1);
  double load[3] = {0, 0, 0};
  getloadavg(load, 3);
  nlohmann::json list = nlohmann::json::array();
  for (const BenchResult& r : results)
    list.push_back(to_json(r));
  std::vector<std::string> names;
  for (const BenchCase* c : selected_cases(options))
    names.emplace_back(c->name);
  return {{"version", GRANUDRUM_VERSION},
          {"machine",
           {{"host", host},
            {"hardware_threads", std::thread::hardware_concurrency()},
            {"load_average", {load[0], load[1], load[2]}}}},
          {"options",
           {{"cases", names},
            {"params", std::string(to_string(options.params))},
            {"threads", options.threads},
            {"steps", options.steps},
            {"warmup", options.warmup},
            {"repeats", options.repeats},
            {"sample_every", options.sample_every},
            {"beds_dir", options.beds_dir.string()},
            {"peer_bed", options.peer_bed.string()},
            {"overrides", options.overrides}}},
          {"results", list}};
}

} // namespace granudrum::bench
