// VTK XML writers (particles, facet mesh) in ASCII or appended binary (raw, or zlib-compressed
// blocks as vtkXMLWriter writes them), and the .pvd time collection, all written atomically.
//
// Each file's content is described once (describe_particles, and the mesh in write_mesh_vtu) to
// a "sink" of the format: XML text, and arrays given by their length and a getter of the i-th
// value. The ascii sink prints them. The raw binary file is written in two passes: the XML with
// every array's offset (known from the lengths alone), then the values streamed to the file in
// small pieces, so that a frame of a million particles needs no copy of itself in memory. The
// zlib sink compresses each array block by block into memory (the compressed sizes, and so the
// offsets, are known only then) and writes the XML and the blocks after.
#include "granudrum/io/vtk_writer.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/core/vec3.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/particles/particle_store.hpp"
#include "granudrum/walls/facet_mesh.hpp"
#include "granudrum/walls/rigid_motion.hpp"

#include <fmt/format.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <concepts>
#include <cstring>
#include <functional>
#include <iterator>
#include <optional>
#include <type_traits>
#include <utility>

namespace granudrum {

namespace {

constexpr int vtk_vertex = 1;  // VTK cell type VTK_VERTEX
constexpr int vtk_polygon = 7; // VTK cell type VTK_POLYGON

// zlib blocks: the uncompressed size of each block but the last is VTK's own (vtkXMLWriter's
// BlockSize), which is also deflate's window, so larger blocks would compress no better.
constexpr std::size_t zlib_block_bytes = 32768;
// Z_BEST_SPEED: on the particle arrays zlib's default level 6 (VTK's too) saves little more for
// much more time (bench/results/2026-12-21-binary-vtu.md).
constexpr int zlib_level = Z_BEST_SPEED;
// Raw binary: the values go to the file in pieces of this size.
constexpr std::size_t raw_chunk_bytes = 65536;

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

// The VTK type of an integer array's values.
template <class T>
constexpr std::string_view vtk_type_name() {
  if constexpr (std::is_same_v<T, std::uint8_t>)
    return "UInt8";
  else if constexpr (std::is_same_v<T, std::uint32_t>)
    return "UInt32";
  else if constexpr (std::is_same_v<T, std::int32_t>)
    return "Int32";
  else if constexpr (std::is_same_v<T, std::int64_t>)
    return "Int64";
  else
    static_assert(!sizeof(T), "no VTK array type for this integer");
}

// The XML of the file up to its first array, and after its last one.
std::string file_head(VtkFormat format) {
  std::string out = "<?xml version=\"1.0\"?>\n";
  out += "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" "
         "header_type=\"UInt64\"";
  if (format == VtkFormat::binary_zlib)
    out += " compressor=\"vtkZLibDataCompressor\"";
  out += ">\n";
  out += "  <UnstructuredGrid>\n";
  return out;
}
constexpr std::string_view grid_end = "    </Piece>\n  </UnstructuredGrid>\n";
// The appended block starts right after the underscore; VTK finds its end from the arrays'
// headers.
constexpr std::string_view appended_begin = "  <AppendedData encoding=\"raw\">\n   _";
constexpr std::string_view appended_end = "\n  </AppendedData>\n</VTKFile>\n";

void append_array_element(std::string& xml, std::string_view type, std::string_view name,
                          int components) {
  xml += "        <DataArray type=\"";
  xml += type;
  xml += "\" Name=\"";
  append_xml_escaped(xml, name);
  xml += '"';
  if (components != 1)
    fmt::format_to(std::back_inserter(xml), " NumberOfComponents=\"{}\"", components);
}

void append_appended_element(std::string& xml, std::string_view type, std::string_view name,
                             int components, std::size_t offset) {
  append_array_element(xml, type, name, components);
  fmt::format_to(std::back_inserter(xml), " format=\"appended\" offset=\"{}\"/>\n", offset);
}

// ---- Little-endian bytes, whatever the host's byte order -------------------------------------

// The bits of a value as the unsigned integer of its size (two's complement for signed ones).
std::uint64_t bits_of(double v) {
  return std::bit_cast<std::uint64_t>(v);
}
// (auto: a return type of make_unsigned_t<T> would be formed for T = double too while the
// call bits_of(double) picks its overload, a hard error in clang 14.)
template <std::integral T>
auto bits_of(T v) {
  return static_cast<std::make_unsigned_t<T>>(v);
}

// Stores `bits` at out[0 .. sizeof(U)) lowest byte first; compilers turn this into one plain
// store on a little-endian host.
template <std::unsigned_integral U>
void store_le(char* out, U bits) {
  for (std::size_t k = 0; k < sizeof(U); ++k)
    out[k] = static_cast<char>(static_cast<std::uint8_t>(bits >> (8 * k)));
}

// Little-endian values cut into blocks of `block_bytes`: each full block, and the last partial
// one at finish(), goes to `consume`. A value may straddle two blocks, as VTK's blocks (counted
// in bytes, not values) allow.
class BlockStream {
public:
  BlockStream(std::size_t block_bytes, std::function<void(std::string_view)> consume)
      : block_bytes_(block_bytes), buffer_(block_bytes + sizeof(std::uint64_t), '\0'),
        consume_(std::move(consume)) {}

