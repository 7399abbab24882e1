// Bed file writer and reader.
#include "granudrum/io/bed_file.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/io/run_folder.hpp"

#include <charconv>
#include <cmath>
#include <cstring>
#include <fmt/format.h>
#include <fstream>
#include <sstream>
#include <unordered_map>
#include <vector>

namespace granudrum {

std::uint64_t fnv1a64(std::string_view bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

std::string format_bed(const Bed& bed) {
  std::string s;
  s += fmt::format("granudrum-bed {}\n", Bed::format_version);
  s += fmt::format("drum_diameter_m {}\n", bed.drum_diameter_m);
  s += fmt::format("drum_length_m {}\n", bed.drum_length_m);
  s += fmt::format("drum_n_facets {}\n", bed.drum_n_facets);
  s += fmt::format("density_kg_m3 {}\n", bed.density_kg_m3);
  s += fmt::format("fill_level {}\n", bed.fill_level);
  s += fmt::format("packing_fraction {}\n", bed.packing_fraction);
  s += fmt::format("seed {}\n", bed.seed);
  const ParticleStore& p = bed.particles;
  s += fmt::format("particles {}\n", p.size());
  s += "# id radius_m mass_kg x_m y_m z_m vx vy vz wx wy wz\n";
  const auto x = p.position();
  const auto v = p.velocity();
  const auto w = p.angular_velocity();
  for (std::size_t i = 0; i < p.size(); ++i) {
    s += fmt::format("{} {} {} {} {} {} {} {} {} {} {} {}\n", p.id()[i], p.radius()[i], p.mass()[i],
                     x[i].x, x[i].y, x[i].z, v[i].x, v[i].y, v[i].z, w[i].x, w[i].y, w[i].z);
  }
  s += fmt::format("checksum {:016x}\n", fnv1a64(s));
  return s;
}

void write_bed(const std::filesystem::path& path, const Bed& bed) {
  try {
    write_file_atomic(path, format_bed(bed));
  } catch (const OutputError& e) {
    // "cannot write bed file 'P': why", naming the file as a bed.
    std::string why = e.what();
    const std::string prefix = fmt::format("cannot write '{}': ", path.string());
    if (why.starts_with(prefix))
      why.erase(0, prefix.size());
    throw OutputError(fmt::format("cannot write bed file '{}': {}", path.string(), why), e.path(),
                      e.error_code());
  }
}

void check_bed_output(const std::filesystem::path& path, bool force) {
  namespace fs = std::filesystem;
  require_regular_or_absent(path, "bed file");
  std::error_code ec;
  const fs::path parent = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  if (!fs::is_directory(parent, ec)) {
    throw Error(fmt::format("cannot write bed file '{}': the folder '{}' does not exist; create it "
                            "first or choose another -o",
                            path.string(), parent.string()));
  }
  if (!fs::exists(path, ec))
    return;
  if (!force) {
    throw Error(fmt::format("bed file '{}' already exists; choose another -o or pass --force",
                            path.string()));
  }
  // --force replaces a bed, never a file that granudrum did not write.
  std::ifstream in(path, std::ios::binary);
  std::string head(14, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  if (!in || head != "granudrum-bed ") {
    throw Error(fmt::format("--force replaces only a bed file of granudrum, and '{}' is not one "
                            "(it does not start with 'granudrum-bed'); choose another -o, or "
                            "delete it yourself if you mean it",
                            path.string()));
  }
}

namespace {

class LineReader {
public:
  LineReader(std::string_view text, std::string_view name) : text_(text), name_(name) {}
  bool next(std::string_view& line) {
    if (pos_ >= text_.size())
      return false;
    const std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos)
      fail("the file is truncated (last line has no newline)");
    line = text_.substr(pos_, end - pos_);
    line_start_ = pos_;
    pos_ = end + 1;
    ++line_no_;
    return true;
  }
  std::string_view require(std::string_view what) {
    std::string_view line;
    if (!next(line))
      fail(fmt::format("the file is truncated: expected {}", what));
    return line;
  }
  [[noreturn]] void fail(const std::string& what) const {
    throw Error(fmt::format("bed file '{}', line {}: {}", name_, line_no_, what));
  }
  std::size_t line_start() const { return line_start_; }

private:
  std::string_view text_, name_;
  std::size_t pos_ = 0, line_start_ = 0;
  int line_no_ = 0;
};

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && line[i] == ' ')
      ++i;
    const std::size_t j = line.find(' ', i);
    const std::size_t e = j == std::string_view::npos ? line.size() : j;
    if (e > i)
      out.push_back(line.substr(i, e - i));
    i = e;
  }
  return out;
}

