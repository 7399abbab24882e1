// VTK XML writers (particles, facet mesh) and the .pvd time collection, all in ASCII and written
// atomically through write_file_atomic.
#include "granudrum/io/vtk_writer.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/core/vec3.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/particles/particle_store.hpp"
#include "granudrum/walls/facet_mesh.hpp"
#include "granudrum/walls/rigid_motion.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <iterator>

namespace granudrum {

namespace {

constexpr int vtk_vertex = 1;  // VTK cell type VTK_VERTEX
constexpr int vtk_polygon = 7; // VTK cell type VTK_POLYGON

void append_xml_escaped(std::string& out, std::string_view text) {
  for (const char ch : text) {
    switch (ch) {
    case '&':
      out += "&amp;";
      break;
    case '<':
      out += "&lt;";
      break;
    case '>':
      out += "&gt;";
      break;
    case '"':
      out += "&quot;";
      break;
    case '\'':
      out += "&apos;";
      break;
    default:
      out += ch;
    }
  }
}

void begin_file(std::string& out) {
  out += "<?xml version=\"1.0\"?>\n";
  out += "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" "
         "header_type=\"UInt64\">\n";
  out += "  <UnstructuredGrid>\n";
}

void end_file(std::string& out) {
  out += "    </Piece>\n";
  out += "  </UnstructuredGrid>\n";
  out += "</VTKFile>\n";
}

void begin_array(std::string& out, std::string_view type, std::string_view name,
                 int components = 1) {
  out += "        <DataArray type=\"";
  out += type;
  out += "\" Name=\"";
  append_xml_escaped(out, name);
  out += '"';
  if (components != 1)
    fmt::format_to(std::back_inserter(out), " NumberOfComponents=\"{}\"", components);
  out += " format=\"ascii\">\n";
}

void end_array(std::string& out) {
  out += "        </DataArray>\n";
}

// Float64 values: 9 significant digits (see the header).
void append_real(std::string& out, double v) {
  fmt::format_to(std::back_inserter(out), "{:.9g}", v);
}

void append_vec3_line(std::string& out, const Vec3& v) {
  out += "          ";
  append_real(out, v.x);
  out += ' ';
  append_real(out, v.y);
  out += ' ';
  append_real(out, v.z);
  out += '\n';
}

void append_vec3_array(std::string& out, std::string_view name, std::span<const Vec3> values) {
  begin_array(out, "Float64", name, 3);
  for (const Vec3& v : values)
    append_vec3_line(out, v);
  end_array(out);
}

// Scalars, several per line to keep the file compact and readable.
template <class T, class Format>
void append_scalar_array(std::string& out, std::string_view type, std::string_view name,
                         std::span<const T> values, Format format) {
  constexpr std::size_t per_line = 8;
  begin_array(out, type, name);
  for (std::size_t i = 0; i < values.size(); ++i) {
    out += i % per_line == 0 ? "          " : " ";
    format(out, values[i]);
    if (i % per_line == per_line - 1 || i + 1 == values.size())
      out += '\n';
  }
  end_array(out);
}

void append_reals(std::string& out, std::string_view name, std::span<const double> values) {
  append_scalar_array(out, "Float64", name, values, append_real);
}

template <class T>
void append_integers(std::string& out, std::string_view type, std::string_view name,
                     std::span<const T> values) {
  append_scalar_array(out, type, name, values, [](std::string& o, T v) {
    fmt::format_to(std::back_inserter(o), "{}", static_cast<long long>(v));
  });
}

void append_cells(std::string& out, std::span<const std::int64_t> connectivity,
                  std::span<const std::int64_t> offsets, std::span<const std::uint8_t> types) {
  out += "      <Cells>\n";
  append_integers(out, "Int64", "connectivity", connectivity);
  append_integers(out, "Int64", "offsets", offsets);
  append_integers(out, "UInt8", "types", types);
  out += "      </Cells>\n";
}

} // namespace

void write_particles_vtu(const std::filesystem::path& path, const ParticleStore& particles,
                         std::span<const std::int32_t> extra_int_field,
                         std::string_view extra_int_name) {
  const std::size_t n = particles.size();
  if (!extra_int_field.empty()) {
    if (extra_int_field.size() != n) {
      throw Error(fmt::format("cannot write '{}': the field '{}' has {} values for {} particles",
                              path.string(), extra_int_name, extra_int_field.size(), n));
    }
    static constexpr std::array<std::string_view, 7> reserved{
        "radius", "velocity", "speed", "angular_velocity", "wet", "id", "liquid_volume"};
    if (extra_int_name.empty() ||
        std::find(reserved.begin(), reserved.end(), extra_int_name) != reserved.end()) {
      throw Error(fmt::format("cannot write '{}': the extra particle field needs a name other "
                              "than the built-in fields (got '{}')",
                              path.string(), extra_int_name));
    }
  }

  std::string out;
  out.reserve(256 + n * 200);
  begin_file(out);
  fmt::format_to(std::back_inserter(out),
                 "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n", n, n);

  out += "      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n";
  append_reals(out, "radius", particles.radius());
  append_vec3_array(out, "velocity", particles.velocity());
  std::vector<double> speed(n);
  for (std::size_t i = 0; i < n; ++i)
    speed[i] = norm(particles.velocity()[i]);
  append_reals(out, "speed", speed);
  append_vec3_array(out, "angular_velocity", particles.angular_velocity());
  append_integers(out, "UInt8", "wet", particles.wet());
  append_integers(out, "UInt32", "id", particles.id());
  append_reals(out, "liquid_volume", particles.liquid_volume());
  if (!extra_int_field.empty())
    append_integers(out, "Int32", extra_int_name, extra_int_field);
  out += "      </PointData>\n";

  out += "      <Points>\n";
  append_vec3_array(out, "position", particles.position());
  out += "      </Points>\n";

  std::vector<std::int64_t> connectivity(n);
  std::vector<std::int64_t> offsets(n);
  for (std::size_t i = 0; i < n; ++i) {
    connectivity[i] = static_cast<std::int64_t>(i);
    offsets[i] = static_cast<std::int64_t>(i + 1);
  }
  const std::vector<std::uint8_t> types(n, static_cast<std::uint8_t>(vtk_vertex));
  append_cells(out, connectivity, offsets, types);
  end_file(out);
  write_file_atomic(path, out);
}

void write_mesh_vtu(const std::filesystem::path& path, const FacetMesh& mesh,
                    const RigidRotation& motion) {
  const std::size_t facets = mesh.size();
  std::vector<Vec3> points;
  points.reserve(mesh.vertex_count());
  std::vector<Vec3> normals(facets);
  std::vector<std::int64_t> connectivity;
  connectivity.reserve(mesh.vertex_count());
  std::vector<std::int64_t> offsets(facets);
  std::vector<std::int32_t> facet_index(facets);
  for (std::size_t f = 0; f < facets; ++f) {
    for (const Vec3& v : mesh.vertices(f)) {
      connectivity.push_back(static_cast<std::int64_t>(points.size()));
      points.push_back(motion.to_world(v));
    }
    offsets[f] = static_cast<std::int64_t>(points.size());
    normals[f] = motion.direction_to_world(mesh.normal(f));
    facet_index[f] = static_cast<std::int32_t>(f);
  }
  const std::vector<std::uint8_t> types(facets, static_cast<std::uint8_t>(vtk_polygon));

  std::string out;
  out.reserve(256 + points.size() * 80 + facets * 120);
  begin_file(out);
  fmt::format_to(std::back_inserter(out),
                 "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n", points.size(), facets);
  out += "      <CellData Normals=\"normal\">\n";
  append_vec3_array(out, "normal", normals);
  append_integers(out, "Int32", "facet", std::span<const std::int32_t>(facet_index));
  out += "      </CellData>\n";
  out += "      <Points>\n";
  append_vec3_array(out, "position", points);
  out += "      </Points>\n";
  append_cells(out, connectivity, offsets, types);
  end_file(out);
  write_file_atomic(path, out);
}

PvdWriter::PvdWriter(std::filesystem::path pvd_path) : path_(std::move(pvd_path)) {}

void PvdWriter::add(double time_s, const std::filesystem::path& relative_file) {
  if (!std::isfinite(time_s)) {
    throw Error(fmt::format("'{}': frame '{}' has a non-finite time {}", path_.string(),
                            relative_file.string(), time_s));
  }
  frames_.emplace_back(time_s, relative_file.generic_string());
  write();
}

void PvdWriter::write() const {
  std::string out;
  out += "<?xml version=\"1.0\"?>\n";
  out += "<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n";
  out += "  <Collection>\n";
  for (const auto& [time, file] : frames_) {
    // Times in shortest round-trip form so that frames close in time stay distinct.
    fmt::format_to(std::back_inserter(out),
                   "    <DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"", time);
    append_xml_escaped(out, file);
    out += "\"/>\n";
  }
  out += "  </Collection>\n";
  out += "</VTKFile>\n";
  write_file_atomic(path_, out);
}

} // namespace granudrum
