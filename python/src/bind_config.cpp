// Configurations (from a file, a TOML string or a dict, checked as the program checks them),
// beds (read, written, filled) for the Python module.
#include "bindings.hpp"

#include "granudrum/io/bed_file.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <sstream>
#include <toml++/toml.h>

namespace granudrum::python {

namespace {

// A Python value as a TOML node; `key` names it in the message of a type TOML cannot hold.
std::unique_ptr<toml::node> to_toml_node(py::handle value, const std::string& key);

toml::table to_toml_table(const py::dict& d, const std::string& prefix) {
  toml::table t;
  for (const auto& [k, v] : d) {
    if (!py::isinstance<py::str>(k))
      throw Error(
          fmt::format("configuration key {} is not a string", py::repr(k).cast<std::string>()));
    const std::string key = k.cast<std::string>();
    const std::string path = prefix.empty() ? key : prefix + "." + key;
    if (v.is_none())
      continue; // None: the key's default, as if absent
    if (py::isinstance<py::dict>(v)) {
      t.insert(key, to_toml_table(v.cast<py::dict>(), path));
      continue;
    }
    std::unique_ptr<toml::node> node = to_toml_node(v, path);
    t.insert(key, std::move(*node));
  }
  return t;
}

std::unique_ptr<toml::node> to_toml_node(py::handle v, const std::string& key) {
  // bool before int: Python's bool is an int.
  if (py::isinstance<py::bool_>(v))
    return std::make_unique<toml::value<bool>>(v.cast<bool>());
  if (py::isinstance<py::int_>(v))
    return std::make_unique<toml::value<std::int64_t>>(v.cast<std::int64_t>());
  if (py::isinstance<py::float_>(v))
    return std::make_unique<toml::value<double>>(v.cast<double>());
  if (py::isinstance<py::str>(v))
    return std::make_unique<toml::value<std::string>>(v.cast<std::string>());
  if (py::hasattr(v, "__fspath__")) // a pathlib.Path (drum.stl_file)
    return std::make_unique<toml::value<std::string>>(
        py::module_::import("os").attr("fspath")(v).cast<std::string>());
  if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
    auto a = std::make_unique<toml::array>();
    for (const auto& item : v)
      a->push_back(std::move(*to_toml_node(item, key)));
    return a;
  }
  // numpy scalars and other numbers
  if (py::hasattr(v, "__float__") && py::hasattr(v, "dtype")) {
    const std::string kind = py::str(v.attr("dtype").attr("kind"));
    if (kind == "b")
      return std::make_unique<toml::value<bool>>(v.cast<bool>());
    if (kind == "i" || kind == "u")
      return std::make_unique<toml::value<std::int64_t>>(v.attr("__int__")().cast<std::int64_t>());
    return std::make_unique<toml::value<double>>(v.attr("__float__")().cast<double>());
  }
  throw Error(fmt::format("configuration key '{}': a value of type {} has no TOML form (give a "
                          "bool, int, float, str, list or dict)",
                          key, py::str(py::type::of(v).attr("__name__")).cast<std::string>()));
}

std::vector<std::string> overrides_of(const py::object& set) {
  if (set.is_none())
    return {};
  if (py::isinstance<py::str>(set))
    return {set.cast<std::string>()}; // one "key=value", not its characters
  return set.cast<std::vector<std::string>>();
}

py::object json_to_python(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(j.dump());
}

} // namespace

