// The parts of the Python module granudrum._granudrum (docs/python.md) and what they share: the
// stop request of a call (Ctrl-C, a progress callback), the Python callbacks the library calls
// with the GIL released, and the read-only numpy views of a particle store.
#pragma once

#include "granudrum/io/config.hpp"
#include "granudrum/particles/particle_store.hpp"
#include "granudrum/sim/drum_run.hpp"

#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <atomic>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>

namespace granudrum::python {

namespace py = pybind11;

void bind_config(py::module_& m);
void bind_run(py::module_& m);
void bind_sweep(py::module_& m);

/// A configuration and the file it was read from (the inputs that run(..., force=True) must never
/// delete, as the program's --force does not).
struct PyConfig {
  Config config;
  std::optional<std::filesystem::path> path;
};

/// A bed and the file it was read from.
struct PyBed {
  Bed bed;
  std::optional<std::filesystem::path> path;
};

/// What a long call (fill, run, a step, a sweep) shares with the callbacks the library makes
/// while the GIL is released: the stop request, the Python callables and the first exception one
/// of them raised. Shared, because a Run keeps its callbacks between calls.
struct CallState {
  std::atomic<bool> stop{false};
  bool interrupted = false; ///< Ctrl-C (SIGINT) set `stop`
  py::object progress = py::none();
  py::object log = py::none();
  std::shared_ptr<py::error_already_set> pending; ///< raised by a callback; rethrown after

  /// The library's progress callback: calls `progress` with the GIL (a False return or an
  /// exception stops the run at the next chunk, with a checkpoint).
  ProgressCallback progress_callback(std::shared_ptr<CallState> self) const;
  /// The library's log: `log` None writes to sys.stderr, False drops it, else calls it.
  std::function<void(const std::string&)> log_callback(std::shared_ptr<CallState> self) const;
  /// After the call, with the GIL: rethrows a callback's exception, or KeyboardInterrupt after
  /// Ctrl-C (the run has stopped with a checkpoint by then).
  void rethrow();
};

/// While it lives, SIGINT sets state.stop instead of raising KeyboardInterrupt at once (Python
/// could not raise it while the library runs without the GIL): the run stops at the next chunk
/// with a checkpoint, as the program does. Only in the main thread, where Python handles signals.
class InterruptScope {
public:
  explicit InterruptScope(CallState& state);
  ~InterruptScope();
  InterruptScope(const InterruptScope&) = delete;
  InterruptScope& operator=(const InterruptScope&) = delete;

private:
  bool installed_ = false;
};

/// Read-only numpy views of every field of `store`, without copies, each keeping `owner` alive:
/// id, position (N, 3), velocity, angular_velocity, force, torque, radius, mass, wet (bool),
/// liquid_volume.
py::dict particle_views(const ParticleStore& store, py::handle owner);

/// granudrum._locate.tools_dir(): the folder of plot_drum.py (empty: no pictures).
std::filesystem::path tools_dir();

} // namespace granudrum::python
