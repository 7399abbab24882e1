// fuzz_make_seeds FUZZ_DIR: writes the generated seed inputs of the fuzz targets into
// FUZZ_DIR/corpus/<target>/ and the TOML dictionary FUZZ_DIR/config.dict. The seeds are small
// valid files made by granudrum's own writers, so the fuzzer starts from inputs the readers
// accept: the default configuration with every key (to_toml), a three-particle bed
// (format_bed), ASCII and binary STL meshes, and the state of fuzz_readers.hpp's simulation
// (save_simulation_state, before and after a few steps), a sweep file with an inline base, and
// command lines of every command (one argument per line). Rerun it when a format changes; the
// examples/ TOML seeds are plain copies (cp examples/quick-*.toml fuzz/corpus/config/).
#include "fuzz_readers.hpp"

#include "granudrum/walls/facet_mesh.hpp"

#include <bit>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace {

namespace fs = std::filesystem;
using namespace granudrum;

void write(const fs::path& path, const std::string& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out)
    throw Error("cannot write " + path.string());
  std::printf("%s (%zu bytes)\n", path.string().c_str(), bytes.size());
  std::fflush(stdout);
}

// The sample bed: three particles, one of them with a large id, a non-default seed.
std::string tiny_bed() {
  Bed bed;
  bed.drum_diameter_m = 1e-3;
  bed.drum_length_m = 5e-4;
  bed.drum_n_facets = 24;
  bed.density_kg_m3 = 3500.0;
  bed.fill_level = 0.5;
  bed.packing_fraction = 0.6;
  bed.seed = 42;
  bed.particles.add_with_id(0, {0.0, -3e-4, 2e-4}, 2e-5, 1.2e-10);
  bed.particles.add_with_id(7, {5e-5, -3.2e-4, 2.5e-4}, 3e-5, 4.0e-10);
  bed.particles.add_with_id(3, {-6e-5, -2.9e-4, 1.5e-4}, 2.5e-5, 2.3e-10);
  return format_bed(bed);
}

// A tetrahedron with outward normals, and a square as one four-vertex facet.
FacetMesh tetrahedron() {
  FacetMesh mesh;
  const Vec3 a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0}, d{0, 0, 1};
  for (const auto& f : std::vector<std::vector<Vec3>>{{a, c, b}, {a, b, d}, {a, d, c}, {b, c, d}}) {
    mesh.add_polygon(f);
  }
  return mesh;
}

std::string ascii_stl(const FacetMesh& mesh, const char* name) {
  std::ostringstream out;
  write_stl_ascii(mesh, out, name);
  return out.str();
}

// An ASCII loop of four vertices: parse_stl turns it into one convex polygon facet.
const char* const quad_stl = R"(solid quad
  facet normal 0 0 1
    outer loop
      vertex 0 0 0
      vertex 2 0 0
      vertex 2 1.5 0
      vertex 0 1.5 0
    endloop
  endfacet
endsolid quad
)";

std::string binary_stl(const FacetMesh& mesh, std::string header) {
  header.resize(80, ' ');
  std::string out = header;
  const auto put_u32 = [&](std::uint32_t u) {
    for (int k = 0; k < 4; ++k)
      out += static_cast<char>((u >> (8 * k)) & 0xffu);
  };
  const auto put_vec = [&](const Vec3& v) {
    for (double x : {v.x, v.y, v.z})
      put_u32(std::bit_cast<std::uint32_t>(static_cast<float>(x)));
  };
  put_u32(static_cast<std::uint32_t>(mesh.size()));
  for (std::size_t f = 0; f < mesh.size(); ++f) {
    put_vec(mesh.normal(f));
    for (const Vec3& v : mesh.vertices(f))
      put_vec(v);
    out += std::string(2, '\0'); // attribute byte count
  }
  return out;
}

std::string state(int steps) {
  // Prepared even without steps: the state of an unprepared simulation has no lists, which the
  // reader refuses ("the neighbour list does not match the particles"), so the seed would stop
  // every mutation at the first check.
  Simulation sim = fuzzing::make_state_simulation();
  sim.prepare();
  if (steps > 0)
    sim.run(static_cast<std::uint64_t>(steps));
  BinaryWriter out;
  save_simulation_state(out, sim);
  return out.take();
}

