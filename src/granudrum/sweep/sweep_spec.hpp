// SweepSpec: a parameter study read from SWEEP.toml (a base configuration, a grid over any
// configuration keys, beds per point) and its expansion into an ordered list of runs.
#pragma once

#include "granudrum/io/config.hpp"

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace granudrum::sweep {

/// One axis of the grid: a configuration key and its values, plus the keys linked to it
/// ([linked."key"]) that take their i-th value together with the axis' i-th value.
struct GridAxis {
  std::vector<std::string> keys;                ///< keys[0] is the axis key, then the linked keys
  std::vector<std::vector<std::string>> values; ///< values[i][k]: TOML text of keys[k] at step i
  std::vector<std::string> labels;              ///< labels[i]: the axis value for folder names

  bool operator==(const GridAxis&) const = default;
};

/// The sweep file, parsed and checked.
struct SweepSpec {
  std::string source;                 ///< the sweep file's name, for messages
  std::string base_toml;              ///< the base configuration document (file merged with [base])
  std::vector<GridAxis> axes;         ///< in the file's order; the first axis varies slowest
  std::size_t beds = 1;               ///< independent beds per point
  std::uint64_t seed = 1;             ///< bed b (0-based) uses particles.seed = run.seed = seed + b
  std::optional<int> threads_per_run; ///< run.threads of each run, when the file gives it
};

/// One point of the grid: one value of every axis.
struct PointSpec {
  std::size_t index = 0;
  std::string name;                                        ///< "p03-alpha3" (stable folder stem)
  std::vector<std::pair<std::string, std::string>> values; ///< (key, TOML text), linked keys too
};

/// One run: a point and a bed.
struct RunSpec {
  std::size_t index = 0; ///< position in the sweep's run order (point-major)
  std::string id;        ///< folder name under DIR/runs: "<point name>-s<seed>"
  std::size_t point = 0;
  std::size_t bed = 0; ///< 0-based bed number
  std::uint64_t seed = 0;
  std::vector<std::string> overrides;     ///< "key=value" applied to the base configuration
  std::string bed_id;                     ///< "bed-<hash>": the cached bed the run starts from
  std::vector<std::string> bed_overrides; ///< the overrides of the bed-filling configuration
};

/// The sweep expanded into points and runs; every run's configuration was checked.
struct ExpandedSweep {
  SweepSpec spec;
  std::vector<PointSpec> points;
  std::vector<RunSpec> runs;
  std::vector<std::string> swept_keys; ///< every grid key (linked keys too), in axis order
};

/// The keys a sweep file accepts at its top level.
std::span<const std::string_view> sweep_keys();

/// Parses a sweep document. `dir` is the folder of the sweep file: a relative `base` path is taken
/// from there. `base_overrides` ("key=value", the command's --set) change the base configuration.
/// Throws granudrum::Error naming the file, line, key and what is allowed.
SweepSpec parse_sweep(std::string_view toml_text, std::string_view source,
                      const std::filesystem::path& dir,
                      std::span<const std::string> base_overrides = {});

/// Reads and parses a sweep file.
SweepSpec load_sweep(const std::filesystem::path& path,
                     std::span<const std::string> base_overrides = {});

/// Whether a configuration key is a bed key: the keys that make the settled bed (particles.*,
/// fill.*, drum.* except froude and omega_rad_s, and the contact stiffnesses k_n_N_m and k_t_N_m).
/// A bed is filled with the base configuration and the point's values of its bed keys only, so
/// every point that shares them shares the bed.
bool is_bed_key(std::string_view key);

/// Expands the grid into points (Cartesian product, first axis slowest) and runs (beds
/// innermost), and checks every run's configuration; throws Error listing the runs that fail.
ExpandedSweep expand(const SweepSpec& spec);

/// The configuration of a run (the base with the run's overrides), checked.
Config run_config(const ExpandedSweep& sweep, const RunSpec& run);

/// The configuration that fills the bed of a run.
Config bed_config(const ExpandedSweep& sweep, const RunSpec& run);

/// The runs of part k of n (1 <= k <= n): every run whose index mod n is k - 1.
std::vector<std::size_t> part_runs(const ExpandedSweep& sweep, std::size_t k, std::size_t n);

/// Parses "K/N" (1 <= K <= N); throws Error otherwise.
std::pair<std::size_t, std::size_t> parse_part(std::string_view text);

/// The manifest stored as DIR/sweep.json: the resolved base configuration, the axes, beds, seed
/// and every run (id, point, seed, overrides, bed) with the swept values of its point.
nlohmann::json manifest(const ExpandedSweep& sweep);

/// "" when two manifests describe the same sweep; otherwise what differs, in words.
std::string manifest_difference(const nlohmann::json& stored, const nlohmann::json& current);

/// The TOML text of a double that reads back as the same double and as a float (has a '.' or an
/// exponent): 5 -> "5.0", 1e-05 -> "1e-05".
std::string toml_double(double value);

} // namespace granudrum::sweep
