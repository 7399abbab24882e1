// STL reader and writer: format detection, the binary and ASCII parsers, the ASCII writer.
#include "granudrum/walls/stl_reader.hpp"

#include "granudrum/core/error.hpp"

#include <fmt/format.h>

#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <optional>
#include <ostream>
#include <string>
#include <system_error>
#include <vector>

namespace granudrum {

namespace {

constexpr std::size_t binary_count_offset = 80;
constexpr std::size_t binary_prefix_bytes = 84;
constexpr std::size_t binary_triangle_bytes = 50;

bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

/// A token from a hostile file, cut short and with unprintable bytes escaped, fit for a message.
std::string printable(std::string_view token) {
  constexpr std::size_t max_shown = 40;
  std::string out;
  for (std::size_t k = 0; k < token.size() && k < max_shown; ++k) {
    const auto u = static_cast<unsigned char>(token[k]);
    if (u < 0x20 || u >= 0x7f) {
      out += fmt::format("\\x{:02x}", u);
    } else {
      out += token[k];
    }
  }
  if (token.size() > max_shown) {
    out += "...";
  }
  return out;
}

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) {
    return false;
  }
  for (std::size_t k = 0; k < a.size(); ++k) {
    const char ca = a[k] >= 'A' && a[k] <= 'Z' ? static_cast<char>(a[k] - 'A' + 'a') : a[k];
    if (ca != b[k]) {
      return false;
    }
  }
  return true;
}

/// Offset of the first control byte other than whitespace, or bytes.size(): such bytes never
/// occur in ASCII STL but almost always occur in the float data of a binary one.
std::size_t first_binary_byte(std::string_view bytes) {
  for (std::size_t k = 0; k < bytes.size(); ++k) {
    const auto u = static_cast<unsigned char>(bytes[k]);
    if ((u < 0x20 && !is_space(bytes[k])) || u == 0x7f) {
      return k;
    }
  }
  return bytes.size();
}

std::string_view strip_bom(std::string_view bytes) {
  return bytes.starts_with("\xEF\xBB\xBF") ? bytes.substr(3) : bytes;
}

bool starts_with_solid(std::string_view bytes) {
  std::size_t k = 0;
  while (k < bytes.size() && is_space(bytes[k])) {
    ++k;
  }
  const std::string_view word = bytes.substr(k, 5);
  return iequals(word, "solid") && (k + 5 == bytes.size() || is_space(bytes[k + 5]));
}

std::uint32_t read_u32_le(const char* p) {
  const auto b = [p](int k) {
    return static_cast<std::uint32_t>(static_cast<unsigned char>(p[k]));
  };
  return b(0) | (b(1) << 8) | (b(2) << 16) | (b(3) << 24);
}

/// Why add_polygon refused a polygon, without the mesh's own "facet N:" prefix.
std::string polygon_message(std::span<const Vec3> polygon, const Error& error) {
  std::string why = FacetMesh::polygon_problem(polygon);
  return why.empty() ? std::string(error.what()) : why;
}

FacetMesh parse_binary(std::string_view bytes, std::string_view name, double scale) {
  const std::uint64_t count = read_u32_le(bytes.data() + binary_count_offset);
  const std::uint64_t expected = binary_prefix_bytes + binary_triangle_bytes * count;
  if (expected != bytes.size()) {
    throw Error(fmt::format("{}: binary STL header declares {} triangles, which take {} bytes, "
                            "but the file has {} bytes: it is truncated or not an STL file",
                            name, count, expected, bytes.size()));
  }
  if (count == 0) {
    throw Error(fmt::format("{}: the binary STL file holds no triangles", name));
  }
  FacetMesh mesh;
  // Safe to reserve: the size check above bounds count by the file's real size.
  mesh.reserve(count, 3 * count);
  std::array<Vec3, 3> triangle;
  for (std::size_t t = 0; t < count; ++t) {
    const std::size_t offset = binary_prefix_bytes + binary_triangle_bytes * t;
    // The stored normal (first 12 bytes) is ignored: the facet normal follows the winding.
    const char* p = bytes.data() + offset + 12;
    for (std::size_t j = 0; j < 3; ++j) {
      double xyz[3];
      for (std::size_t c = 0; c < 3; ++c) {
        xyz[c] = static_cast<double>(std::bit_cast<float>(read_u32_le(p + 12 * j + 4 * c)));
      }
      triangle[j] = Vec3{xyz[0], xyz[1], xyz[2]} * scale;
      if (!is_finite(triangle[j])) {
        throw Error(fmt::format("{}: triangle {} (byte offset {}): vertex {} = ({}, {}, {}) is "
                                "not finite",
                                name, t, offset, j, xyz[0], xyz[1], xyz[2]));
      }
    }
    try {
      mesh.add_polygon(triangle);
    } catch (const Error& e) {
      throw Error(fmt::format("{}: triangle {} (byte offset {}): {}", name, t, offset,
                              polygon_message(triangle, e)));
    }
  }
  return mesh;
}

