// Unit tests of the binary .vtu formats (output.vtk_format = "binary", "binary_zlib"): a minimal
// reader of VTK's appended data, written here from the format's description, reads the particle
// and mesh files back and every value must come back bit for bit, in little-endian byte order.
#include "granudrum/core/constants.hpp"
#include "granudrum/io/vtk_writer.hpp"
#include "granudrum/particles/particle_store.hpp"
#include "granudrum/walls/facet_mesh.hpp"
#include "granudrum/walls/rigid_motion.hpp"

#include "support/files.hpp"

#include <gtest/gtest.h>
#include <zlib.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <regex>
#include <string>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

using testing::read_text;

// Little-endian words, decoded byte by byte whatever the host's order.
std::uint64_t le_word(const std::string& bytes, std::size_t at, std::size_t size) {
  std::uint64_t v = 0;
  for (std::size_t k = 0; k < size; ++k)
    v |= std::uint64_t{static_cast<unsigned char>(bytes.at(at + k))} << (8 * k);
  return v;
}

// One DataArray element of the XML: its attributes.
struct ArrayTag {
  std::string type, name;
  int components = 1;
  std::size_t offset = 0;
};

// An array read back: the raw little-endian bytes, and how its header described them.
struct ReadArray {
  ArrayTag tag;
  std::string bytes;
  std::size_t encoded_bytes = 0; // header and data in the appended block
  std::vector<std::uint64_t> header;
};

// The appended .vtu as this reader sees it: the XML's arrays by name, each decoded from the
// block that starts after the underscore of <AppendedData encoding="raw">.
struct AppendedVtu {
  std::string xml; // up to the underscore
  std::map<std::string, ReadArray> arrays;
  std::vector<std::string> order; // names in document order
  std::size_t block_end = 0;      // where the last array ends, from the block's start
  std::string after_block;        // the text after the last array
};

std::size_t type_size(const std::string& type) {
  if (type == "Float64" || type == "Int64" || type == "UInt64")
    return 8;
  if (type == "Int32" || type == "UInt32")
    return 4;
  if (type == "UInt8" || type == "Int8")
    return 1;
  ADD_FAILURE() << "unexpected type " << type;
  return 1;
}

AppendedVtu read_appended(const fs::path& file, bool zlib) {
  const std::string text = read_text(file);
  AppendedVtu out;
  const std::string marker = "<AppendedData encoding=\"raw\">";
  const std::size_t appended = text.find(marker);
  EXPECT_NE(appended, std::string::npos) << file;
  if (appended == std::string::npos)
    return out;
  const std::size_t underscore = text.find('_', appended + marker.size());
  EXPECT_EQ(text.substr(appended + marker.size(), underscore - appended - marker.size()), "\n   ");
  out.xml = text.substr(0, underscore);
  const std::size_t base = underscore + 1;

  const std::regex element(
      R"re(<DataArray type="(\w+)" Name="(\w+)"(?: NumberOfComponents="(\d+)")? format="appended" offset="(\d+)"/>)re");
  for (std::sregex_iterator it(out.xml.begin(), out.xml.end(), element), end; it != end; ++it) {
    ReadArray a;
    a.tag.type = (*it)[1];
    a.tag.name = (*it)[2];
    a.tag.components = (*it)[3].matched ? std::stoi((*it)[3]) : 1;
    a.tag.offset = std::stoull((*it)[4]);
    std::size_t at = base + a.tag.offset;
    if (!zlib) {
      // [UInt64 byte count][bytes]
      const std::size_t size = le_word(text, at, 8);
      a.header = {size};
      a.bytes = text.substr(at + 8, size);
      EXPECT_EQ(a.bytes.size(), size) << a.tag.name << ": truncated";
      a.encoded_bytes = 8 + size;
    } else {
      // [number of blocks, block size, last block size or 0, compressed sizes...][zlib blocks]
      const std::size_t blocks = le_word(text, at, 8);
      const std::size_t block_size = le_word(text, at + 8, 8);
      const std::size_t last = le_word(text, at + 16, 8);
      a.header = {blocks, block_size, last};
      std::size_t data = at + 24 + 8 * blocks;
      for (std::size_t b = 0; b < blocks; ++b) {
        const std::size_t compressed = le_word(text, at + 24 + 8 * b, 8);
        a.header.push_back(compressed);
        const std::size_t want = b + 1 == blocks && last != 0 ? last : block_size;
        std::string plain(want, '\0');
        uLongf plain_size = static_cast<uLongf>(want);
        EXPECT_EQ(uncompress(reinterpret_cast<Bytef*>(plain.data()), &plain_size,
                             reinterpret_cast<const Bytef*>(text.data() + data),
                             static_cast<uLong>(compressed)),
                  Z_OK)
            << a.tag.name << " block " << b;
        EXPECT_EQ(plain_size, want) << a.tag.name << " block " << b;
        a.bytes += plain.substr(0, plain_size);
        data += compressed;
      }
      a.encoded_bytes = data - at;
    }
    out.block_end = std::max(out.block_end, a.tag.offset + a.encoded_bytes);
    out.order.push_back(a.tag.name);
    out.arrays[a.tag.name] = a;
  }
  out.after_block = text.substr(std::min(text.size(), base + out.block_end));
  return out;
}