template <class T>
T parse_number(std::string_view token, const LineReader& r, std::string_view what) {
  T value{};
  const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  if (ec != std::errc() || ptr != token.data() + token.size()) {
    r.fail(fmt::format("'{}' is not a valid {}", token, what));
  }
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(value))
      r.fail(fmt::format("{} '{}' is not finite", what, token));
  }
  return value;
}

template <class T>
T keyed(LineReader& r, std::string_view key) {
  const auto tokens = split(r.require(key));
  if (tokens.size() != 2 || tokens[0] != key)
    r.fail(fmt::format("expected '{} <value>'", key));
  return parse_number<T>(tokens[1], r, key);
}

// Checks the line ends and the checksum of a bed's text before anything else is read; returns
// where the checksum line starts.
std::size_t check_checksum(std::string_view text, std::string_view name) {
  // A bed passed through a Windows editor or transfer: say so, rather than "'1\r' is not a
  // valid format version" or a checksum mismatch.
  // (The first line is what counts: a damaged byte elsewhere is the checksum's to report.)
  if (const std::size_t lf = text.find('\n');
      lf != std::string_view::npos && lf > 0 && text[lf - 1] == '\r') {
    throw Error(fmt::format("bed file '{}' has Windows line ends (CR LF); a granudrum bed has LF "
                            "line ends: convert it back (dos2unix '{}') or copy the original",
                            name, name));
  }
  // The checksum covers every byte before the last line; check it first so that a corrupted
  // file is reported as such rather than by whichever value it happened to damage.
  const std::size_t last = text.rfind("checksum ");
  if (last == std::string_view::npos || (last > 0 && text[last - 1] != '\n')) {
    throw Error(fmt::format(
        "bed file '{}': no checksum line; the file is truncated or not a granudrum bed", name));
  }
  std::string_view tail = text.substr(last + 9);
  while (!tail.empty() && (tail.back() == '\n' || tail.back() == '\r'))
    tail.remove_suffix(1);
  std::uint64_t stored = 0;
  const auto [ptr, ec] = std::from_chars(tail.data(), tail.data() + tail.size(), stored, 16);
  if (ec != std::errc() || ptr != tail.data() + tail.size()) {
    throw Error(fmt::format("bed file '{}': malformed checksum line", name));
  }
  if (stored != fnv1a64(text.substr(0, last))) {
    throw Error(fmt::format("bed file '{}': checksum mismatch; the file is corrupted", name));
  }
  return last;
}

// Particle k of a bed of `count`: one line of 12 values, added to the bed's particles.
void read_particle(LineReader& r, std::size_t k, std::size_t count, Bed& bed) {
  const auto t = split(r.require(fmt::format("particle {} of {}", k + 1, count)));
  if (t.size() != 12)
    r.fail(fmt::format("expected 12 values for a particle, found {}", t.size()));
  const auto id = parse_number<ParticleId>(t[0], r, "particle id");
  // Ids index a table: a bed's ids stay within a bounded multiple of its particle count (a
  // hostile id of 4e9 would make that table absurdly large).
  if (static_cast<std::uint64_t>(id) >=
      std::max<std::uint64_t>(16 * static_cast<std::uint64_t>(count), 1u << 24)) {
    r.fail(fmt::format("particle id {} is out of range for a bed of {} particles", id, count));
  }
  const double radius = parse_number<double>(t[1], r, "radius");
  const double mass = parse_number<double>(t[2], r, "mass");
  double v[9];
  for (int c = 0; c < 9; ++c)
    v[c] = parse_number<double>(t[static_cast<std::size_t>(3 + c)], r, "coordinate");
  try {
    bed.particles.add_with_id(id, {v[0], v[1], v[2]}, radius, mass);
  } catch (const Error& e) {
    r.fail(e.what());
  }
  const std::size_t i = bed.particles.size() - 1;
  bed.particles.velocity()[i] = {v[3], v[4], v[5]};
  bed.particles.angular_velocity()[i] = {v[6], v[7], v[8]};
}

} // namespace

