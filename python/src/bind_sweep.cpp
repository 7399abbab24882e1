// Parameter sweeps for the Python module: run (each run a process of the granudrum program, as
// `granudrum sweep` does), list and collect.
#include "bindings.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/sweep/sweep_results.hpp"
#include "granudrum/sweep/sweep_runner.hpp"
#include "granudrum/sweep/sweep_spec.hpp"

#include <fmt/format.h>

namespace granudrum::python {

void bind_sweep(py::module_& m) {
  m.def(
      "sweep",
      [](const std::filesystem::path& sweep_file, const std::filesystem::path& outdir,
         std::size_t jobs, const std::vector<std::string>& set, const std::string& part,
         std::optional<int> threads_per_run, bool force, bool retry_failed, bool plots,
         const std::filesystem::path& executable, const py::object& log) {
        auto state = std::make_shared<CallState>();
        state->log = log;
        sweep::SweepOptions o;
        o.sweep_file = sweep_file;
        o.outdir = outdir;
        o.executable = executable;
        o.base_overrides = set;
        o.jobs = jobs;
        o.threads_per_run = threads_per_run;
        std::tie(o.part_k, o.part_n) = sweep::parse_part(part);
        o.force = force;
        o.retry_failed = retry_failed;
        o.plots = plots;
        o.tools_dir = tools_dir();
        o.stop_requested = &state->stop;
        o.log = state->log_callback(state);
        std::optional<sweep::SweepOutcome> r;
        {
          InterruptScope interrupt(*state);
          py::gil_scoped_release release;
          r = sweep::run_sweep(o);
        }
        state->rethrow();
        py::dict d;
        d["runs"] = r->runs;
        d["already_done"] = r->already_done;
        d["done"] = r->done;
        d["failed"] = r->failed;
        d["unfinished"] = r->unfinished;
        d["stopped"] = r->stopped;
        d["problems"] = r->problems;
        return d;
      },
      py::arg("sweep_file"), py::arg("outdir"), py::kw_only(), py::arg("jobs") = 1,
      py::arg("set") = std::vector<std::string>{}, py::arg("part") = "1/1",
      py::arg("threads_per_run") = py::none(), py::arg("force") = false,
      py::arg("retry_failed") = false, py::arg("plots") = true, py::arg("executable"),
      py::arg("log") = py::none(),
      "granudrum sweep (the wrapper granudrum.sweep gives `executable`).");
  m.def(
      "sweep_runs",
      [](const std::filesystem::path& sweep_file, const std::vector<std::string>& set,
         const std::string& part) {
        const sweep::ExpandedSweep e = sweep::expand(sweep::load_sweep(sweep_file, set));
        const auto [k, n] = sweep::parse_part(part);
        py::list runs;
        for (std::size_t i : sweep::part_runs(e, k, n)) {
          const sweep::RunSpec& r = e.runs[i];
          py::dict d;
          d["index"] = r.index;
          d["id"] = r.id;
          d["point"] = r.point;
          d["bed"] = r.bed;
          d["seed"] = r.seed;
          d["bed_id"] = r.bed_id;
          d["overrides"] = r.overrides;
          runs.append(d);
        }
        return runs;
      },
      py::arg("sweep_file"), py::arg("set") = std::vector<std::string>{}, py::arg("part") = "1/1",
      "The runs of a sweep (granudrum sweep --list), nothing run.");
  m.def(
      "sweep_collect",
      [](const std::filesystem::path& dir, bool plots, const py::object& log) {
        auto state = std::make_shared<CallState>();
        state->log = log;
        sweep::CollectOptions c;
        c.dir = dir;
        c.tools_dir = tools_dir();
        c.plots = plots;
        c.log = state->log_callback(state);
        std::optional<sweep::SweepTables> t;
        {
          py::gil_scoped_release release;
          t = sweep::collect(c);
        }
        state->rethrow();
        py::dict d;
        d["runs"] = t->runs;
        d["done"] = t->done;
        d["failed"] = t->failed;
        d["unfinished"] = t->unfinished;
        d["not_started"] = t->not_started;
        return d;
      },
      py::arg("dir"), py::kw_only(), py::arg("plots") = true, py::arg("log") = py::none(),
      "granudrum sweep --collect DIR: results.csv, points.csv and the plots from the runs.");
}

} // namespace granudrum::python