void bind_config(py::module_& m) {
  py::class_<PyConfig>(m, "Config", R"(A checked, fully resolved configuration (docs/config.md).

Made by load_config, config_from_toml, config_from_dict or default_config; immutable (with_overrides
gives a changed copy). to_toml() is the text a run writes as config.toml.)")
      .def(
          "to_toml", [](const PyConfig& c) { return to_toml(c.config); },
          "The resolved configuration as TOML, as a run's config.toml holds it.")
      .def(
          "to_dict", [](const PyConfig& c) { return json_to_python(to_json(c.config)); },
          "Every value, derived ones included, as summary.json's \"config\".")
      .def(
          "with_overrides",
          [](const PyConfig& c, const py::object& set) {
            const auto overrides = overrides_of(set);
            const std::string name = c.path ? c.path->string() : std::string("<config>");
            return PyConfig{parse_config(to_toml(c.config), name, overrides), c.path};
          },
          py::arg("set"),
          "A copy with --set style overrides (\"section.key=value\", one or a list) applied and "
          "checked.")
      .def_property_readonly(
          "path", [](const PyConfig& c) { return c.path; },
          "The file it was read from (None for a string or dict).")
      .def("__eq__", [](const PyConfig& a, const PyConfig& b) { return a.config == b.config; })
      .def("__repr__", [](const PyConfig& c) {
        return fmt::format("<granudrum.Config {} particles, {} rotations{}>",
                           c.config.particles.count, c.config.run.rotations,
                           c.path ? " from " + c.path->string() : std::string());
      });

  m.def(
      "load_config",
      [](const std::filesystem::path& path, const py::object& set) {
        return PyConfig{load_config(path, overrides_of(set)), path};
      },
      py::arg("path"), py::arg("set") = py::none(),
      "Reads and checks a configuration file, with --set style overrides; a bad file raises "
      "granudrum.Error with the program's message.");
  m.def(
      "config_from_toml",
      [](const std::string& text, const py::object& set, const std::string& name) {
        return PyConfig{parse_config(text, name, overrides_of(set)), std::nullopt};
      },
      py::arg("text"), py::arg("set") = py::none(), py::arg("name") = "<string>",
      "Parses and checks TOML text; `name` begins every message.");
  m.def(
      "config_from_dict",
      [](const py::dict& d, const py::object& set, const std::string& name) {
        std::ostringstream text;
        text << to_toml_table(d, "");
        return PyConfig{parse_config(text.str(), name, overrides_of(set)), std::nullopt};
      },
      py::arg("config"), py::arg("set") = py::none(), py::arg("name") = "<dict>",
      "Checks a nested dict {section: {key: value}} (a value None: its default) as the TOML "
      "file it would be.");
  m.def(
      "default_config",
      [] {
        return PyConfig{default_config(), std::nullopt};
      },
      "Every key at its default (the study's table).");
  m.def(
      "config_keys",
      [] {
        std::vector<std::string> keys;
        for (std::string_view k : config_keys())
          keys.emplace_back(k);
        return keys;
      },
      "Every key a configuration accepts, as dotted paths.");

  py::class_<PyBed>(m, "Bed", R"(A settled bed: the drum's size and the particles (a bed file).

arrays() gives read-only numpy views of its particles (no copies).)")
      .def_property_readonly("drum_diameter_m",
                             [](const PyBed& b) { return b.bed.drum_diameter_m; })
      .def_property_readonly("drum_length_m", [](const PyBed& b) { return b.bed.drum_length_m; })
      .def_property_readonly("drum_n_facets", [](const PyBed& b) { return b.bed.drum_n_facets; })
      .def_property_readonly("density_kg_m3", [](const PyBed& b) { return b.bed.density_kg_m3; })
      .def_property_readonly("fill_level", [](const PyBed& b) { return b.bed.fill_level; })
      .def_property_readonly("packing_fraction",
                             [](const PyBed& b) { return b.bed.packing_fraction; })
      .def_property_readonly("seed", [](const PyBed& b) { return b.bed.seed; })
      .def_property_readonly("path", [](const PyBed& b) { return b.path; })
      .def("__len__", [](const PyBed& b) { return b.bed.particles.size(); })
      .def(
          "arrays",
          [](py::object self) {
            return particle_views(self.cast<const PyBed&>().bed.particles, self);
          },
          "Read-only views of the particles: id, position (N, 3), velocity, angular_velocity, "
          "force, torque, radius, mass, wet, liquid_volume.")
      .def(
          "write",
          [](PyBed& b, const std::filesystem::path& path, bool force) {
            check_bed_output(path, force);
            write_bed(path, b.bed);
            b.path = path;
          },
          py::arg("path"), py::arg("force") = false,
          "Writes the bed file (as granudrum fill -o; force replaces only a bed file).")
      .def("__repr__", [](const PyBed& b) {
        return fmt::format("<granudrum.Bed {} particles, drum {:.4g} m x {:.4g} m, fill level "
                           "{:.4f}>",
                           b.bed.particles.size(), b.bed.drum_diameter_m, b.bed.drum_length_m,
                           b.bed.fill_level);
      });

  m.def(
      "read_bed",
      [](const std::filesystem::path& path) {
        return PyBed{read_bed(path), path};
      },
      py::arg("path"), "Reads and checks a bed file (bed.txt).");
  m.def(
      "fill",
      [](const PyConfig& c, const py::object& progress) {
        auto state = std::make_shared<CallState>();
        state->progress = progress;
        const ProgressCallback cb = state->progress_callback(state);
        std::optional<Bed> bed;
        {
          InterruptScope interrupt(*state);
          py::gil_scoped_release release;
          try {
            bed = make_bed(c.config, cb, &state->stop);
          } catch (const FillStopped&) {
            py::gil_scoped_acquire gil;
            state->rethrow(); // the callback's exception, or KeyboardInterrupt
            throw;
          }
        }
        state->rethrow();
        return PyBed{std::move(*bed), std::nullopt};
      },
      py::arg("config"), py::arg("progress") = py::none(),
      "Pours and settles a bed (granudrum fill). progress(p) is called with p.stage == 'fill', "
      "p.done the simulated time (s), p.total the particles inserted, p.eta_s the kinetic "
      "energy per particle (J); returning False stops the fill (granudrum.Stopped).");
}

} // namespace granudrum::python