Bed parse_bed(std::string_view text, std::string_view name) {
  LineReader r(text, name);
  const std::size_t last = check_checksum(text, name);
  const auto magic = split(r.require("the header"));
  if (magic.size() != 2 || magic[0] != "granudrum-bed")
    r.fail("not a granudrum bed file (expected 'granudrum-bed <version>')");
  const int version = parse_number<int>(magic[1], r, "format version");
  if (version != Bed::format_version) {
    r.fail(fmt::format("format version {} is not supported (this granudrum reads version {})",
                       version, Bed::format_version));
  }
  Bed bed;
  bed.drum_diameter_m = keyed<double>(r, "drum_diameter_m");
  bed.drum_length_m = keyed<double>(r, "drum_length_m");
  bed.drum_n_facets = keyed<int>(r, "drum_n_facets");
  bed.density_kg_m3 = keyed<double>(r, "density_kg_m3");
  bed.fill_level = keyed<double>(r, "fill_level");
  bed.packing_fraction = keyed<double>(r, "packing_fraction");
  bed.seed = keyed<std::uint64_t>(r, "seed");
  const auto count = keyed<std::size_t>(r, "particles");
  if (count > (text.size() / 24))
    r.fail(fmt::format("particle count {} is larger than the file can hold", count));
  r.require("the column header");
  bed.particles.reserve(count);
  for (std::size_t k = 0; k < count; ++k)
    read_particle(r, k, count, bed);
  if (r.line_start() + 0 > last)
    r.fail("particle lines run into the checksum");
  std::string_view line;
  if (r.next(line) && !line.starts_with("checksum "))
    r.fail("unexpected content after the particles");
  return bed;
}

void check_bed_geometry(const Bed& bed, std::string_view name) {
  const auto refuse = [&](const std::string& what) {
    throw Error(fmt::format("bed '{}' cannot be simulated: {}", name, what));
  };
  const double R = 0.5 * bed.drum_diameter_m, L = bed.drum_length_m;
  if (!(R > 0.0) || !(L > 0.0) || !std::isfinite(R) || !std::isfinite(L)) {
    refuse(fmt::format("its drum is {} m wide and {} m long (both must be positive); fill a new "
                       "bed (granudrum fill)",
                       bed.drum_diameter_m, L));
  }
  if (bed.drum_n_facets < 3)
    refuse(fmt::format("its drum has {} facets (at least 3)", bed.drum_n_facets));
  const ParticleStore& p = bed.particles;
  const auto x = p.position();
  const auto r = p.radius();
  double r_max = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    r_max = std::max(r_max, r[i]);
    if (r[i] >= R) {
      refuse(fmt::format("particle {} has a radius of {:.6g} m, as large as the drum's ({:.6g} m)",
                         p.id()[i], r[i], R));
    }
    const double rho = std::hypot(x[i].x, x[i].y);
    if (rho + 0.5 * r[i] > R || x[i].z < 0.5 * r[i] || x[i].z > L - 0.5 * r[i]) {
      refuse(fmt::format("particle {} at ({:.6g}, {:.6g}, {:.6g}) m lies outside the drum "
                         "(radius {:.6g} m, length {:.6g} m): the bed belongs to another drum or "
                         "was edited; fill a new bed (granudrum fill)",
                         p.id()[i], x[i].x, x[i].y, x[i].z, R, L));
    }
  }
  // Deep overlaps, found on a grid of cells as wide as the largest particle.
  const double cell = 2.0 * r_max;
  const auto key = [&](long a, long b, long c) {
    return (static_cast<std::uint64_t>(a) * 73856093u) ^
           (static_cast<std::uint64_t>(b) * 19349663u) ^
           (static_cast<std::uint64_t>(c) * 83492791u);
  };
  const auto index = [&](double v) { return static_cast<long>(std::floor(v / cell)); };
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> grid;
  grid.reserve(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    const long a = index(x[i].x), b = index(x[i].y), c = index(x[i].z);
    for (long da = -1; da <= 1; ++da)
      for (long db = -1; db <= 1; ++db)
        for (long dc = -1; dc <= 1; ++dc) {
          const auto it = grid.find(key(a + da, b + db, c + dc));
          if (it == grid.end())
            continue;
          for (std::size_t j : it->second) {
            const double overlap = r[i] + r[j] - norm(x[i] - x[j]);
            // The engine's own guard (SimulationParameters::max_overlap_fraction) stops a run
            // at a quarter of the smaller radius: a bed beyond it would fail at its first step.
            if (overlap > 0.25 * std::min(r[i], r[j])) {
              refuse(fmt::format("particles {} and {} overlap by {:.3g} m ({:.0f} % of the smaller "
                                 "radius): this is not a settled bed; fill a new bed (granudrum "
                                 "fill)",
                                 p.id()[j], p.id()[i], overlap,
                                 100.0 * overlap / std::min(r[i], r[j])));
            }
          }
        }
    grid[key(a, b, c)].push_back(i);
  }
}

Bed read_bed(const std::filesystem::path& path) {
  require_readable_regular_file(path, "bed file");
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw Error(fmt::format("cannot open bed file '{}': {}", path.string(), std::strerror(errno)));
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_bed(ss.str(), path.string());
}

} // namespace granudrum
