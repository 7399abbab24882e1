// Drum runs for the Python module: run and resume as the program's `run` does, and Run, the same
// run driven in steps from Python with its state as numpy arrays in between.
#include "bindings.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/bed_file.hpp"

#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <thread>

namespace granudrum::python {

namespace {

// Runs `work` without the GIL and with Ctrl-C turned into a stop request; afterwards a
// callback's exception or the KeyboardInterrupt of a Ctrl-C is raised. A fill that stopped on
// such a request raises that exception rather than granudrum.Stopped.
template <class Work>
auto call_released(CallState& state, Work&& work) {
  InterruptScope interrupt(state);
  std::optional<decltype(work())> result;
  try {
    py::gil_scoped_release release;
    result.emplace(work());
  } catch (const FillStopped&) {
    state.rethrow();
    throw;
  }
  state.rethrow();
  return std::move(*result);
}

std::shared_ptr<CallState> call_state(const py::object& progress, const py::object& log) {
  auto state = std::make_shared<CallState>();
  state->progress = progress;
  state->log = log;
  return state;
}

RunOptions run_options(const std::filesystem::path& outdir, const std::shared_ptr<CallState>& state,
                       double stop_at_rotations) {
  if (!(stop_at_rotations >= 0.0)) {
    throw Error(
        fmt::format("stop_at_rotations = {} must be positive (0: no stop)", stop_at_rotations));
  }
  RunOptions o;
  o.outdir = outdir;
  o.tools_dir = tools_dir();
  o.progress = state->progress_callback(state);
  o.log = state->log_callback(state);
  o.stop_requested = &state->stop;
  o.stop_at_rotations = stop_at_rotations;
  return o;
}

// The inputs of a fresh run, as the program's: the files --force must not delete, the bed's
// name in messages, and the bed itself (filled first when none is given, after the check of the
// output folder, as the program does).
Bed fresh_run_inputs(const PyConfig& config, const std::optional<PyBed>& bed, RunOptions& o,
                     bool force, CallState& state) {
  o.force = force;
  if (config.path)
    o.inputs.push_back(*config.path);
  if (bed && bed->path)
    o.inputs.push_back(*bed->path);
  if (bed) {
    o.bed_name = bed->path ? bed->path->string() : std::string("the bed");
    return bed->bed;
  }
  o.bed_name = "the filled bed";
  check_output_folder(o.outdir, force, o.inputs);
  return call_released(state,
                       [&] { return make_bed(config.config, o.progress, o.stop_requested); });
}

// A drum run in steps (SteppedDrumRun) with its callbacks; the Python object owns it, and every
// array view of its particles keeps the Python object alive.
struct PyRun {
  std::optional<SteppedDrumRun> run;
  std::shared_ptr<CallState> state;
  std::atomic<bool> busy{false};
  std::thread::id stepping_thread;

  // The state may be read by the thread that steps (its progress callback) but not by another
  // thread while a step runs: the library changes it without the GIL.
  void check_readable() const {
    if (busy.load() && std::this_thread::get_id() != stepping_thread)
      throw Error("the run is being stepped in another thread; read its state between steps");
  }
  const SteppedDrumRun& get() const {
    check_readable();
    return *run;
  }

