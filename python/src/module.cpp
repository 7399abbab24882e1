// The Python module granudrum._granudrum: the library's errors as Python exceptions, the helpers
// the parts share (stop requests, callbacks, views), and the parts themselves (bind_*.cpp).
#include "bindings.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sim/drum_setup.hpp"

#include <csignal>

namespace granudrum::python {

namespace {

// The stop flag that SIGINT sets while an InterruptScope lives (a signal handler reaches only
// such a global); the previous handler comes back when the scope ends.
std::atomic<CallState*> interrupt_target{nullptr};
struct sigaction previous_sigint {};

extern "C" void on_sigint(int) {
  if (CallState* s = interrupt_target.load()) {
    s->interrupted = true;
    s->stop.store(true);
  }
}

bool in_main_thread() {
  const py::module_ threading = py::module_::import("threading");
  return threading.attr("current_thread")().is(threading.attr("main_thread")());
}

} // namespace

InterruptScope::InterruptScope(CallState& state) {
  if (!in_main_thread() || interrupt_target.load() != nullptr)
    return;
  interrupt_target.store(&state);
  struct sigaction action {};
  action.sa_handler = on_sigint;
  sigemptyset(&action.sa_mask);
  installed_ = sigaction(SIGINT, &action, &previous_sigint) == 0;
  if (!installed_)
    interrupt_target.store(nullptr);
}

InterruptScope::~InterruptScope() {
  if (!installed_)
    return;
  sigaction(SIGINT, &previous_sigint, nullptr);
  interrupt_target.store(nullptr);
}

ProgressCallback CallState::progress_callback(std::shared_ptr<CallState> self) const {
  return [self](const Progress& p) {
    py::gil_scoped_acquire gil;
    if (self->progress.is_none() || self->pending)
      return;
    try {
      const py::object answer = self->progress(p);
      if (answer.is(py::bool_(false)))
        self->stop.store(true);
    } catch (py::error_already_set& e) {
      self->pending = std::make_shared<py::error_already_set>(std::move(e));
      self->stop.store(true);
    }
  };
}

std::function<void(const std::string&)>
CallState::log_callback(std::shared_ptr<CallState> self) const {
  return [self](const std::string& text) {
    py::gil_scoped_acquire gil;
    if (self->log.is(py::bool_(false)) || self->pending)
      return;
    try {
      const std::string line = text.ends_with('\n') ? text : text + "\n";
      if (self->log.is_none())
        py::module_::import("sys").attr("stderr").attr("write")(line);
      else
        self->log(text);
    } catch (py::error_already_set& e) {
      self->pending = std::make_shared<py::error_already_set>(std::move(e));
      self->stop.store(true);
    }
  };
}

void CallState::rethrow() {
  if (pending) {
    const std::shared_ptr<py::error_already_set> e = std::move(pending);
    e->restore();
    throw py::error_already_set();
  }
  if (interrupted) {
    interrupted = false;
    PyErr_SetNone(PyExc_KeyboardInterrupt);
    throw py::error_already_set();
  }
}

py::dict particle_views(const ParticleStore& store, py::handle owner) {
  const auto n = static_cast<py::ssize_t>(store.size());
  const auto read_only = [](py::array a) {
    a.attr("flags").attr("writeable") = false;
    return a;
  };
  const auto vectors = [&](std::span<const Vec3> v) {
    static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 is three doubles");
    return read_only(py::array_t<double>({n, py::ssize_t{3}},
                                         {py::ssize_t{sizeof(Vec3)}, py::ssize_t{sizeof(double)}},
                                         reinterpret_cast<const double*>(v.data()), owner));
  };
  const auto scalars = [&](auto v) {
    using T = typename decltype(v)::value_type;
    return read_only(py::array_t<T>({n}, {py::ssize_t{sizeof(T)}}, v.data(), owner));
  };
  py::dict d;
  d["id"] = scalars(store.id());
  d["position"] = vectors(store.position());
  d["velocity"] = vectors(store.velocity());
  d["angular_velocity"] = vectors(store.angular_velocity());
  d["force"] = vectors(store.force());
  d["torque"] = vectors(store.torque());
  d["radius"] = scalars(store.radius());
  d["mass"] = scalars(store.mass());
  // The flags are bytes of 0 or 1: a numpy bool array over the same memory.
  d["wet"] =
      read_only(py::array(py::dtype("bool"), {n}, {py::ssize_t{1}}, store.wet().data(), owner));
  d["liquid_volume"] = scalars(store.liquid_volume());
  return d;
}

std::filesystem::path tools_dir() {
  const py::object dir = py::module_::import("granudrum._locate").attr("tools_dir")();
  return dir.is_none() ? std::filesystem::path() : dir.cast<std::filesystem::path>();
}

} // namespace granudrum::python

PYBIND11_MODULE(_granudrum, m) {
  namespace gp = granudrum::python;
  m.doc() = "granudrum's library: configurations, beds, drum runs and sweeps (docs/python.md)";
  m.attr("__version__") = GRANUDRUM_VERSION;
  // The library's errors, with the program's message text ("granudrum: error: TEXT" prints TEXT).
  // Translators are tried newest first: the base class is registered first.
  auto& error = gp::py::register_exception<granudrum::Error>(m, "Error", PyExc_Exception);
  gp::py::register_exception<granudrum::SimulationError>(m, "SimulationError", error.ptr());
  gp::py::register_exception<granudrum::OutputError>(m, "OutputError", error.ptr());
  gp::py::register_exception<granudrum::FillStopped>(m, "Stopped", error.ptr());
  gp::bind_config(m);
  gp::bind_run(m);
  gp::bind_sweep(m);
}