/// Splits ASCII STL into whitespace-separated tokens and keeps the line number of each.
class Lexer {
public:
  explicit Lexer(std::string_view text) : text_(text) {}

  /// The next token, or an empty view at the end of the text.
  std::string_view next() {
    while (pos_ < text_.size() && is_space(text_[pos_])) {
      line_ += text_[pos_] == '\n' ? 1 : 0;
      ++pos_;
    }
    token_line_ = line_;
    const std::size_t start = pos_;
    while (pos_ < text_.size() && !is_space(text_[pos_])) {
      ++pos_;
    }
    return text_.substr(start, pos_ - start);
  }
  /// Skips the rest of the current line (the free-form name after "solid" and "endsolid").
  void skip_line() {
    while (pos_ < text_.size() && text_[pos_] != '\n') {
      ++pos_;
    }
  }
  std::size_t line() const { return token_line_; }

private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::size_t line_ = 1;
  std::size_t token_line_ = 1;
};

std::optional<double> parse_number(std::string_view token) {
  // from_chars takes no leading '+', which some exporters write.
  if (token.size() > 1 && token[0] == '+' && token[1] != '-' && token[1] != '+') {
    token.remove_prefix(1);
  }
  double value = 0.0;
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, value);
  if (ec != std::errc{} || ptr != end) {
    return std::nullopt;
  }
  return value;
}

class AsciiParser {
public:
  AsciiParser(std::string_view text, std::string_view name, double scale)
      : lexer_(text), name_(name), scale_(scale) {}

  FacetMesh parse() {
    lexer_.next(); // "solid", checked by the caller
    lexer_.skip_line();
    std::vector<Vec3> polygon;
    for (;;) {
      const std::string_view token = lexer_.next();
      if (token.empty()) {
        throw fail("unexpected end of file: 'endsolid' is missing (is the file truncated?)");
      }
      if (iequals(token, "endsolid")) {
        lexer_.skip_line();
        const std::string_view after = lexer_.next();
        if (after.empty()) {
          break;
        }
        if (!iequals(after, "solid")) {
          throw fail(fmt::format("expected 'solid' or the end of the file after 'endsolid', "
                                 "found '{}'",
                                 printable(after)));
        }
        lexer_.skip_line(); // files that concatenate several solids
        continue;
      }
      if (!iequals(token, "facet")) {
        throw fail(fmt::format("expected 'facet' or 'endsolid', found '{}'", printable(token)));
      }
      const std::size_t facet_line = lexer_.line();
      expect("normal");
      for (std::size_t c = 0; c < 3; ++c) {
        number("normal", c); // read to check the syntax; the winding gives the normal
      }
      expect("outer");
      expect("loop");
      polygon.clear();
      for (;;) {
        const std::string_view word = lexer_.next();
        if (iequals(word, "endloop")) {
          break;
        }
        if (!iequals(word, "vertex")) {
          throw fail(word.empty() ? fmt::format("facet {}: unexpected end of file: expected "
                                                "'vertex' or 'endloop'",
                                                facet_)
                                  : fmt::format("facet {}: expected 'vertex' or 'endloop', "
                                                "found '{}'",
                                                facet_, printable(word)));
        }
        const std::string what = fmt::format("vertex {}", polygon.size());
        const double x = number(what, 0);
        const double y = number(what, 1);
        const double z = number(what, 2);
        const Vec3 v = Vec3{x, y, z} * scale_;
        if (!is_finite(v)) {
          throw fail(
              fmt::format("facet {}: {} = ({}, {}, {}) is not finite", facet_, what, x, y, z));
        }
        polygon.push_back(v);
      }
      expect("endfacet");
      try {
        mesh_.add_polygon(polygon);
      } catch (const Error& e) {
        throw Error(fmt::format("{}: line {}: facet {}: {}", name_, facet_line, facet_,
                                polygon_message(polygon, e)));
      }
      ++facet_;
    }
    if (mesh_.empty()) {
      throw Error(fmt::format("{}: the ASCII STL file holds no facets", name_));
    }
    return std::move(mesh_);
  }

private:
  Error fail(std::string_view what) const {
    return Error(fmt::format("{}: line {}: {}", name_, lexer_.line(), what));
  }

  void expect(std::string_view word) {
    const std::string_view token = lexer_.next();
    if (token.empty()) {
      throw fail(fmt::format("facet {}: unexpected end of file: expected '{}'", facet_, word));
    }
    if (!iequals(token, word)) {
      throw fail(
          fmt::format("facet {}: expected '{}', found '{}'", facet_, word, printable(token)));
    }
  }