  template <std::unsigned_integral U>
  void put(U bits) {
    store_le(buffer_.data() + used_, bits);
    used_ += sizeof(U);
    if (used_ >= block_bytes_) {
      consume_(std::string_view(buffer_.data(), block_bytes_));
      used_ -= block_bytes_;
      std::memmove(buffer_.data(), buffer_.data() + block_bytes_, used_);
    }
  }
  void put_double(double v) { put(bits_of(v)); }
  void put_vec3(const Vec3& v) {
    put(bits_of(v.x));
    put(bits_of(v.y));
    put(bits_of(v.z));
  }

  void finish() {
    if (used_ > 0)
      consume_(std::string_view(buffer_.data(), used_));
    used_ = 0;
  }

private:
  std::size_t block_bytes_;
  std::string buffer_; // a block and room for the value that completes it
  std::size_t used_ = 0;
  std::function<void(std::string_view)> consume_;
};

// ---- The sinks: what each format does with the text and the arrays of a file ----------------
// Each has text(xml), reals(name, n, get) (Float64, get(i) -> double), vectors(name, n, get)
// (Float64 x 3, get(i) -> Vec3) and integers<T>(name, n, get) (get(i) -> T).

// ascii: the arrays printed in the XML (Float64 with 9 significant digits, see the header).
class AsciiSink {
public:
  explicit AsciiSink(std::size_t reserve) {
    xml_ = file_head(VtkFormat::ascii);
    xml_.reserve(reserve);
  }

  void text(std::string_view t) { xml_ += t; }

  template <class Get>
  void reals(std::string_view name, std::size_t n, Get get) {
    scalars("Float64", name, n, [&](std::size_t i) { append_real(get(i)); });
  }

  template <class Get>
  void vectors(std::string_view name, std::size_t n, Get get) {
    begin("Float64", name, 3);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3 v = get(i);
      xml_ += "          ";
      append_real(v.x);
      xml_ += ' ';
      append_real(v.y);
      xml_ += ' ';
      append_real(v.z);
      xml_ += '\n';
    }
    end();
  }

  template <class T, class Get>
  void integers(std::string_view name, std::size_t n, Get get) {
    scalars(vtk_type_name<T>(), name, n, [&](std::size_t i) {
      fmt::format_to(std::back_inserter(xml_), "{}", static_cast<long long>(T{get(i)}));
    });
  }

  void write(const std::filesystem::path& path) {
    xml_ += grid_end;
    xml_ += "</VTKFile>\n";
    write_file_atomic(path, xml_);
  }

private:
  void append_real(double v) { fmt::format_to(std::back_inserter(xml_), "{:.9g}", v); }

  void begin(std::string_view type, std::string_view name, int components) {
    append_array_element(xml_, type, name, components);
    xml_ += " format=\"ascii\">\n";
  }
  void end() { xml_ += "        </DataArray>\n"; }

  // Scalars, several per line to keep the file compact and readable.
  template <class Print>
  void scalars(std::string_view type, std::string_view name, std::size_t n, Print print) {
    constexpr std::size_t per_line = 8;
    begin(type, name, 1);
    for (std::size_t i = 0; i < n; ++i) {
      xml_ += i % per_line == 0 ? "          " : " ";
      print(i);
      if (i % per_line == per_line - 1 || i + 1 == n)
        xml_ += '\n';
    }
    end();
  }

