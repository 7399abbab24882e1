// Benchmark of the VTK particle snapshot writer on the 1 000 000-particle frame of drum1m-wet:
// the write time of one frame and its size in bytes per particle (bench/results/*-binary-vtu.md).
//
// The frame is the bed that `granudrum bench --case drum1m-wet` starts from (the 5k bed filled
// once and cached in ./bench-beds, tiled 200 times, 100 000 particles wetted at random), made
// once per process outside the timing. Stepping that drum to a flowing state is out of reach
// here (about 5 minutes per 1000 steps), so the settled bed's small residual velocities are
// kept in frame "settled", and frame "flowing" replaces velocity and angular velocity with
// random values of the drum's wall speed: full-entropy mantissas, the worst case for zlib.
//
//   BM_WriteParticlesVtu/frame/format  one write_particles_vtu of the frame (granule field
//                                      included); format 0 binary, 1 binary_zlib, 2 ascii
//
// Counters: bytes_per_particle (the file's size / particles) and MB_per_s (file bytes written per
// second). Run from the repository root so that the bed cache is the one of `granudrum bench`.
#include "granudrum/core/rng.hpp"
#include "granudrum/io/vtk_writer.hpp"
#include "granudrum/particles/particle_store.hpp"
#include "harness/bench.hpp"

#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include <array>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <unistd.h>
#include <vector>

namespace {

using namespace granudrum;
namespace fs = std::filesystem;

enum Frame : int { settled = 0, flowing = 1 };

// The drum1m-wet particles as the bench case prepares them (made once).
const ParticleStore& settled_frame() {
  static const ParticleStore particles = [] {
    const bench::BenchCase& c = bench::find_case("drum1m-wet");
    bench::BenchOptions options;
    options.log = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };
    bench::PreparedBed prepared = bench::prepare_bed(c, options);
    const Config config = bench::case_config(c, options.params, options.threads);
    ParticleStore p = std::move(prepared.bed.particles);
    bench::wet_case(c, config, prepared.marked, p);
    return p;
  }();
  return particles;
}

// The same particles with random velocities (|v_i| up to the wall speed omega R = 0.031 m/s)
// and angular velocities (up to 2 v / d_min), as a flowing drum's frame has.
const ParticleStore& flowing_frame() {
  static const ParticleStore particles = [] {
    ParticleStore p = settled_frame();
    Rng rng(20261221);
    constexpr double v_max = 156.6 * 200e-6;
    constexpr double w_max = 2.0 * v_max / 10e-6;
    for (Vec3& v : p.velocity())
      v = {rng.uniform(-v_max, v_max), rng.uniform(-v_max, v_max), rng.uniform(-v_max, v_max)};
    for (Vec3& w : p.angular_velocity())
      w = {rng.uniform(-w_max, w_max), rng.uniform(-w_max, w_max), rng.uniform(-w_max, w_max)};
    return p;
  }();
  return particles;
}

// A scratch folder of this process; removed at exit once the one file written there is gone.
const fs::path& scratch() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / fmt::format("granudrum-bench-vtu-{}", ::getpid());
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

constexpr std::array<VtkFormat, 3> formats{VtkFormat::binary, VtkFormat::binary_zlib,
                                           VtkFormat::ascii};
constexpr std::array<const char*, 3> format_names{"binary", "binary_zlib", "ascii"};

void BM_WriteParticlesVtu(benchmark::State& state) {
  const auto frame = static_cast<Frame>(state.range(0));
  const auto format = static_cast<std::size_t>(state.range(1));
  const ParticleStore& p = frame == settled ? settled_frame() : flowing_frame();
  // No seed granule in drum1m-wet: every particle is labelled -1, as a run writes it.
  const std::vector<std::int32_t> labels(p.size(), -1);
  const fs::path file = scratch() / "frame.vtu";
  for (auto _ : state)
    write_particles_vtu(file, p, formats.at(format), labels, "granule");
  const auto bytes = static_cast<double>(fs::file_size(file));
  state.counters["bytes_per_particle"] = bytes / static_cast<double>(p.size());
  state.counters["MB_per_s"] =
      benchmark::Counter(bytes * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
  state.SetLabel(fmt::format("{} particles, {}, {}", p.size(),
                             frame == settled ? "settled" : "flowing", format_names.at(format)));
  fs::remove(file);
}

BENCHMARK(BM_WriteParticlesVtu)
    ->ArgNames({"frame", "format"})
    ->ArgsProduct({{settled, flowing}, {0, 1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3)
    ->UseRealTime();

} // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv))
    return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::error_code ignored;
  fs::remove(scratch(), ignored); // only when empty
  return 0;
}