// The values of an array, decoded from its little-endian bytes.
std::vector<double> doubles(const ReadArray& a) {
  EXPECT_EQ(a.tag.type, "Float64") << a.tag.name;
  EXPECT_EQ(a.bytes.size() % 8, 0u) << a.tag.name;
  std::vector<double> v;
  for (std::size_t at = 0; at + 8 <= a.bytes.size(); at += 8)
    v.push_back(std::bit_cast<double>(le_word(a.bytes, at, 8)));
  return v;
}
std::vector<std::int64_t> integers(const ReadArray& a) {
  const std::size_t size = type_size(a.tag.type);
  EXPECT_EQ(a.bytes.size() % size, 0u) << a.tag.name;
  const bool is_signed = a.tag.type[0] == 'I';
  std::vector<std::int64_t> v;
  for (std::size_t at = 0; at + size <= a.bytes.size(); at += size) {
    std::uint64_t w = le_word(a.bytes, at, size);
    if (is_signed && size < 8 && (w >> (8 * size - 1)) != 0)
      w |= ~std::uint64_t{0} << (8 * size); // sign-extend
    v.push_back(static_cast<std::int64_t>(w));
  }
  return v;
}

// Bit for bit: NaN and -0.0 included.
std::vector<std::uint64_t> bits(const std::vector<double>& v) {
  std::vector<std::uint64_t> out;
  for (const double d : v)
    out.push_back(std::bit_cast<std::uint64_t>(d));
  return out;
}
std::vector<double> flat(std::span<const Vec3> v) {
  std::vector<double> out;
  for (const Vec3& x : v)
    out.insert(out.end(), {x.x, x.y, x.z});
  return out;
}

// n particles whose fields hold awkward doubles: thirds, -0.0, subnormals, the largest double,
// an infinity and a NaN in the velocities, every byte of the mantissa in use.
ParticleStore awkward_particles(std::size_t n) {
  ParticleStore p;
  for (std::size_t i = 0; i < n; ++i) {
    const double k = static_cast<double>(i);
    p.add({(k + 1.0) / 3.0 * 1e-4, -k * 1e-7 / 7.0, std::ldexp(1.0 + k / 1024.0, -20)},
          1e-5 * (1.0 + k / 997.0), 2500.0);
  }
  const double specials[] = {-0.0,
                             std::numeric_limits<double>::denorm_min(),
                             std::numeric_limits<double>::max(),
                             -std::numeric_limits<double>::infinity(),
                             std::numeric_limits<double>::quiet_NaN(),
                             1.0,
                             std::nextafter(1.0, 2.0)};
  for (std::size_t i = 0; i < n; ++i) {
    const double s = specials[i % std::size(specials)];
    p.velocity()[i] = {s, -1.0 / static_cast<double>(i + 3), 0.1 * static_cast<double>(i)};
    p.angular_velocity()[i] = {static_cast<double>(i) * 1e3, -2.5, s};
    p.wet()[i] = i % 3 == 0 ? 1 : 0;
    p.liquid_volume()[i] = i % 3 == 0 ? 1e-15 / static_cast<double>(i + 1) : 0.0;
  }
  return p;
}

class VtkBinary : public ::testing::TestWithParam<VtkFormat> {
protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string(info->test_suite_name()) + "." + info->name();
    for (char& c : name)
      c = c == '/' ? '_' : c;
    dir_ = fs::path(GRANUDRUM_BINARY_DIR) / "test_vtk_binary" / name;
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure())
      fs::remove_all(dir_);
  }
  bool zlib() const { return GetParam() == VtkFormat::binary_zlib; }

  fs::path dir_;
};