// libFuzzer dictionary: every configuration key (its last part and its section), the keyword
// values, and TOML syntax the mutator would otherwise have to find byte by byte.
std::string config_dictionary() {
  std::set<std::string> words;
  for (std::string_view key : config_keys()) {
    const std::string k(key);
    const auto dot = k.rfind('.');
    words.insert(k.substr(dot + 1));
    words.insert("[" + k.substr(0, dot) + "]");
    words.insert(k);
  }
  for (const char* w : {"\"volume_uniform\"",
                        "\"three_classes\"",
                        "\"global\"",
                        "\"local\"",
                        "\"richefeu\"",
                        "\"willett\"",
                        "\"binary\"",
                        "\"binary_zlib\"",
                        "\"ascii\"",
                        "\"auto\"",
                        "true",
                        "false",
                        "nan",
                        "inf",
                        "-inf",
                        "1e308",
                        "0x7fffffff",
                        "18446744073709551615",
                        "-1",
                        "= ",
                        "\n",
                        "[[",
                        "]]",
                        "{",
                        "}",
                        "\"\"\"",
                        "'''",
                        "#"}) {
    words.insert(w);
  }
  std::string out = "# TOML words of the granudrum configuration (generated by fuzz_make_seeds)\n";
  for (const std::string& w : words) {
    std::string escaped;
    for (char ch : w) {
      if (ch == '"' || ch == '\\')
        escaped += '\\';
      if (ch == '\n') {
        escaped += "\\x0A"; // libFuzzer dictionaries know \\, \" and \xAB only
        continue;
      }
      escaped += ch;
    }
    out += "\"" + escaped + "\"\n";
  }
  return out;
}

// A sweep file that needs no other file: an inline base, a range, a list and a linked key.
const char* const sweep_seed =
    R"(description = "fuzz seed: inline base, a range, a list, a linked key"
beds = 2
seed = 3
threads_per_run = 1

[base]
particles.count = 300
run.rotations = 0.5
run.dt_s = "auto"

[grid]
"contact.friction" = {from = 0.1, to = 0.5, step = 0.2}
"particles.mean_diameter_m" = [20e-6, 40e-6]

[linked."particles.mean_diameter_m"]
"fill.max_time_s" = [0.05, 0.1]
)";

// Command lines that the program accepts without any file of the tester's (folders that exist
// everywhere stand in for run folders), one argument per line.
const std::vector<std::pair<const char*, const char*>> command_line_seeds = {
    {"version", "--version"},
    {"help-run", "run\n--help"},
    {"resume", "run\n--resume\n/\n--stop-at-rotations\n0.5\n-q"},
    {"collect", "sweep\n--collect\n/\n--no-plots"},
    {"bench", "bench\n--case\ndrum5k-dry\n--steps\n10\n--repeat\n2\n--set\nrun.threads=1"},
    {"run-missing",
     "run\nmissing.toml\n--bed\nbed.txt\n-o\nout\n--set\nparticles.count=300\n--force"},
};

} // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_make_seeds FUZZ_DIR (the fuzz/ folder of the source tree)\n");
    return 2;
  }
  try {
    const fs::path dir = argv[1];
    write(dir / "corpus/config/defaults.toml", to_toml(default_config()));
    write(dir / "config.dict", config_dictionary());
    write(dir / "corpus/bed/tiny-bed.txt", tiny_bed());
    const FacetMesh tet = tetrahedron();
    write(dir / "corpus/stl/tetrahedron-ascii.stl", ascii_stl(tet, "tetrahedron"));
    write(dir / "corpus/stl/tetrahedron-binary.stl", binary_stl(tet, "binary tetrahedron"));
    write(dir / "corpus/stl/solid-binary.stl",
          binary_stl(tet, "solid binary header")); // binary that starts with "solid"
    write(dir / "corpus/stl/quad-ascii.stl", quad_stl);
    write(dir / "corpus/state/fresh.bin", state(0));
    write(dir / "corpus/state/after-steps.bin", state(20));
    write(dir / "corpus/sweep/inline-base.toml", sweep_seed);
    for (const auto& [name, text] : command_line_seeds)
      write(dir / "corpus/cli" / (std::string(name) + ".txt"), text);
    // Every seed must be accepted, or the fuzzer starts from inputs refused at the first check.
    for (const std::string_view target : fuzzing::target_names) {
      for (const auto& entry : fs::directory_iterator(dir / "corpus" / target)) {
        std::ifstream in(entry.path(), std::ios::binary);
        std::ostringstream ss;
        ss << in.rdbuf();
        std::printf("checking that %s accepts %s\n", std::string(target).c_str(),
                    entry.path().string().c_str());
        std::fflush(stdout);
        fuzzing::read(target, ss.str());
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz_make_seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
