// Unit tests of the STL reader and writer: ASCII and binary round trips, format detection, and
// an Error with the file, the place and the problem for every kind of malformed file.
#include "granudrum/core/error.hpp"
#include "granudrum/walls/drum_mesh.hpp"
#include "granudrum/walls/stl_reader.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace granudrum {
namespace {

/// Builds binary STL bytes by hand, little-endian, as the format prescribes.
class BinaryStl {
public:
  explicit BinaryStl(std::string header = "binary test file") {
    header.resize(80, ' ');
    bytes_ = header;
    put_u32(0);
  }
  BinaryStl& triangle(const Vec3& a, const Vec3& b, const Vec3& c) {
    for (const Vec3& v : {Vec3{0, 0, 0}, a, b, c}) {
      put_f32(static_cast<float>(v.x));
      put_f32(static_cast<float>(v.y));
      put_f32(static_cast<float>(v.z));
    }
    bytes_ += std::string(2, '\0'); // attribute byte count
    ++count_;
    return *this;
  }
  /// The bytes, with the triangle count in the header set to `declared` (default: the truth).
  std::string bytes(std::uint64_t declared = std::numeric_limits<std::uint64_t>::max()) const {
    std::string out = bytes_;
    const auto n = static_cast<std::uint32_t>(
        declared == std::numeric_limits<std::uint64_t>::max() ? count_ : declared);
    for (int k = 0; k < 4; ++k) {
      out[80 + k] = static_cast<char>((n >> (8 * k)) & 0xffu);
    }
    return out;
  }

private:
  void put_u32(std::uint32_t u) {
    for (int k = 0; k < 4; ++k) {
      bytes_ += static_cast<char>((u >> (8 * k)) & 0xffu);
    }
  }
  void put_f32(float f) { put_u32(std::bit_cast<std::uint32_t>(f)); }

  std::string bytes_;
  std::uint32_t count_ = 0;
};

const char* const two_triangles = R"(solid test
  facet normal 0 0 1
    outer loop
      vertex 0 0 0
      vertex 1 0 0
      vertex 0 1 0
    endloop
  endfacet
  facet normal 0 0 1
    outer loop
      vertex 1 0 0
      vertex 1 1 0
      vertex 0 1 0
    endloop
  endfacet
endsolid test
)";

/// The message of the Error that parsing `bytes` throws, or "no error".
std::string parse_error(const std::string& bytes, const char* name = "bad.stl") {
  try {
    parse_stl(bytes, name);
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

bool contains(const std::string& s, const std::string& what) {
  return s.find(what) != std::string::npos;
}

/// two_triangles with one piece of text replaced.
std::string edited(const std::string& from, const std::string& to) {
  std::string s = two_triangles;
  const std::size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return s.replace(at, from.size(), to);
}

TEST(StlReader, ParsesAscii) {
  const FacetMesh mesh = parse_stl(two_triangles, "two.stl");
  ASSERT_EQ(mesh.size(), 2u);
  EXPECT_EQ(mesh.vertices(1)[1], (Vec3{1, 1, 0}));
  EXPECT_EQ(mesh.normal(0), (Vec3{0, 0, 1}));
}

TEST(StlReader, AsciiVariantsOfTheFormat) {
  // Upper case keywords, '+' signs, exponents, CRLF, a BOM, a nameless solid, a quad loop and
  // two solids in one file.
  const std::string text = "\xEF\xBB\xBFSOLID\r\nFACET NORMAL 0 0 0\r\nOUTER LOOP\r\n"
                           "VERTEX +0 0 0\r\nVERTEX 1e0 0 0\r\nVERTEX 1 1.0E+0 0\r\n"
                           "VERTEX 0 1 -0\r\nENDLOOP\r\nENDFACET\r\nENDSOLID\r\n"
                           "solid second\nfacet normal 0 0 1 outer loop vertex 0 0 1 vertex 1 0 1 "
                           "vertex 0 1 1 endloop endfacet endsolid second";
  const FacetMesh mesh = parse_stl(text, "variants.stl");
  ASSERT_EQ(mesh.size(), 2u);
  EXPECT_EQ(mesh.vertices(0).size(), 4u);
  EXPECT_DOUBLE_EQ(mesh.area(0), 1.0);
  EXPECT_EQ(mesh.vertices(1)[0], (Vec3{0, 0, 1}));
}

TEST(StlReader, AsciiRoundTripIsExact) {
  const FacetMesh drum = make_drum_mesh(0.3, 0.17, 9);
  std::ostringstream out;
  write_stl_ascii(drum, out, "drum");
  const FacetMesh back = parse_stl(out.str(), "drum.stl");
  // Each side quad becomes 2 triangles, each 9-gon cap 7.
  ASSERT_EQ(back.size(), 9u * 2u + 2u * 7u);
  std::size_t t = 0;
  for (std::size_t f = 0; f < drum.size(); ++f) {
    const auto v = drum.vertices(f);
    for (std::size_t k = 1; k + 1 < v.size(); ++k, ++t) {
      const auto w = back.vertices(t);
      EXPECT_EQ(w[0], v[0]);
      EXPECT_EQ(w[1], v[k]);
      EXPECT_EQ(w[2], v[k + 1]);
    }
  }
}

TEST(StlReader, BinaryRoundTripAndScale) {
  BinaryStl stl("solid this header starts like ASCII");
  stl.triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0})
      .triangle({0.1, 0.2, 0.3}, {1.5, 0.25, 0}, {0, 1, 2});
  const FacetMesh mesh = parse_stl(stl.bytes(), "bin.stl", 1e-3);
  ASSERT_EQ(mesh.size(), 2u);
  EXPECT_EQ(mesh.vertices(0)[1], (Vec3{1e-3, 0, 0}));
  const auto v = mesh.vertices(1);
  EXPECT_EQ(v[0].x, static_cast<double>(0.1f) * 1e-3);
  EXPECT_EQ(v[1].y, static_cast<double>(0.25f) * 1e-3);
  EXPECT_EQ(v[2].z, 2e-3);
}