  double number(std::string_view what, std::size_t component) {
    static constexpr std::array<char, 3> axis{'x', 'y', 'z'};
    const std::string_view token = lexer_.next();
    if (token.empty()) {
      throw fail(fmt::format("facet {}: unexpected end of file: expected the {} coordinate of {}",
                             facet_, axis[component], what));
    }
    const std::optional<double> value = parse_number(token);
    if (!value) {
      throw fail(fmt::format("facet {}: the {} coordinate of {} is '{}', which is not a number",
                             facet_, axis[component], what, printable(token)));
    }
    return *value;
  }

  Lexer lexer_;
  std::string_view name_;
  double scale_;
  FacetMesh mesh_;
  std::size_t facet_ = 0;
};

} // namespace

FacetMesh parse_stl(std::string_view bytes, std::string_view name_for_errors, double scale_to_m) {
  if (!(scale_to_m > 0.0 && std::isfinite(scale_to_m))) {
    throw Error(fmt::format("{}: scale_to_m = {} must be positive and finite", name_for_errors,
                            scale_to_m));
  }
  // The size rule decides first: a binary file's 80-byte header may well begin with "solid".
  if (bytes.size() >= binary_prefix_bytes &&
      binary_prefix_bytes + binary_triangle_bytes *
                                std::uint64_t{read_u32_le(bytes.data() + binary_count_offset)} ==
          bytes.size()) {
    return parse_binary(bytes, name_for_errors, scale_to_m);
  }
  const std::string_view text = strip_bom(bytes);
  const bool solid = starts_with_solid(text);
  const std::size_t binary_byte = first_binary_byte(text);
  if (solid && binary_byte == text.size()) {
    return AsciiParser(text, name_for_errors, scale_to_m).parse();
  }
  if (solid && bytes.size() >= binary_prefix_bytes) {
    try {
      return parse_binary(bytes, name_for_errors, scale_to_m);
    } catch (const Error& e) {
      throw Error(fmt::format("{}; it starts with 'solid' like ASCII STL but holds a binary byte "
                              "at offset {}",
                              e.what(), bytes.size() - text.size() + binary_byte));
    }
  }
  if (bytes.size() < binary_prefix_bytes) {
    throw Error(fmt::format("{}: not an STL file: {} bytes are too few for a binary STL (at "
                            "least {}) and it is not ASCII STL text ({})",
                            name_for_errors, bytes.size(), binary_prefix_bytes,
                            solid ? fmt::format("it holds a binary byte at offset {}",
                                                bytes.size() - text.size() + binary_byte)
                                  : std::string("it does not start with 'solid'")));
  }
  // Neither text nor a consistent binary file: report it as binary, the likelier intent.
  return parse_binary(bytes, name_for_errors, scale_to_m);
}

FacetMesh read_stl(const std::filesystem::path& path, double scale_to_m) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) {
    throw Error(fmt::format("cannot read STL file '{}': it does not exist", path.string()));
  }
  if (!std::filesystem::is_regular_file(status)) {
    throw Error(fmt::format("cannot read STL file '{}': it is not a regular file", path.string()));
  }
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  std::ifstream in(path, std::ios::binary);
  if (ec || !in) {
    throw Error(fmt::format("cannot open STL file '{}'", path.string()));
  }
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uintmax_t>(in.gcount()) != size) {
    throw Error(fmt::format("cannot read STL file '{}': read {} of its {} bytes", path.string(),
                            in.gcount(), size));
  }
  return parse_stl(bytes, path.string(), scale_to_m);
}

void write_stl_ascii(const FacetMesh& mesh, std::ostream& out, std::string_view solid_name) {
  // The name is free text up to the end of the line; whitespace inside it would not survive.
  std::string name;
  for (const char c : solid_name) {
    name += is_space(c) ? '_' : c;
  }
  constexpr std::size_t flush_bytes = std::size_t{1} << 20;
  fmt::memory_buffer buffer;
  const auto flush = [&] {
    out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    buffer.clear();
  };
  // "{}" prints the shortest text that reads back to the same double.
  fmt::format_to(std::back_inserter(buffer), "solid {}\n", name);
  for (std::size_t f = 0; f < mesh.size(); ++f) {
    const std::span<const Vec3> v = mesh.vertices(f);
    const Vec3& n = mesh.normal(f);
    for (std::size_t k = 1; k + 1 < v.size(); ++k) {
      fmt::format_to(std::back_inserter(buffer), "facet normal {} {} {}\n  outer loop\n", n.x, n.y,
                     n.z);
      for (const Vec3& p : {v[0], v[k], v[k + 1]}) {
        fmt::format_to(std::back_inserter(buffer), "    vertex {} {} {}\n", p.x, p.y, p.z);
      }
      fmt::format_to(std::back_inserter(buffer), "  endloop\nendfacet\n");
    }
    if (buffer.size() > flush_bytes) {
      flush();
    }
  }
  fmt::format_to(std::back_inserter(buffer), "endsolid {}\n", name);
  flush();
  if (!out) {
    throw Error("write_stl_ascii: writing the STL stream failed");
  }
}

} // namespace granudrum
