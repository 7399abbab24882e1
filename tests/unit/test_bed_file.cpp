// Unit tests of bed files: bit-exact round trip of every field (through the text and through a
// file), and refusal, with a message naming the problem, of a wrong magic line, an unsupported
// version, truncation anywhere, any single damaged byte (checksum), a non-number, NaN and
// infinity, duplicate ids and a wrong particle count; writing into a missing folder is an Error.
#include "granudrum/core/error.hpp"
#include "granudrum/core/rng.hpp"
#include "granudrum/io/bed_file.hpp"

#include "support/files.hpp"
#include <fmt/format.h>

#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <limits>
#include <string>
#include <string_view>
#include <unistd.h>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

// A folder of its own under the system temporary folder, removed at the end.
class TempDir {
public:
  TempDir() {
    path_ = fs::temp_directory_path() / fmt::format("granudrum-test-bed-file-{}", ::getpid());
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

private:
  fs::path path_;
};

// Doubles spread over many magnitudes with full 53-bit mantissas, both signs.
double awkward(Rng& rng) {
  const double mantissa = rng.uniform(1.0, 2.0);
  const double exponent = std::floor(rng.uniform(-300.0, 300.0));
  return (rng.uniform() < 0.5 ? -1.0 : 1.0) * std::ldexp(mantissa, static_cast<int>(exponent));
}

Bed sample_bed(std::size_t n) {
  Bed bed;
  bed.drum_diameter_m = 0.1 + 1.0 / 3.0 * 1e-3; // not a short decimal
  bed.drum_length_m = std::nextafter(0.05, 1.0);
  bed.drum_n_facets = 96;
  bed.density_kg_m3 = 3500.0;
  bed.fill_level = 0.5612345678901234;
  bed.packing_fraction = 0.6 + 1e-16;
  bed.seed = std::numeric_limits<std::uint64_t>::max();
  Rng rng(42);
  for (std::size_t k = 0; k < n; ++k) {
    // Ids out of order and with gaps, as after a spatial sort of a bed with removed particles.
    const auto id = static_cast<ParticleId>((k * 7919) % 100'003);
    const double radius = std::ldexp(rng.uniform(1.0, 2.0), -17 - static_cast<int>(k % 5));
    const double mass = std::abs(awkward(rng));
    bed.particles.add_with_id(id, {awkward(rng), rng.uniform(-1.0, 1.0), -0.0}, radius, mass);
    bed.particles.velocity()[k] = {awkward(rng), 0.0, std::numeric_limits<double>::denorm_min()};
    bed.particles.angular_velocity()[k] = {awkward(rng), std::numeric_limits<double>::max(),
                                           -1e-310};
  }
  return bed;
}

bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}
bool same_bits(const Vec3& a, const Vec3& b) {
  return same_bits(a.x, b.x) && same_bits(a.y, b.y) && same_bits(a.z, b.z);
}

void expect_same(const Bed& a, const Bed& b) {
  EXPECT_EQ(a.drum_diameter_m, b.drum_diameter_m);
  EXPECT_EQ(a.drum_length_m, b.drum_length_m);
  EXPECT_EQ(a.drum_n_facets, b.drum_n_facets);
  EXPECT_EQ(a.density_kg_m3, b.density_kg_m3);
  EXPECT_EQ(a.fill_level, b.fill_level);
  EXPECT_EQ(a.packing_fraction, b.packing_fraction);
  EXPECT_EQ(a.seed, b.seed);
  ASSERT_EQ(a.particles.size(), b.particles.size());
  for (std::size_t i = 0; i < a.particles.size(); ++i) {
    EXPECT_EQ(a.particles.id()[i], b.particles.id()[i]) << i;
    EXPECT_EQ(a.particles.radius()[i], b.particles.radius()[i]) << i;
    EXPECT_EQ(a.particles.mass()[i], b.particles.mass()[i]) << i;
    EXPECT_EQ(a.particles.position()[i], b.particles.position()[i]) << i;
    EXPECT_EQ(a.particles.velocity()[i], b.particles.velocity()[i]) << i;
    EXPECT_EQ(a.particles.angular_velocity()[i], b.particles.angular_velocity()[i]) << i;
    // Bit for bit, so that -0.0 and denormals survive too.
    EXPECT_TRUE(same_bits(a.particles.position()[i], b.particles.position()[i])) << i;
    EXPECT_TRUE(same_bits(a.particles.velocity()[i], b.particles.velocity()[i])) << i;
    EXPECT_TRUE(same_bits(a.particles.angular_velocity()[i], b.particles.angular_velocity()[i]))
        << i;
    // Derived fields and the id map are rebuilt.
    EXPECT_EQ(a.particles.inv_mass()[i], b.particles.inv_mass()[i]) << i;
    EXPECT_EQ(b.particles.index_of(b.particles.id()[i]), i);
  }
}

// Replaces the checksum line so that the damage below it is what the reader sees.
std::string with_checksum(std::string text) {
  const std::size_t at = text.rfind("checksum ");
  text.resize(at);
  return text + fmt::format("checksum {:016x}\n", fnv1a64(text));
}

std::string replace_once(std::string text, std::string_view from, std::string_view to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos)
    text.replace(at, from.size(), to);
  return text;
}

