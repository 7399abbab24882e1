// The LAMMPS data file reader of the peers' bed (lammps_data_bed.hpp): the Atoms rows, then the
// bed with its fill level and packing fraction.
#include "harness/lammps_data_bed.hpp"

#include "granudrum/analysis/bed_measures.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sim/drum_setup.hpp"

#include <algorithm>
#include <cctype>
#include <fmt/format.h>
#include <fstream>
#include <sstream>
#include <string>

namespace granudrum::bench {

namespace {

// One line of the Atoms section (atom_style granular/sphere).
struct AtomRow {
  long id;
  int type;
  double d, rho, x, y, z;
};

std::vector<std::string> words_of(const std::string& line) {
  std::istringstream ss(line.substr(0, line.find('#')));
  std::vector<std::string> words;
  for (std::string w; ss >> w;)
    words.push_back(w);
  return words;
}

[[noreturn]] void fail_at(const std::filesystem::path& path, std::size_t line_no,
                          const std::string& what) {
  throw Error(fmt::format("{}:{}: {}", path.string(), line_no, what));
}

AtomRow parse_atom(const std::vector<std::string>& words, const std::filesystem::path& path,
                   std::size_t line_no) {
  const auto fail = [&](const std::string& what) { fail_at(path, line_no, what); };
  if (words.size() < 7)
    fail("an Atoms line needs 'id type diameter density x y z' (atom_style granular/sphere)");
  AtomRow r{};
  try {
    r.id = std::stol(words[0]);
    r.type = std::stoi(words[1]);
    r.d = std::stod(words[2]);
    r.rho = std::stod(words[3]);
    r.x = std::stod(words[4]);
    r.y = std::stod(words[5]);
    r.z = std::stod(words[6]);
  } catch (const std::exception&) {
    fail("malformed number in an Atoms line");
  }
  if (!(r.d > 0.0) || !(r.rho > 0.0))
    fail("diameter and density must be positive");
  return r;
}

// The Atoms rows of the file, sorted by id; throws Error naming the file and line.
std::vector<AtomRow> read_atom_rows(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in)
    throw Error(fmt::format("cannot read the peer bed '{}'", path.string()));
  std::string line;
  std::size_t line_no = 0, declared = 0;
  bool in_atoms = false;
  std::vector<AtomRow> rows;
  while (std::getline(in, line)) {
    ++line_no;
    if (line_no == 1)
      continue; // the title line
    const std::vector<std::string> words = words_of(line);
    if (words.empty())
      continue;
    if (words.size() == 2 && words[1] == "atoms") {
      declared = static_cast<std::size_t>(std::stoull(words[0]));
      continue;
    }
    if (std::isalpha(static_cast<unsigned char>(words[0][0]))) { // a section header
      in_atoms = words[0] == "Atoms";
      continue;
    }
    if (in_atoms)
      rows.push_back(parse_atom(words, path, line_no));
  }
  if (rows.empty())
    throw Error(fmt::format("'{}' holds no Atoms section", path.string()));
  if (declared != 0 && declared != rows.size()) {
    throw Error(
        fmt::format("'{}' declares {} atoms but lists {}", path.string(), declared, rows.size()));
  }
  std::sort(rows.begin(), rows.end(),
            [](const AtomRow& a, const AtomRow& b) { return a.id < b.id; });
  return rows;
}

} // namespace

Bed read_lammps_data_bed(const std::filesystem::path& path, double diameter_m, double length_m,
                         int n_facets, std::vector<ParticleId>* marked) {
  const std::vector<AtomRow> rows = read_atom_rows(path);
  Bed bed;
  bed.drum_diameter_m = diameter_m;
  bed.drum_length_m = length_m;
  bed.drum_n_facets = n_facets;
  bed.density_kg_m3 = rows.front().rho;
  bed.particles.reserve(rows.size());
  for (const AtomRow& r : rows) {
    const ParticleId id = bed.particles.add({r.x, r.y, r.z + 0.5 * length_m}, 0.5 * r.d, r.rho);
    if (marked && r.type == 2)
      marked->push_back(id);
  }
  const double R = 0.5 * diameter_m;
  const auto x = bed.particles.position();
  const auto rad = bed.particles.radius();
  DrumGeometry g;
  g.diameter_m = diameter_m;
  g.length_m = length_m;
  g.n_facets = n_facets;
  check_particles_inside(bed.particles, g);
  bed.fill_level = fill_level(bed_height(x, rad, R), diameter_m);
  try {
    bed.packing_fraction = packing_fraction(x, rad, R, length_m, 0.5 * bed.fill_level * diameter_m,
                                            2.0 * bed.particles.max_radius());
  } catch (const Error&) {
    bed.packing_fraction = 0.0;
  }
  return bed;
}

} // namespace granudrum::bench