// Every point field and the cells of a particle file, bit for bit.
void expect_particles(const AppendedVtu& vtu, const ParticleStore& p,
                      const std::vector<std::int32_t>& granule) {
  const std::size_t n = p.size();
  const std::vector<std::string> want_order{
      "radius",        "velocity", "speed",    "angular_velocity", "wet",     "id",
      "liquid_volume", "granule",  "position", "connectivity",     "offsets", "types"};
  EXPECT_EQ(vtu.order, want_order);
  if (vtu.order != want_order)
    return;
  std::vector<double> speed;
  for (const Vec3& v : p.velocity())
    speed.push_back(norm(v));
  const auto& a = vtu.arrays;
  EXPECT_EQ(bits(doubles(a.at("radius"))), bits({p.radius().begin(), p.radius().end()}));
  EXPECT_EQ(bits(doubles(a.at("velocity"))), bits(flat(p.velocity())));
  EXPECT_EQ(bits(doubles(a.at("speed"))), bits(speed));
  EXPECT_EQ(bits(doubles(a.at("angular_velocity"))), bits(flat(p.angular_velocity())));
  EXPECT_EQ(bits(doubles(a.at("liquid_volume"))),
            bits({p.liquid_volume().begin(), p.liquid_volume().end()}));
  EXPECT_EQ(bits(doubles(a.at("position"))), bits(flat(p.position())));
  EXPECT_EQ(integers(a.at("wet")), std::vector<std::int64_t>(p.wet().begin(), p.wet().end()));
  EXPECT_EQ(integers(a.at("id")), std::vector<std::int64_t>(p.id().begin(), p.id().end()));
  EXPECT_EQ(integers(a.at("granule")), std::vector<std::int64_t>(granule.begin(), granule.end()));
  std::vector<std::int64_t> connectivity(n), offsets(n);
  for (std::size_t i = 0; i < n; ++i) {
    connectivity[i] = static_cast<std::int64_t>(i);
    offsets[i] = static_cast<std::int64_t>(i + 1);
  }
  EXPECT_EQ(integers(a.at("connectivity")), connectivity);
  EXPECT_EQ(integers(a.at("offsets")), offsets);
  EXPECT_EQ(integers(a.at("types")), std::vector<std::int64_t>(n, 1)); // VTK_VERTEX
  // Types and components as the XML declares them.
  const std::map<std::string, std::pair<std::string, int>> declared{
      {"radius", {"Float64", 1}},
      {"velocity", {"Float64", 3}},
      {"speed", {"Float64", 1}},
      {"angular_velocity", {"Float64", 3}},
      {"wet", {"UInt8", 1}},
      {"id", {"UInt32", 1}},
      {"liquid_volume", {"Float64", 1}},
      {"granule", {"Int32", 1}},
      {"position", {"Float64", 3}},
      {"connectivity", {"Int64", 1}},
      {"offsets", {"Int64", 1}},
      {"types", {"UInt8", 1}}};
  for (const auto& [name, tc] : declared) {
    EXPECT_EQ(a.at(name).tag.type, tc.first) << name;
    EXPECT_EQ(a.at(name).tag.components, tc.second) << name;
    EXPECT_EQ(a.at(name).bytes.size(),
              n * type_size(tc.first) * static_cast<std::size_t>(tc.second))
        << name;
  }
}

// The arrays fill the block one after the other, in document order, and the XML closes after.
void expect_contiguous(const AppendedVtu& vtu) {
  std::size_t next = 0;
  for (const std::string& name : vtu.order) {
    const ReadArray& a = vtu.arrays.at(name);
    EXPECT_EQ(a.tag.offset, next) << name;
    next = a.tag.offset + a.encoded_bytes;
  }
  EXPECT_EQ(vtu.block_end, next);
  EXPECT_EQ(vtu.after_block, "\n  </AppendedData>\n</VTKFile>\n");
}