  std::string xml_;
};

// binary, first pass: the XML, each array's offset following from the lengths before it (each
// array is its UInt64 byte count, then its bytes).
class RawLayoutSink {
public:
  RawLayoutSink() : xml_(file_head(VtkFormat::binary)) {}

  void text(std::string_view t) { xml_ += t; }
  template <class Get>
  void reals(std::string_view name, std::size_t n, Get) {
    add("Float64", name, 1, n * sizeof(double));
  }
  template <class Get>
  void vectors(std::string_view name, std::size_t n, Get) {
    add("Float64", name, 3, n * 3 * sizeof(double));
  }
  template <class T, class Get>
  void integers(std::string_view name, std::size_t n, Get) {
    add(vtk_type_name<T>(), name, 1, n * sizeof(T));
  }

  // The size of the appended block.
  std::size_t bytes() const { return offset_; }

  // The XML up to the first byte of the appended block.
  std::string take() {
    xml_ += grid_end;
    xml_ += appended_begin;
    return std::move(xml_);
  }

private:
  void add(std::string_view type, std::string_view name, int components, std::size_t bytes) {
    append_appended_element(xml_, type, name, components, offset_);
    offset_ += sizeof(std::uint64_t) + bytes;
  }

  std::string xml_;
  std::size_t offset_ = 0;
};

// binary, second pass: the appended block, streamed to the file. The text is the first pass's.
class RawDataSink {
public:
  explicit RawDataSink(AtomicFileWriter& file)
      : stream_(raw_chunk_bytes, [&file](std::string_view bytes) { file.write(bytes); }) {}

  void text(std::string_view) {}
  template <class Get>
  void reals(std::string_view, std::size_t n, Get get) {
    stream_.put(std::uint64_t{n * sizeof(double)});
    for (std::size_t i = 0; i < n; ++i)
      stream_.put_double(get(i));
  }
  template <class Get>
  void vectors(std::string_view, std::size_t n, Get get) {
    stream_.put(std::uint64_t{n * 3 * sizeof(double)});
    for (std::size_t i = 0; i < n; ++i)
      stream_.put_vec3(get(i));
  }
  template <class T, class Get>
  void integers(std::string_view, std::size_t n, Get get) {
    stream_.put(std::uint64_t{n * sizeof(T)});
    for (std::size_t i = 0; i < n; ++i)
      stream_.put(bits_of(T{get(i)}));
  }

  void finish() { stream_.finish(); }

private:
  BlockStream stream_;
};

// binary_zlib: the XML and the compressed block in memory. Each array is vtkZLibDataCompressor's
// layout (vtkXMLWriter::StartCompression): UInt64 words [number of blocks, uncompressed block
// size, uncompressed size of the last block when it is partial (else 0), compressed size of each
// block], then each block as one zlib stream.
class ZlibSink {
public:
  // `reserve`: the raw size of the arrays, which the compressed block hardly ever exceeds (the
  // memory is taken as the block grows; reserving spares its copies as it grows).
  ZlibSink(std::filesystem::path path, std::size_t reserve)
      : path_(std::move(path)), xml_(file_head(VtkFormat::binary_zlib)) {
    block_.reserve(reserve);
  }

  void text(std::string_view t) { xml_ += t; }
  template <class Get>
  void reals(std::string_view name, std::size_t n, Get get) {
    BlockStream& s = begin("Float64", name, 1, n * sizeof(double));
    for (std::size_t i = 0; i < n; ++i)
      s.put_double(get(i));
    end();
  }
  template <class Get>
  void vectors(std::string_view name, std::size_t n, Get get) {
    BlockStream& s = begin("Float64", name, 3, n * 3 * sizeof(double));
    for (std::size_t i = 0; i < n; ++i)
      s.put_vec3(get(i));
    end();
  }
  template <class T, class Get>
  void integers(std::string_view name, std::size_t n, Get get) {
    BlockStream& s = begin(vtk_type_name<T>(), name, 1, n * sizeof(T));
    for (std::size_t i = 0; i < n; ++i)
      s.put(bits_of(T{get(i)}));
    end();
  }