TEST(StlReader, ReadsFilesFromDisk) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      ("granudrum_test_stl_" + std::to_string(std::random_device{}()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path ascii = dir / "a.stl";
  const std::filesystem::path binary = dir / "b.stl";
  std::ofstream(ascii, std::ios::binary) << two_triangles;
  std::ofstream(binary, std::ios::binary)
      << BinaryStl().triangle({0, 0, 0}, {2, 0, 0}, {0, 2, 0}).bytes();
  EXPECT_EQ(read_stl(ascii).size(), 2u);
  EXPECT_EQ(read_stl(binary, 0.5).vertices(0)[1], (Vec3{1, 0, 0}));

  const std::string missing = (dir / "missing.stl").string();
  try {
    read_stl(missing);
    FAIL();
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), missing) && contains(e.what(), "does not exist")) << e.what();
  }
  try {
    read_stl(dir);
    FAIL();
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), "not a regular file")) << e.what();
  }
  std::filesystem::remove_all(dir);
}

TEST(StlReader, MalformedBinaryFiles) {
  BinaryStl one;
  one.triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  std::string e = parse_error(one.bytes(2), "short.stl");
  EXPECT_TRUE(contains(e, "short.stl") && contains(e, "declares 2 triangles") &&
              contains(e, "truncated"))
      << e;
  e = parse_error(one.bytes(0xffffffffu));
  EXPECT_TRUE(contains(e, "4294967295")) << e;
  e = parse_error(BinaryStl().bytes());
  EXPECT_TRUE(contains(e, "no triangles")) << e;

  BinaryStl nan;
  nan.triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  nan.triangle({0, 0, 0}, {1, std::numeric_limits<double>::infinity(), 0}, {0, 1, 0});
  e = parse_error(nan.bytes());
  EXPECT_TRUE(contains(e, "triangle 1") && contains(e, "vertex 1") && contains(e, "not finite"))
      << e;

  BinaryStl degenerate;
  degenerate.triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  degenerate.triangle({0, 0, 0}, {1, 1, 1}, {2, 2, 2});
  degenerate.triangle({0, 0, 0}, {0, 0, 0}, {0, 1, 0});
  e = parse_error(degenerate.bytes());
  EXPECT_TRUE(contains(e, "triangle 1") && contains(e, "zero area") && !contains(e, "facet")) << e;

  // Text-like header but binary bytes and the wrong size: reported as a broken binary file.
  std::string solid_binary = BinaryStl("solid x").triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0}).bytes();
  solid_binary.pop_back();
  e = parse_error(solid_binary);
  EXPECT_TRUE(contains(e, "declares 1 triangles") && contains(e, "starts with 'solid'")) << e;

  EXPECT_TRUE(contains(parse_error(""), "not an STL file"));
  EXPECT_TRUE(contains(parse_error("hello"), "not an STL file"));
  EXPECT_THROW(parse_stl(one.bytes(), "x.stl", 0.0), Error);
  EXPECT_THROW(parse_stl(one.bytes(), "x.stl", std::nan("")), Error);
}