  RunResult advance_to(std::uint64_t step) {
    if (busy.exchange(true)) {
      throw Error("the run is already stepping (a progress callback or another thread cannot "
                  "step it too)");
    }
    stepping_thread = std::this_thread::get_id();
    struct Done {
      std::atomic<bool>& busy;
      ~Done() { busy.store(false); }
    } done{busy};
    return call_released(*state, [&] { return run->advance_to(step); });
  }
};

py::dict pairs_of(const Simulation& sim) {
  const ParticleStore& p = sim.particles();
  const VerletList& list = sim.neighbor_list();
  const auto offsets = list.offsets();
  const auto neighbors = list.neighbors();
  const auto history = sim.pair_history();
  if (history.size() != neighbors.size())
    throw Error("the contact table is not aligned with the neighbour list (no step was prepared)");
  std::vector<std::uint32_t> i_idx, j_idx;
  std::vector<ParticleId> i_id, j_id;
  std::vector<bool> touching, bridged;
  std::vector<double> volume, overlap;
  const auto x = p.position();
  const auto r = p.radius();
  for (std::size_t i = 0; i + 1 < offsets.size(); ++i) {
    for (std::uint32_t s = offsets[i]; s < offsets[i + 1]; ++s) {
      const ContactState& c = history[s];
      if (!c.touching() && !c.bridged())
        continue;
      const std::uint32_t j = neighbors[s];
      i_idx.push_back(static_cast<std::uint32_t>(i));
      j_idx.push_back(j);
      i_id.push_back(p.id()[i]);
      j_id.push_back(p.id()[j]);
      touching.push_back(c.touching());
      bridged.push_back(c.bridged());
      volume.push_back(c.bridged() ? c.bridge_volume : 0.0);
      overlap.push_back(r[i] + r[j] - norm(x[i] - x[j]));
    }
  }
  const auto bools = [](const std::vector<bool>& v) {
    py::array_t<bool> a(static_cast<py::ssize_t>(v.size()));
    auto m = a.mutable_unchecked<1>();
    for (std::size_t k = 0; k < v.size(); ++k)
      m(static_cast<py::ssize_t>(k)) = v[k];
    return a;
  };
  py::dict d;
  d["i"] = py::array_t<std::uint32_t>(static_cast<py::ssize_t>(i_idx.size()), i_idx.data());
  d["j"] = py::array_t<std::uint32_t>(static_cast<py::ssize_t>(j_idx.size()), j_idx.data());
  d["id_i"] = py::array_t<ParticleId>(static_cast<py::ssize_t>(i_id.size()), i_id.data());
  d["id_j"] = py::array_t<ParticleId>(static_cast<py::ssize_t>(j_id.size()), j_id.data());
  d["touching"] = bools(touching);
  d["bridged"] = bools(bridged);
  d["bridge_volume_m3"] =
      py::array_t<double>(static_cast<py::ssize_t>(volume.size()), volume.data());
  d["overlap_m"] = py::array_t<double>(static_cast<py::ssize_t>(overlap.size()), overlap.data());
  return d;
}

std::unique_ptr<PyRun> make_run(std::shared_ptr<CallState> state,
                                const std::function<SteppedDrumRun()>& open) {
  auto r = std::make_unique<PyRun>();
  r->state = std::move(state);
  r->run.emplace(call_released(*r->state, open));
  return r;
}

} // namespace

void bind_run(py::module_& m) {
  py::class_<Progress>(m, "Progress", "What a progress callback is given.")
      .def_readonly("stage", &Progress::stage, "'fill' or 'run'")
      .def_readonly("done", &Progress::done, "run: rotations done; fill: simulated time (s)")
      .def_readonly("total", &Progress::total,
                    "run: rotations of the run; fill: particles inserted")
      .def_readonly("rate_per_hour", &Progress::rate_per_hour,
                    "run: simulated rotations per wall-clock hour")
      .def_readonly("eta_s", &Progress::eta_s,
                    "run: seconds to the end; fill: kinetic energy per particle (J)")
      .def("__repr__", [](const Progress& p) {
        return fmt::format("<granudrum.Progress {} {:.4g}/{:.4g}>", p.stage, p.done, p.total);
      });

  py::class_<RunResult>(m, "RunResult", "The end of a run call (summary.json has the rest).")
      .def_readonly("completed", &RunResult::completed,
                    "reached run.rotations (False: stopped, resume it; or a Run's pause)")
      .def_readonly("steps", &RunResult::steps)
      .def_readonly("simulated_rotations", &RunResult::simulated_rotations)
      .def_readonly("wall_seconds", &RunResult::wall_seconds)
      .def_readonly("ns_per_particle_step", &RunResult::ns_per_particle_step)
      .def_readonly("picture_written", &RunResult::picture_written)
      .def("__repr__", [](const RunResult& r) {
        return fmt::format("<granudrum.RunResult {} at step {}, N_r = {:.4f}>",
                           r.completed ? "completed" : "not completed", r.steps,
                           r.simulated_rotations);
      });

  m.def(
      "run",
      [](const PyConfig& config, const std::filesystem::path& outdir,
         const std::optional<PyBed>& bed, bool force, const py::object& progress,
         const py::object& log, double stop_at_rotations) {
        auto state = call_state(progress, log);
        RunOptions o = run_options(outdir, state, stop_at_rotations);
        const Bed b = fresh_run_inputs(config, bed, o, force, *state);
        return call_released(*state, [&] { return run_drum(config.config, b, o); });
      },
      py::arg("config"), py::arg("outdir"), py::arg("bed") = py::none(), py::kw_only(),
      py::arg("force") = false, py::arg("progress") = py::none(), py::arg("log") = py::none(),
      py::arg("stop_at_rotations") = 0.0,
      "granudrum run CONFIG [--bed BED] -o OUTDIR: fills first without a bed; returns RunResult. "
      "progress(p) is called about every 0.25 s; False, an exception or Ctrl-C stops the run with "
      "a checkpoint (the exception is raised afterwards).");
  m.def(
      "resume",
      [](const std::filesystem::path& outdir, const py::object& progress, const py::object& log,
         double stop_at_rotations) {
        auto state = call_state(progress, log);
        const RunOptions o = run_options(outdir, state, stop_at_rotations);
        return call_released(*state, [&] { return resume_drum(o); });
      },
      py::arg("outdir"), py::kw_only(), py::arg("progress") = py::none(),
      py::arg("log") = py::none(), py::arg("stop_at_rotations") = 0.0,
      "granudrum run --resume OUTDIR [--stop-at-rotations N_r].");

  py::class_<PyRun>(m, "Run", R"(A drum run driven in steps from Python (docs/python.md).

Run(config, outdir, bed=None) starts the run that granudrum run starts, Run.resume(outdir) goes on
with a stopped one, Run.open(outdir) reads the state of a checkpoint. step(n) advances n steps
without the GIL; the run samples, snapshots and checkpoints at the steps an uninterrupted run
does, so its files are the program's byte for byte. Between steps the particles are numpy
views of the engine's own arrays (no copies, read-only, in storage order, which the engine
re-sorts along the drum now and then: match rows by `ids`).)")
      .def(py::init([](const PyConfig& config, const std::filesystem::path& outdir,
                       const std::optional<PyBed>& bed, bool force, const py::object& progress,
                       const py::object& log, double stop_at_rotations) {
             auto state = call_state(progress, log);
             RunOptions o = run_options(outdir, state, stop_at_rotations);
             const Bed b = fresh_run_inputs(config, bed, o, force, *state);
             return make_run(state, [&] { return SteppedDrumRun::start(config.config, b, o); });
           }),
           py::arg("config"), py::arg("outdir"), py::arg("bed") = py::none(), py::kw_only(),
           py::arg("force") = false, py::arg("progress") = py::none(), py::arg("log") = py::none(),
           py::arg("stop_at_rotations") = 0.0)
      .def_static(
          "resume",
          [](const std::filesystem::path& outdir, const py::object& progress, const py::object& log,
             double stop_at_rotations) {
            auto state = call_state(progress, log);
            const RunOptions o = run_options(outdir, state, stop_at_rotations);
            return make_run(state, [&] { return SteppedDrumRun::resume(o); });
          },
          py::arg("outdir"), py::kw_only(), py::arg("progress") = py::none(),
          py::arg("log") = py::none(), py::arg("stop_at_rotations") = 0.0,
          "Continues the run in OUTDIR from its checkpoint (as granudrum run --resume).")
      .def_static(
          "open",
          [](const std::filesystem::path& outdir) {
            return make_run(call_state(py::none(), py::bool_(false)),
                            [&] { return SteppedDrumRun::inspect(outdir); });
          },
          py::arg("outdir"),
          "The state of OUTDIR/checkpoint.bin, read only: nothing in the folder is locked or "
          "changed, and step() is refused.")
      .def(
          "step",
          [](PyRun& r, std::uint64_t steps) {
            const std::uint64_t now = r.get().step();
            const std::uint64_t most = std::numeric_limits<std::uint64_t>::max() - now;
            return r.advance_to(now + std::min(steps, most));
          },
          py::arg("steps"),
          "Runs `steps` steps (fewer at the end of the run, or when stopped); returns RunResult "
          "(completed at the run's last step, after its final outputs).")
      .def("advance_to", &PyRun::advance_to, py::arg("step"),
           "Runs up to step `step` (the run's step count, at most total_steps).")
      .def(
          "finish", [](PyRun& r) { return r.advance_to(r.run->total_steps()); },
          "Runs to the end (the final snapshot, summary, fit and pictures).")
      .def_property(
          "progress", [](const PyRun& r) { return r.state->progress; },
          [](PyRun& r, py::object f) { r.state->progress = std::move(f); },
          "Called with a Progress about every 0.25 s of stepping; False stops the run.")
      .def_property(
          "log", [](const PyRun& r) { return r.state->log; },
          [](PyRun& r, py::object f) { r.state->log = std::move(f); },
          "The run's notices: None to sys.stderr, False nowhere, or a callable.")
      .def_property_readonly("step_count", [](const PyRun& r) { return r.get().step(); })
      .def_property_readonly("total_steps", [](const PyRun& r) { return r.get().total_steps(); })
      .def_property_readonly(
          "sample_every", [](const PyRun& r) { return r.get().sample_every(); },
          "run.sample_every_steps: a sample (a time-series row) at its multiples")
      .def_property_readonly("time_s", [](const PyRun& r) { return r.get().time_s(); })
      .def_property_readonly(
          "rotations", [](const PyRun& r) { return r.get().rotations(); }, "N_r = |omega| t / 2 pi")
      .def_property_readonly("dt_s",
                             [](const PyRun& r) { return r.get().simulation().parameters().dt; })
      .def_property_readonly(
          "period_s",
          [](const PyRun& r) { return 2.0 * pi / std::abs(r.get().drum().omega_rad_s); })
      .def_property_readonly(
          "drum_angle_rad",
          [](const PyRun& r) { return r.get().simulation().walls()[0].motion.angle(); })
      .def_property_readonly(
          "drum",
          [](const PyRun& r) {
            const DrumGeometry& d = r.get().drum();
            py::dict out;
            out["diameter_m"] = d.diameter_m;
            out["length_m"] = d.length_m;
            out["n_facets"] = d.n_facets;
            out["omega_rad_s"] = d.omega_rad_s;
            return out;
          },
          "The drum simulated: diameter_m, length_m, n_facets, omega_rad_s.")
      .def_property_readonly("finished", [](const PyRun& r) { return r.get().finished(); })
      .def_property_readonly("stopped", [](const PyRun& r) { return r.get().stopped(); })
      .def_property_readonly("read_only", [](const PyRun& r) { return r.get().read_only(); })
      .def_property_readonly("config",
                             [](const PyRun& r) {
                               return PyConfig{r.get().config(), std::nullopt};
                             })
      .def_property_readonly("particle_count",
                             [](const PyRun& r) { return r.get().simulation().particles().size(); })
      .def(
          "arrays",
          [](py::object self) {
            const PyRun& r = self.cast<const PyRun&>();
            return particle_views(r.get().simulation().particles(), self);
          },
          "Read-only views (no copies) of every particle field: id, position (N, 3), velocity, "
          "angular_velocity, force, torque, radius, mass, wet (bool), liquid_volume; live: they "
          "change as the run steps.")
      .def(
          "granule_labels",
          [](const PyRun& r) {
            const std::vector<std::int32_t> l = r.get().granule_labels();
            return py::array_t<std::int32_t>(static_cast<py::ssize_t>(l.size()), l.data());
          },
          "A copy: each particle's granule at the last sample (0: the seed granule, the id in "
          "mode 'population', -1: none), in storage order.")
      .def(
          "pairs", [](const PyRun& r) { return pairs_of(r.get().simulation()); },
          "A copy of every particle pair in contact or joined by a bridge: i, j (storage "
          "indices), id_i, id_j, touching, bridged, bridge_volume_m3, overlap_m (negative: a "
          "bridge's gap).")
      .def("__repr__", [](const PyRun& r) {
        if (r.busy.load())
          return std::string("<granudrum.Run stepping>");
        const SteppedDrumRun& s = *r.run;
        return fmt::format("<granudrum.Run step {}/{}, N_r = {:.4f}{}>", s.step(), s.total_steps(),
                           s.rotations(),
                           s.read_only()  ? ", read only"
                           : s.stopped()  ? ", stopped"
                           : s.finished() ? ", finished"
                                          : "");
      });
}

} // namespace granudrum::python