TEST_P(VtkBinary, ParticleFieldsReadBackBitForBit) {
  const ParticleStore p = awkward_particles(11);
  std::vector<std::int32_t> granule(p.size(), -1);
  granule[3] = 0;
  granule[4] = std::numeric_limits<std::int32_t>::max();
  granule[5] = std::numeric_limits<std::int32_t>::min();
  const fs::path file = dir_ / "frame.vtu";
  write_particles_vtu(file, p, GetParam(), granule, "granule");
  const AppendedVtu vtu = read_appended(file, zlib());
  expect_particles(vtu, p, granule);
  expect_contiguous(vtu);
  EXPECT_NE(vtu.xml.find("byte_order=\"LittleEndian\" header_type=\"UInt64\""), std::string::npos);
  EXPECT_EQ(vtu.xml.find("compressor=\"vtkZLibDataCompressor\"") != std::string::npos, zlib());
  EXPECT_NE(vtu.xml.find("<Piece NumberOfPoints=\"11\" NumberOfCells=\"11\">"), std::string::npos);
  EXPECT_EQ(vtu.xml.find("format=\"ascii\""), std::string::npos);
}

TEST_P(VtkBinary, ArraysOfSeveralZlibBlocksAndOfWholeBlocks) {
  // 4096 particles: radius is exactly one 32 KiB block and velocity three (the last block is
  // whole: its size word is 0); 5000: position spans four blocks, the last one partial.
  for (const std::size_t n : {std::size_t{4096}, std::size_t{5000}}) {
    const ParticleStore p = awkward_particles(n);
    const std::vector<std::int32_t> granule(n, 7);
    const fs::path file = dir_ / "large.vtu";
    write_particles_vtu(file, p, GetParam(), granule, "granule");
    const AppendedVtu vtu = read_appended(file, zlib());
    expect_particles(vtu, p, granule);
    expect_contiguous(vtu);
    if (!zlib())
      continue;
    const auto header = [&](const std::string& name) {
      const auto& h = vtu.arrays.at(name).header;
      return std::vector<std::uint64_t>(h.begin(), h.begin() + 3);
    };
    if (n == 4096) {
      EXPECT_EQ(header("radius"), (std::vector<std::uint64_t>{1, 32768, 0}));
      EXPECT_EQ(header("velocity"), (std::vector<std::uint64_t>{3, 32768, 0}));
      EXPECT_EQ(header("wet"), (std::vector<std::uint64_t>{1, 32768, 4096}));
    } else {
      EXPECT_EQ(header("position"), (std::vector<std::uint64_t>{4, 32768, 120000 - 3 * 32768}));
    }
  }
}

TEST_P(VtkBinary, BytesAreLittleEndianWhateverTheHost) {
  // One particle at x = 1.0, id 0: the raw bytes of the file itself, read without any decoding.
  ParticleStore p;
  p.add({1.0, 0.0, 0.0}, 0.5, 1000.0);
  const fs::path file = dir_ / "one.vtu";
  write_particles_vtu(file, p, GetParam());
  const AppendedVtu vtu = read_appended(file, zlib());
  const ReadArray& position = vtu.arrays.at("position");
  // 1.0 = 0x3FF0000000000000, lowest byte first.
  EXPECT_EQ(position.bytes.substr(0, 8), std::string("\0\0\0\0\0\0\xF0\x3F", 8));
  const std::string text = read_text(file);
  const std::size_t base = vtu.xml.size() + 1;
  const std::size_t at = base + position.tag.offset;
  if (!zlib()) {
    // The UInt64 size, 24, then the bytes of x = 1.0.
    EXPECT_EQ(text.substr(at, 16), std::string("\x18\0\0\0\0\0\0\0\0\0\0\0\0\0\xF0\x3F", 16));
  } else {
    // One block of 24 bytes: [1, 32768, 24, compressed size].
    EXPECT_EQ(text.substr(at, 24),
              std::string("\x01\0\0\0\0\0\0\0\0\x80\0\0\0\0\0\0\x18\0\0\0\0\0\0\0", 24));
  }
  EXPECT_EQ(vtu.arrays.at("radius").bytes, std::string("\0\0\0\0\0\0\xE0\x3F", 8)); // 0.5
}

TEST_P(VtkBinary, EmptyStoreHasEmptyArrays) {
  const fs::path file = dir_ / "empty.vtu";
  write_particles_vtu(file, ParticleStore{}, GetParam());
  const AppendedVtu vtu = read_appended(file, zlib());
  EXPECT_EQ(vtu.order.size(), 11u); // no granule field
  for (const auto& [name, a] : vtu.arrays) {
    EXPECT_TRUE(a.bytes.empty()) << name;
    const std::vector<std::uint64_t> want =
        zlib() ? std::vector<std::uint64_t>{0, 32768, 0} : std::vector<std::uint64_t>{0};
    EXPECT_EQ(a.header, want) << name;
  }
  expect_contiguous(vtu);
  EXPECT_NE(vtu.xml.find("NumberOfPoints=\"0\" NumberOfCells=\"0\""), std::string::npos);
}