TEST(StlReader, MalformedAsciiFiles) {
  std::string e = parse_error(edited("vertex 1 1 0", "vertex 1 abc 0"), "words.stl");
  EXPECT_TRUE(contains(e, "words.stl") && contains(e, "line 12") && contains(e, "facet 1") &&
              contains(e, "'abc'") && contains(e, "not a number"))
      << e;
  e = parse_error(edited("vertex 1 1 0", "vertex 1 1 nan"));
  EXPECT_TRUE(contains(e, "line 12") && contains(e, "not finite")) << e;
  e = parse_error(edited("vertex 1 1 0", "vertex 1 1 1e999"));
  EXPECT_TRUE(contains(e, "line 12") && contains(e, "'1e999'")) << e;
  e = parse_error(edited("vertex 1 1 0", "vertex 1 1"));
  EXPECT_TRUE(contains(e, "line 13") && contains(e, "'vertex'")) << e;
  e = parse_error(edited("    endloop\n  endfacet\n  facet", "  endfacet\n  facet"));
  EXPECT_TRUE(contains(e, "line 7") && contains(e, "expected 'vertex' or 'endloop'") &&
              contains(e, "'endfacet'"))
      << e;
  e = parse_error(edited("endloop\n  endfacet\n  facet", "endloop\n  facet"));
  EXPECT_TRUE(contains(e, "line 8") && contains(e, "expected 'endfacet'")) << e;
  e = parse_error(edited("outer loop\n      vertex 1 0 0", "outer\n      vertex 1 0 0"));
  EXPECT_TRUE(contains(e, "facet 1") && contains(e, "expected 'loop'")) << e;
  e = parse_error(edited("vertex 1 1 0", "vertex 0.5 0.5 0"));
  EXPECT_TRUE(contains(e, "line 9") && contains(e, "facet 1") && contains(e, "zero area")) << e;
  e = parse_error(edited("endsolid test\n", ""));
  EXPECT_TRUE(contains(e, "'endsolid' is missing")) << e;
  e = parse_error(edited("endsolid test\n", "endsolid test\ngarbage"));
  EXPECT_TRUE(contains(e, "line 17") && contains(e, "'garbage'")) << e;
  e = parse_error("solid empty\nendsolid empty\n");
  EXPECT_TRUE(contains(e, "no facets")) << e;
  e = parse_error(edited("facet normal 0 0 1\n    outer loop\n      vertex 1",
                         "facet normal 0 zero 1\n    outer loop\n      vertex 1"));
  EXPECT_TRUE(contains(e, "line 9") && contains(e, "'zero'")) << e;
}

TEST(StlReader, EveryTruncationIsAnErrorNotACrash) {
  const std::string ascii = two_triangles;
  // Cutting inside the final "endsolid test" name leaves a complete file.
  const std::size_t complete = ascii.find("endsolid") + std::string("endsolid").size();
  for (std::size_t n = 0; n < ascii.size(); ++n) {
    if (n >= complete) {
      EXPECT_NO_THROW(parse_stl(ascii.substr(0, n), "cut.stl"));
    } else {
      EXPECT_THROW(parse_stl(ascii.substr(0, n), "cut.stl"), Error) << n;
    }
  }
  const std::string binary = BinaryStl()
                                 .triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0})
                                 .triangle({0, 0, 0}, {0, 1, 0}, {0, 0, 1})
                                 .bytes();
  for (std::size_t n = 0; n < binary.size(); ++n) {
    EXPECT_THROW(parse_stl(binary.substr(0, n), "cut.stl"), Error) << n;
  }
}

TEST(StlReader, RandomCorruptionNeverCrashes) {
  std::mt19937_64 rng(2024);
  const std::string ascii = two_triangles;
  const std::string binary =
      BinaryStl("solid header").triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0}).bytes();
  std::uniform_int_distribution<int> byte(0, 255);
  for (int trial = 0; trial < 3000; ++trial) {
    std::string s = trial % 2 == 0 ? ascii : binary;
    const int edits = 1 + trial % 5;
    for (int k = 0; k < edits; ++k) {
      s[std::uniform_int_distribution<std::size_t>(0, s.size() - 1)(rng)] =
          static_cast<char>(byte(rng));
    }
    try {
      const FacetMesh mesh = parse_stl(s, "fuzz.stl");
      EXPECT_GT(mesh.size(), 0u);
    } catch (const Error& e) {
      EXPECT_TRUE(contains(e.what(), "fuzz.stl")) << e.what();
    }
  }
}

} // namespace
} // namespace granudrum