std::string error_of(std::string_view text) {
  try {
    parse_bed(text, "bed.txt");
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no error for:\n" << text.substr(0, 400);
  return {};
}

void expect_error(std::string_view text, std::initializer_list<std::string_view> parts) {
  const std::string message = error_of(text);
  for (const auto part : parts) {
    EXPECT_NE(message.find(part), std::string::npos) << "message lacks '" << part << "':\n"
                                                     << message;
  }
}

using testing::read_text;

TEST(BedFile, FnvOfKnownStrings) {
  // Published FNV-1a 64 test vectors.
  EXPECT_EQ(fnv1a64(""), 0xcbf29ce484222325ULL);
  EXPECT_EQ(fnv1a64("a"), 0xaf63dc4c8601ec8cULL);
  EXPECT_EQ(fnv1a64("foobar"), 0x85944171f73967e8ULL);
}

TEST(BedFile, TextRoundTripIsBitExact) {
  const Bed bed = sample_bed(200);
  const std::string text = format_bed(bed);
  EXPECT_TRUE(text.starts_with("granudrum-bed 1\n"));
  expect_same(bed, parse_bed(text, "memory"));
  // Formatting the read bed gives the same bytes.
  EXPECT_EQ(format_bed(parse_bed(text, "memory")), text);
}

TEST(BedFile, FileRoundTripIsBitExact) {
  TempDir dir;
  const Bed bed = sample_bed(500);
  const fs::path path = dir.path() / "bed.txt";
  write_bed(path, bed);
  EXPECT_FALSE(fs::exists(dir.path() / "bed.txt.tmp")); // renamed into place
  expect_same(bed, read_bed(path));
  // Overwriting an existing bed works the same.
  const Bed other = sample_bed(3);
  write_bed(path, other);
  expect_same(other, read_bed(path));
}

TEST(BedFile, EmptyBedRoundTrips) {
  Bed bed;
  bed.drum_diameter_m = 1e-3;
  const Bed back = parse_bed(format_bed(bed), "memory");
  EXPECT_EQ(back.particles.size(), 0u);
  EXPECT_EQ(back.drum_diameter_m, 1e-3);
}

TEST(BedFile, RefusesWrongMagic) {
  const std::string good = format_bed(sample_bed(2));
  expect_error(with_checksum(replace_once(good, "granudrum-bed 1", "granudrum-bad 1")),
               {"bed.txt", "line 1", "not a granudrum bed file"});
  expect_error(with_checksum(replace_once(good, "granudrum-bed 1", "granudrum-bed")),
               {"line 1", "not a granudrum bed"});
  // Another file altogether (no checksum line).
  expect_error("solid drum\nfacet normal 0 0 1\n", {"bed.txt", "not a granudrum bed"});
  expect_error("", {"bed.txt", "truncated"});
}

TEST(BedFile, RefusesUnsupportedVersion) {
  const std::string good = format_bed(sample_bed(2));
  expect_error(with_checksum(replace_once(good, "granudrum-bed 1", "granudrum-bed 2")),
               {"bed.txt", "line 1", "format version 2 is not supported", "version 1"});
  expect_error(with_checksum(replace_once(good, "granudrum-bed 1", "granudrum-bed 0")),
               {"format version 0"});
  expect_error(with_checksum(replace_once(good, "granudrum-bed 1", "granudrum-bed one")),
               {"line 1", "'one'"});
}

TEST(BedFile, RefusesTruncation) {
  const std::string good = format_bed(sample_bed(20));
  const std::size_t checksum_at = good.rfind("checksum ");
  // Cut anywhere before the checksum line: reported as truncated.
  for (const std::size_t cut : {std::size_t{1}, std::size_t{15}, std::size_t{100}, good.size() / 3,
                                good.size() / 2, checksum_at - 1, checksum_at}) {
    expect_error(std::string_view(good).substr(0, cut), {"bed.txt", "truncated"});
  }
  // Cut inside the checksum line: a damaged checksum.
  for (const std::size_t cut : {checksum_at + 9, checksum_at + 12, good.size() - 2}) {
    expect_error(std::string_view(good).substr(0, cut), {"bed.txt", "checksum"});
  }
  // Only the final newline missing: truncated.
  expect_error(std::string_view(good).substr(0, good.size() - 1), {"bed.txt", "truncated"});
  // Whole particle lines missing (checksum recomputed): the count says more.
  const std::size_t last_particle = good.rfind('\n', checksum_at - 2);
  expect_error(with_checksum(good.substr(0, last_particle + 1) + "checksum 0\n"),
               {"12 values", "found 2"});
}

TEST(BedFile, RefusesEveryFlippedByte) {
  // One particle keeps the file small enough to damage each of its bytes in turn.
  const std::string good = format_bed(sample_bed(1));
  const std::size_t checksum_at = good.rfind("checksum ");
  for (std::size_t i = 0; i < good.size(); ++i) {
    for (const unsigned mask : {0x01u, 0x20u, 0x80u}) {
      std::string bad = good;
      bad[i] = static_cast<char>(static_cast<unsigned char>(bad[i]) ^ mask);
      // Upper case hex digits in the checksum read as the same number: nothing is damaged.
      const bool same_hex = i >= checksum_at + 9 && mask == 0x20u &&
                            std::isxdigit(static_cast<unsigned char>(good[i])) &&
                            std::isalpha(static_cast<unsigned char>(good[i]));
      if (same_hex) {
        EXPECT_NO_THROW(parse_bed(bad, "bed.txt")) << "byte " << i;
        continue;
      }
      SCOPED_TRACE(fmt::format("byte {} ('{}') ^ {:#x}", i, good[i], mask));
      const std::string message = error_of(bad);
      if (i + 1 < checksum_at) { // (the newline before 'checksum' hides the checksum line itself)
        EXPECT_NE(message.find("checksum mismatch"), std::string::npos)
            << "byte " << i << ": " << message;
      }
    }
  }
  // A flip in the body, in a particle value: reported as corruption, not as a bad number.
  std::string bad = good;
  const std::size_t at = good.find('\n', good.find("# id")) + 3;
  bad[at] = static_cast<char>(bad[at] ^ 0x01);
  expect_error(bad, {"bed.txt", "checksum mismatch", "corrupted"});
}

TEST(BedFile, RefusesNonNumbers) {
  const Bed bed = sample_bed(3);
  const std::string good = format_bed(bed);
  // The radius of the first particle (line 11) replaced by a word.
  const std::string radius = fmt::format(" {} ", bed.particles.radius()[0]);
  expect_error(with_checksum(replace_once(good, radius, " abc ")),
               {"bed.txt", "line 11", "'abc'", "radius"});
  expect_error(with_checksum(replace_once(good, radius, " 1.5e-5x ")), {"line 11", "'1.5e-5x'"});
  expect_error(with_checksum(replace_once(good, "drum_n_facets 96", "drum_n_facets 9.6")),
               {"line 4", "'9.6'"});
  expect_error(with_checksum(replace_once(good, "drum_n_facets 96", "drum_n_facet 96")),
               {"line 4", "drum_n_facets"});
  expect_error(with_checksum(replace_once(good, "particles 3\n", "particles -3\n")),
               {"line 9", "'-3'"});
  // A missing value on a particle line.
  expect_error(with_checksum(replace_once(good, radius, " ")),
               {"line 11", "12 values", "found 11"});
  // A negative radius is refused by the particle store.
  expect_error(with_checksum(replace_once(good, radius, " -1e-5 ")),
               {"line 11", "must be positive"});
}

TEST(BedFile, RefusesNanAndInfinity) {
  const Bed bed = sample_bed(3);
  const std::string good = format_bed(bed);
  const std::string x = fmt::format(" {} ", bed.particles.position()[1].x); // line 12
  for (const std::string_view word : {"nan", "NaN", "-nan", "inf", "-inf", "infinity", "1e999"}) {
    const std::string message =
        error_of(with_checksum(replace_once(good, x, fmt::format(" {} ", word))));
    EXPECT_NE(message.find("line 12"), std::string::npos) << word << ": " << message;
    EXPECT_TRUE(message.find("not finite") != std::string::npos ||
                message.find("not a valid") != std::string::npos)
        << word << ": " << message;
  }
  expect_error(with_checksum(replace_once(good, "fill_level 0.5612345678901234", "fill_level nan")),
               {"line 6", "fill_level", "not finite"});
}

TEST(BedFile, RefusesDuplicateIdsAndExtraContent) {
  const Bed bed = sample_bed(3);
  const std::string good = format_bed(bed);
  const std::string id1 = fmt::format("\n{} ", bed.particles.id()[1]);
  const std::string id2 = fmt::format("\n{} ", bed.particles.id()[2]);
  expect_error(with_checksum(replace_once(good, id2, id1)), {"line 13", "duplicate particle id"});
  // Fewer particles announced than present.
  expect_error(with_checksum(replace_once(good, "particles 3\n", "particles 2\n")),
               {"unexpected content"});
}

TEST(BedFile, WritingIntoMissingFolderIsAnError) {
  TempDir dir;
  const fs::path path = dir.path() / "no" / "such" / "folder" / "bed.txt";
  try {
    write_bed(path, sample_bed(2));
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot write bed file"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find((dir.path() / "no" / "such" / "folder").string()),
              std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(path));
  // Reading a file that is not there names it.
  try {
    (void)read_bed(dir.path() / "missing.txt");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.txt"), std::string::npos) << e.what();
  }
}

TEST(BedFile, ReadBedNamesTheFile) {
  TempDir dir;
  const fs::path path = dir.path() / "damaged.txt";
  write_bed(path, sample_bed(4));
  std::string text = read_text(path);
  text[text.size() / 2] = static_cast<char>(text[text.size() / 2] ^ 0x04);
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out << text;
  }
  try {
    (void)read_bed(path);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("checksum mismatch"), std::string::npos) << e.what();
  }
}

} // namespace
} // namespace granudrum