  void write() {
    xml_ += grid_end;
    xml_ += appended_begin;
    AtomicFileWriter file(path_);
    file.write(xml_);
    file.write(block_);
    file.write(appended_end);
    file.commit();
  }

private:
  BlockStream& begin(std::string_view type, std::string_view name, int components,
                     std::size_t bytes) {
    append_appended_element(xml_, type, name, components, block_.size());
    const std::size_t last = bytes % zlib_block_bytes;
    const std::size_t blocks = bytes / zlib_block_bytes + (last != 0 ? 1 : 0);
    header_ = block_.size();
    next_block_ = 0;
    for (const std::size_t word : {blocks, zlib_block_bytes, last})
      append_word(word);
    for (std::size_t b = 0; b < blocks; ++b)
      append_word(0); // each block's compressed size, filled in by compress()
    stream_.emplace(zlib_block_bytes, [this](std::string_view raw) { compress(raw); });
    return *stream_;
  }

  void end() {
    stream_->finish();
    stream_.reset();
  }

  void append_word(std::size_t word) {
    const std::size_t at = block_.size();
    block_.resize(at + sizeof(std::uint64_t));
    store_le(block_.data() + at, std::uint64_t{word});
  }

  // One zlib stream per block, as vtkZLibDataCompressor's compress2 makes it; the deflate state
  // is made once per file and reset for each block instead of allocated anew per block.
  void compress(std::string_view raw) {
    if (!deflater_)
      deflater_.emplace(path_);
    const std::size_t at = block_.size();
    z_stream& z = deflater_->stream;
    block_.resize(at + deflateBound(&z, static_cast<uLong>(raw.size())));
    // zlib declares next_in non-const; deflate only reads through it.
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(raw.data()));
    z.avail_in = static_cast<uInt>(raw.size());
    z.next_out = reinterpret_cast<Bytef*>(block_.data() + at);
    z.avail_out = static_cast<uInt>(block_.size() - at);
    const int status = deflate(&z, Z_FINISH);
    if (status != Z_STREAM_END) {
      throw Error(fmt::format("cannot write '{}': zlib compression failed ({})", path_.string(),
                              zError(status)));
    }
    const std::size_t out_bytes = z.total_out;
    deflateReset(&z);
    block_.resize(at + out_bytes);
    const std::size_t word = header_ + (3 + next_block_++) * sizeof(std::uint64_t);
    store_le(block_.data() + word, std::uint64_t{out_bytes});
  }

  // zlib's deflate state, ended when the sink is done.
  struct Deflater {
    explicit Deflater(const std::filesystem::path& path) {
      const int status = deflateInit(&stream, zlib_level);
      if (status != Z_OK) {
        throw Error(fmt::format("cannot write '{}': zlib compression failed ({})", path.string(),
                                zError(status)));
      }
    }
    Deflater(const Deflater&) = delete;
    Deflater& operator=(const Deflater&) = delete;
    ~Deflater() { deflateEnd(&stream); }
    z_stream stream{};
  };

  std::filesystem::path path_;
  std::string xml_;
  std::string block_;                 // the appended data
  std::optional<BlockStream> stream_; // the array being compressed
  std::optional<Deflater> deflater_;  // made at the first block
  std::size_t header_ = 0;            // where its header starts in block_
  std::size_t next_block_ = 0;        // its blocks compressed so far
};

// Writes the file that `describe(sink)` describes, in `format`.
template <class Describe>
void write_vtu(const std::filesystem::path& path, VtkFormat format, std::size_t ascii_reserve,
               Describe describe) {
  switch (format) {
  case VtkFormat::ascii: {
    AsciiSink sink(ascii_reserve);
    describe(sink);
    sink.write(path);
    return;
  }
  case VtkFormat::binary: {
    RawLayoutSink layout;
    describe(layout);
    const std::string xml = layout.take();
    AtomicFileWriter file(path);
    file.write(xml);
    RawDataSink data(file);
    describe(data);
    data.finish();
    file.write(appended_end);
    file.commit();
    return;
  }
  case VtkFormat::binary_zlib: {
    RawLayoutSink layout;
    describe(layout);
    ZlibSink sink(path, layout.bytes());
    describe(sink);
    sink.write();
    return;
  }
  }
  throw Error(fmt::format("cannot write '{}': unknown VTK format {}", path.string(),
                          static_cast<int>(format)));
}