TEST_P(VtkBinary, MeshReadsBackInTheWorldFrame) {
  FacetMesh mesh;
  const std::vector<Vec3> square{{1, 0, 0}, {2, 0, 0}, {2, 1, 0}, {1, 1, 0}};
  const std::vector<Vec3> triangle{{0, 0, 1}, {1, 0, 1}, {0, 1, 1}};
  mesh.add_polygon(square);
  mesh.add_polygon(triangle);
  RigidRotation motion({0, 0, 0}, {0, 0, 1}, 1.0);
  motion.set_angle(0.25 * pi);
  const fs::path file = dir_ / "drum.vtu";
  write_mesh_vtu(file, mesh, motion, GetParam());
  const AppendedVtu vtu = read_appended(file, zlib());
  EXPECT_EQ(vtu.order, (std::vector<std::string>{"normal", "facet", "position", "connectivity",
                                                 "offsets", "types"}));
  expect_contiguous(vtu);
  std::vector<double> want_points, want_normals;
  for (std::size_t f = 0; f < mesh.size(); ++f) {
    for (const Vec3& v : mesh.vertices(f)) {
      const Vec3 w = motion.to_world(v);
      want_points.insert(want_points.end(), {w.x, w.y, w.z});
    }
    const Vec3 nw = motion.direction_to_world(mesh.normal(f));
    want_normals.insert(want_normals.end(), {nw.x, nw.y, nw.z});
  }
  const auto& a = vtu.arrays;
  EXPECT_EQ(bits(doubles(a.at("position"))), bits(want_points));
  EXPECT_EQ(bits(doubles(a.at("normal"))), bits(want_normals));
  EXPECT_EQ(integers(a.at("facet")), (std::vector<std::int64_t>{0, 1}));
  EXPECT_EQ(integers(a.at("connectivity")), (std::vector<std::int64_t>{0, 1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(integers(a.at("offsets")), (std::vector<std::int64_t>{4, 7}));
  EXPECT_EQ(integers(a.at("types")), (std::vector<std::int64_t>{7, 7})); // VTK_POLYGON
  EXPECT_NE(vtu.xml.find("NumberOfPoints=\"7\" NumberOfCells=\"2\""), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(Formats, VtkBinary,
                         ::testing::Values(VtkFormat::binary, VtkFormat::binary_zlib),
                         [](const ::testing::TestParamInfo<VtkFormat>& param) {
                           return param.param == VtkFormat::binary ? "raw" : "zlib";
                         });

TEST(VtkBinaryFormats, RawAndZlibHoldTheSameBytesAndZlibIsSmallerForIntegers) {
  const fs::path dir = fs::path(GRANUDRUM_BINARY_DIR) / "test_vtk_binary" / "same";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const ParticleStore p = awkward_particles(3000);
  write_particles_vtu(dir / "raw.vtu", p, VtkFormat::binary);
  write_particles_vtu(dir / "zlib.vtu", p, VtkFormat::binary_zlib);
  const AppendedVtu raw = read_appended(dir / "raw.vtu", false);
  const AppendedVtu zlib = read_appended(dir / "zlib.vtu", true);
  ASSERT_EQ(raw.order, zlib.order);
  for (const std::string& name : raw.order)
    EXPECT_EQ(raw.arrays.at(name).bytes, zlib.arrays.at(name).bytes) << name;
  // connectivity, offsets and types are runs and ramps of mostly zero bytes: zlib shrinks them
  // several times; the ramp of UInt32 ids less so.
  for (const char* name : {"connectivity", "offsets", "types"})
    EXPECT_LT(5 * zlib.arrays.at(name).encoded_bytes, raw.arrays.at(name).encoded_bytes) << name;
  EXPECT_LT(2 * zlib.arrays.at("id").encoded_bytes, raw.arrays.at("id").encoded_bytes);
  EXPECT_LT(fs::file_size(dir / "zlib.vtu"), fs::file_size(dir / "raw.vtu"));
  if (!::testing::Test::HasFailure())
    fs::remove_all(dir);
}

} // namespace
} // namespace granudrum
