// The hostile-input readers as the fuzz targets and the regression test call them: each
// function hands the bytes to one reader (configuration, bed, STL, checkpoint state, sweep file,
// command line) and returns normally when the reader accepts them or throws granudrum::Error
// when it refuses them. Anything else (another exception, a crash, a
// sanitizer report, a hang) is a bug in the reader. fuzz/fuzz_*.cpp and
// tests/unit/test_fuzz_regressions.cpp both include this file, so a regression input replays
// exactly what the fuzzer ran.
#pragma once

#include "granudrum/core/binary_io.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/simulation_state.hpp"
#include "granudrum/particles/particle_store.hpp"
#include "granudrum/sim/drum_setup.hpp"
#include "granudrum/sim/simulation.hpp"
#include "granudrum/sweep/sweep_spec.hpp"
#include "granudrum/walls/stl_reader.hpp"

#include "command_line.hpp"

#include <fmt/format.h>

#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace granudrum::fuzzing {

/// The fuzz target names, also the folder names under fuzz/corpus and fuzz/crashers.
inline constexpr std::array<std::string_view, 6> target_names = {"config", "bed",   "stl",
                                                                 "state",  "sweep", "cli"};

inline void read_config(std::string_view bytes) {
  (void)parse_config(bytes, "fuzz.toml");
}

/// Bed files end with a checksum line that parse_bed checks before anything else, so a mutated
/// bed would almost never get past it: when the input has a checksum line ("checksum " after a
/// newline, the last one, as parse_bed finds it), its value is replaced by the true checksum of
/// the bytes before it, and the parser behind the checksum is what gets fuzzed. Inputs without
/// such a line go in unchanged.
inline std::string with_true_bed_checksum(std::string_view bytes) {
  std::string text(bytes);
  const std::size_t last = text.rfind("checksum ");
  if (last == std::string::npos || (last > 0 && text[last - 1] != '\n'))
    return text;
  const std::string_view signed_part = std::string_view(text).substr(0, last);
  // Keep what follows the value on the checksum line (line ends, stray bytes).
  std::size_t value_end = last + 9;
  while (value_end < text.size() && text[value_end] != '\n' && text[value_end] != '\r')
    ++value_end;
  return std::string(signed_part) + fmt::format("checksum {:016x}", fnv1a64(signed_part)) +
         text.substr(value_end);
}

inline void read_bed(std::string_view bytes) {
  (void)parse_bed(with_true_bed_checksum(bytes), "fuzz-bed.txt");
}

inline void read_stl(std::string_view bytes) {
  (void)parse_stl(bytes, "fuzz.stl");
  (void)parse_stl(bytes, "fuzz-mm.stl", 1e-3); // the scaled path of drum.stl_scale_to_m
}

/// The simulation that the state target loads into: four 10 um particles (two wet, with
/// bridges enabled) in a small 16-facet turning drum, the study's contact law and dt. The seed
/// fuzz/corpus/state/* is this simulation's own save_simulation_state after a few steps
/// (fuzz_make_seeds).
inline Simulation make_state_simulation() {
  ParticleStore p;
  const double r = 5e-6, rho = 3500.0;
  p.add({0.0, -40e-6, 25e-6}, r, rho);
  p.add({9.9e-6, -40e-6, 25e-6}, r, rho); // overlaps the first: a contact
  p.add({0.0, -29e-6, 25e-6}, r, rho);
  p.add({20e-6, -30e-6, 20e-6}, 1.5 * r, rho);
  for (std::size_t k : {0u, 2u}) {
    p.wet()[k] = 1;
    p.liquid_volume()[k] = 0.09 * (4.0 / 3.0) * 3.141592653589793 * r * r * r;
  }
  SimulationParameters sp;
  sp.dt = 1e-7;
  sp.skin = 1e-6;
  sp.liquid.enabled = true;
  sp.threads = 1;
  Simulation sim(std::move(p), sp);
  DrumGeometry drum;
  drum.diameter_m = 100e-6;
  drum.length_m = 50e-6;
  drum.n_facets = 16;
  drum.omega_rad_s = 10.0;
  sim.add_wall(make_drum_wall(drum));
  return sim;
}

/// Loads the bytes as a simulation state (the payload of a checkpoint after its framing) and,
/// when they are accepted, takes two steps: a state that load_simulation_state accepts must be one
/// the run can continue from (a SimulationError, which is an Error, is an acceptable refusal).
inline void read_state(std::string_view bytes) {
  Simulation sim = make_state_simulation();
  BinaryReader in(bytes, "fuzz checkpoint");
  load_simulation_state(in, sim);
  sim.step();
  sim.step();
}

/// A sweep file, read from a folder that does not exist (a relative base file is then missing;
/// an absolute one is read, which is the reader's to handle: a FIFO or a device is refused), and
/// expanded into its runs when it has at most a thousand (the expansion of a larger one is the
/// run-count limit's business, and would only make each input slow).
inline void read_sweep(std::string_view bytes) {
  const sweep::SweepSpec spec =
      sweep::parse_sweep(bytes, "fuzz-sweep.toml", "/nonexistent-granudrum-fuzz", {});
  double runs = static_cast<double>(spec.beds);
  for (const auto& axis : spec.axes)
    runs *= static_cast<double>(axis.values.size());
  if (runs <= 1000.0)
    (void)sweep::expand(spec);
}

/// A command line, one argument per line of the input (at most 64): parsed as the program
/// parses it, its option combinations checked, and its --set overrides applied to the default
/// configuration. A parse error is printed and returns, as in the program.
inline void read_command_line(std::string_view bytes) {
  std::vector<std::string> args = {"granudrum"};
  std::size_t start = 0;
  while (start <= bytes.size() && args.size() <= 64) {
    const std::size_t end = std::min(bytes.find('\n', start), bytes.size());
    args.emplace_back(bytes.substr(start, end - start));
    start = end + 1;
  }
  std::vector<const char*> argv;
  for (const auto& a : args)
    argv.push_back(a.c_str());
  CommandLine cl;
  if (cl.parse(static_cast<int>(argv.size()), argv.data()))
    return;
  cl.check();
  if (!cl.overrides.empty())
    (void)parse_config("", "fuzz command line", cl.overrides);
}

/// Calls the reader of the named target.
inline void read(std::string_view target, std::string_view bytes) {
  if (target == "config")
    return read_config(bytes);
  if (target == "bed")
    return read_bed(bytes);
  if (target == "stl")
    return read_stl(bytes);
  if (target == "state")
    return read_state(bytes);
  if (target == "sweep")
    return read_sweep(bytes);
  if (target == "cli")
    return read_command_line(bytes);
  throw std::invalid_argument("unknown fuzz target '" + std::string(target) + "'");
}

} // namespace granudrum::fuzzing