// The cells: connectivity, offsets (the end of each cell's points) and types.
template <class Sink, class Connectivity, class Offsets>
void describe_cells(Sink& out, std::size_t points, std::size_t cells, Connectivity connectivity,
                    Offsets offsets, std::uint8_t type) {
  out.text("      <Cells>\n");
  out.template integers<std::int64_t>("connectivity", points, connectivity);
  out.template integers<std::int64_t>("offsets", cells, offsets);
  out.template integers<std::uint8_t>("types", cells, [type](std::size_t) { return type; });
  out.text("      </Cells>\n");
}

template <class Sink>
void describe_particles(Sink& out, const ParticleStore& particles,
                        std::span<const std::int32_t> extra_int_field,
                        std::string_view extra_int_name) {
  const std::size_t n = particles.size();
  const auto radius = particles.radius();
  const auto velocity = particles.velocity();
  const auto angular_velocity = particles.angular_velocity();
  const auto wet = particles.wet();
  const auto id = particles.id();
  const auto liquid_volume = particles.liquid_volume();
  const auto position = particles.position();
  out.text(fmt::format("    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n", n, n));
  out.text("      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
  out.reals("radius", n, [&](std::size_t i) { return radius[i]; });
  out.vectors("velocity", n, [&](std::size_t i) { return velocity[i]; });
  out.reals("speed", n, [&](std::size_t i) { return norm(velocity[i]); });
  out.vectors("angular_velocity", n, [&](std::size_t i) { return angular_velocity[i]; });
  out.template integers<std::uint8_t>("wet", n, [&](std::size_t i) { return wet[i]; });
  out.template integers<std::uint32_t>("id", n, [&](std::size_t i) { return id[i]; });
  out.reals("liquid_volume", n, [&](std::size_t i) { return liquid_volume[i]; });
  if (!extra_int_field.empty()) {
    out.template integers<std::int32_t>(extra_int_name, n,
                                        [&](std::size_t i) { return extra_int_field[i]; });
  }
  out.text("      </PointData>\n");
  out.text("      <Points>\n");
  out.vectors("position", n, [&](std::size_t i) { return position[i]; });
  out.text("      </Points>\n");
  // One VTK_VERTEX cell per particle: point i, ending at i + 1.
  describe_cells(
      out, n, n, [](std::size_t i) { return static_cast<std::int64_t>(i); },
      [](std::size_t i) { return static_cast<std::int64_t>(i + 1); },
      static_cast<std::uint8_t>(vtk_vertex));
}

} // namespace

void write_particles_vtu(const std::filesystem::path& path, const ParticleStore& particles,
                         VtkFormat format, std::span<const std::int32_t> extra_int_field,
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
  // ascii: up to about 230 bytes per particle (9 digits and an exponent for most values); a
  // reserve below the size would make the string grow to twice the file while it is written.
  write_vtu(path, format, 256 + n * 240, [&](auto& sink) {
    describe_particles(sink, particles, extra_int_field, extra_int_name);
  });
}

void write_mesh_vtu(const std::filesystem::path& path, const FacetMesh& mesh,
                    const RigidRotation& motion, VtkFormat format) {
  const std::size_t facets = mesh.size();
  std::vector<Vec3> points;
  points.reserve(mesh.vertex_count());
  std::vector<Vec3> normals(facets);
  std::vector<std::int64_t> offsets(facets);
  for (std::size_t f = 0; f < facets; ++f) {
    for (const Vec3& v : mesh.vertices(f))
      points.push_back(motion.to_world(v));
    offsets[f] = static_cast<std::int64_t>(points.size());
    normals[f] = motion.direction_to_world(mesh.normal(f));
  }
  write_vtu(path, format, 256 + points.size() * 80 + facets * 120, [&](auto& out) {
    out.text(fmt::format("    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n", points.size(),
                         facets));
    out.text("      <CellData Normals=\"normal\">\n");
    out.vectors("normal", facets, [&](std::size_t f) { return normals[f]; });
    out.template integers<std::int32_t>("facet", facets,
                                        [](std::size_t f) { return static_cast<std::int32_t>(f); });
    out.text("      </CellData>\n");
    out.text("      <Points>\n");
    out.vectors("position", points.size(), [&](std::size_t k) { return points[k]; });
    out.text("      </Points>\n");
    // Each facet has its own copy of its vertices: the connectivity is 0, 1, 2, ...
    describe_cells(
        out, points.size(), facets, [](std::size_t k) { return static_cast<std::int64_t>(k); },
        [&](std::size_t f) { return offsets[f]; }, static_cast<std::uint8_t>(vtk_polygon));
  });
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
