// Benchmark of one full Simulation::step() on a dense polydisperse packing: size ratio 5,
// volume-uniform (d = 10-50 um), the study's contact parameters (k_n = 100, k_t = 80 N/m,
// gamma_n = gamma_t = 5e-5 N s/m, mu = 0.5), dt = 1e-7 s, in a closed box of six facets.
//
// Packing (made once per size, outside the timed loops): a tile of 5,000 particles is inserted
// at random without overlap (largest first, solid fraction 0.45) into a box 0.3 mm high, then
// compacted under a strong gravity (2e3 m/s^2, 8,000 steps, study parameters) to a solid fraction
// of about 0.6 with about 4 contacts per particle: the "loaded" bed. Lowering gravity to
// 9.81 m/s^2 (2e2, 2e1, 9.81 m/s^2, 200 steps each) lets the elastic energy out; at 9.81 m/s^2
// the equilibrium overlaps (~1e-10 m) are below the residual motion, so most contacts open
// (0.1-0.4 per particle, as in the flowing drum): the "rest" bed. A larger bed is made of copies
// of the tile side by side in the horizontal plane (100,000 = 5 x 4 tiles), which keeps the
// set-up under half a minute (one thread; the tile is small); velocities are zeroed before timing.
//
//   BM_Step/N/threads        one step() of the rest bed under 9.81 m/s^2
//   BM_StepLoaded/N/threads  one step() of the loaded bed under 2e3 m/s^2 (contacts closed)
//   BM_NeighborBuild/N       one VerletList::build of the rest bed (skin 0.1 d_min), the cost a
//                            flowing bed adds every time a particle has moved by half the skin
// threads: SimulationParameters::threads, 1 and every hardware thread (omp_get_max_threads).
//
// Counters: time_per_particle_step (wall-clock time / (particles x steps), an inverted rate
// printed as e.g. "55ns"), contacts and list neighbours per particle (half list: each pair
// once), wall contacts, neighbour rebuilds during the timed loop, OpenMP threads.
#include "granudrum/core/constants.hpp"
#include "granudrum/core/rng.hpp"
#include "granudrum/neighbor/verlet_list.hpp"
#include "granudrum/particles/size_distribution.hpp"
#include "granudrum/sim/simulation.hpp"
#include "granudrum/walls/facet_mesh.hpp"
#include "granudrum/walls/wall.hpp"

#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <stdexcept>
#include <utility>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace {

using namespace granudrum;

constexpr double d_min = 10e-6;
constexpr double alpha = 5.0;
constexpr double density = 3500.0;
constexpr double dt = 1e-7;
constexpr double insertion_fraction = 0.45;
constexpr double box_height = 0.3e-3;

struct Packing {
  ParticleStore particles;
  Vec3 hi; // the box is [0, hi]
  double setup_s = 0.0;
};

// The six inner faces of the box [0, hi], normals pointing into the box.
FacetMesh box_mesh(const Vec3& hi) {
  const Vec3 lo{};
  FacetMesh mesh;
  const auto add = [&mesh](std::array<Vec3, 4> v) { mesh.add_polygon(v); };
  add({Vec3{lo.x, lo.y, lo.z}, Vec3{lo.x, lo.y, hi.z}, Vec3{hi.x, lo.y, hi.z},
       Vec3{hi.x, lo.y, lo.z}});
  add({Vec3{lo.x, hi.y, lo.z}, Vec3{hi.x, hi.y, lo.z}, Vec3{hi.x, hi.y, hi.z},
       Vec3{lo.x, hi.y, hi.z}});
  add({Vec3{lo.x, lo.y, lo.z}, Vec3{lo.x, hi.y, lo.z}, Vec3{lo.x, hi.y, hi.z},
       Vec3{lo.x, lo.y, hi.z}});
  add({Vec3{hi.x, lo.y, lo.z}, Vec3{hi.x, lo.y, hi.z}, Vec3{hi.x, hi.y, hi.z},
       Vec3{hi.x, hi.y, lo.z}});
  add({Vec3{lo.x, lo.y, lo.z}, Vec3{hi.x, lo.y, lo.z}, Vec3{hi.x, hi.y, lo.z},
       Vec3{lo.x, hi.y, lo.z}});
  add({Vec3{lo.x, lo.y, hi.z}, Vec3{lo.x, hi.y, hi.z}, Vec3{hi.x, hi.y, hi.z},
       Vec3{hi.x, lo.y, hi.z}});
  return mesh;
}

Wall box_wall(const Vec3& hi) {
  Wall w;
  w.name = "box";
  w.mesh = box_mesh(hi);
  return w;
}

int hardware_threads() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

// The study's contact law (docs/study.md §9) under the given gravity, on `threads` OpenMP threads.
SimulationParameters study_parameters(double gravity, int threads) {
  SimulationParameters p;
  p.dt = dt;
  p.gravity = {0.0, -gravity, 0.0};
  for (ContactLaw* law : {&p.particle, &p.wall}) {
    law->normal.k_n = 100.0;
    law->tangential.k_t = 80.0;
    law->tangential.mu = 0.5;
    law->gamma_n = 5e-5;
    law->gamma_t = 5e-5;
  }
  p.skin = 0.1 * d_min;
  p.threads = threads;
  return p;
}

// Random sequential insertion, largest first, into the box sized for the insertion fraction.
Packing insert(std::size_t n) {
  const SizeDistribution dist(d_min, alpha);
  Rng rng(20240611u + n);
  std::vector<double> d = dist.sample(n, rng);
  std::sort(d.begin(), d.end(), [](double a, double b) { return a > b; });
  double solid = 0.0;
  for (const double x : d)
    solid += pi / 6.0 * x * x * x;
  const double width = std::sqrt(solid / insertion_fraction / box_height);
  Packing pk;
  pk.hi = {width, box_height, width};

  const double cell = dist.d_max();
  const auto cells = [&](double len) { return static_cast<long>(std::ceil(len / cell)); };
  const long nx = cells(width), ny = cells(box_height), nz = cells(width);
  std::vector<std::vector<std::uint32_t>> grid(static_cast<std::size_t>(nx * ny * nz));
  const auto index = [&](long i, long j, long k) {
    return static_cast<std::size_t>((i * ny + j) * nz + k);
  };
  const auto cell_of = [&](double v, long count) {
    return std::clamp(static_cast<long>(std::floor(v / cell)), 0L, count - 1);
  };
  std::vector<Vec3> pos;
  std::vector<double> rad;
  pos.reserve(n);
  rad.reserve(n);
  for (const double diameter : d) {
    const double r = 0.5 * diameter;
    bool placed = false;
    for (int attempt = 0; attempt < 100'000 && !placed; ++attempt) {
      const Vec3 c{rng.uniform(r, width - r), rng.uniform(r, box_height - r),
                   rng.uniform(r, width - r)};
      const long ci = cell_of(c.x, nx), cj = cell_of(c.y, ny), ck = cell_of(c.z, nz);
      bool free = true;
      for (long i = std::max(0L, ci - 1); i <= std::min(nx - 1, ci + 1) && free; ++i)
        for (long j = std::max(0L, cj - 1); j <= std::min(ny - 1, cj + 1) && free; ++j)
          for (long k = std::max(0L, ck - 1); k <= std::min(nz - 1, ck + 1) && free; ++k)
            for (const std::uint32_t other : grid[index(i, j, k)]) {
              const double s = r + rad[other];
              if (norm2(c - pos[other]) < s * s) {
                free = false;
                break;
              }
            }
      if (!free)
        continue;
      grid[index(ci, cj, ck)].push_back(static_cast<std::uint32_t>(pos.size()));
      pos.push_back(c);
      rad.push_back(r);
      pk.particles.add(c, r, density);
      placed = true;
    }
    if (!placed)
      throw std::runtime_error(
          fmt::format("insertion failed at particle {} of {}", pos.size() + 1, n));
  }
  return pk;
}

constexpr std::size_t tile_size = 5'000;
constexpr double loaded_gravity = 2e3; // impacts stay below the 5 % overlap guard

struct Tiles {
  Packing loaded, rest;
};

// Zeroes the velocities of a copy of `p`.
ParticleStore at_rest(const ParticleStore& p) {
  ParticleStore out = p;
  for (Vec3& v : out.velocity())
    v = {};
  for (Vec3& w : out.angular_velocity())
    w = {};
  return out;
}

const Tiles& tile() {
  static const Tiles tiles = [] {
    const auto start = std::chrono::steady_clock::now();
    Tiles t;
    Packing pk = insert(tile_size);
    Simulation loaded(pk.particles, study_parameters(loaded_gravity, 1));
    loaded.add_wall(box_wall(pk.hi));
    loaded.run(8000);
    t.loaded.particles = at_rest(loaded.particles());
    t.loaded.hi = pk.hi;
    ParticleStore current = loaded.particles();
    std::size_t contacts = 0;
    for (const double g : {2e2, 2e1, 9.81}) {
      Simulation sim(current, study_parameters(g, 1));
      sim.add_wall(box_wall(pk.hi));
      sim.run(200);
      current = sim.particles();
      contacts = sim.pair_contacts();
    }
    t.rest.particles = at_rest(current);
    t.rest.hi = pk.hi;
    double solid = 0.0, top = 0.0;
    for (std::size_t i = 0; i < t.loaded.particles.size(); ++i) {
      solid += t.loaded.particles.mass()[i] / density;
      top = std::max(top, t.loaded.particles.position()[i].y);
    }
    t.loaded.setup_s = t.rest.setup_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(
        stderr,
        "tile of %zu particles: box %.3g x %.3g x %.3g mm; loaded bed: solid fraction %.2f below "
        "its highest centre, %.2f contacts per particle; rest bed: %.2f contacts per particle; "
        "set-up %.1f s\n",
        tile_size, 1e3 * pk.hi.x, 1e3 * pk.hi.y, 1e3 * pk.hi.z, solid / (pk.hi.x * pk.hi.z * top),
        2.0 * static_cast<double>(loaded.pair_contacts()) / static_cast<double>(tile_size),
        2.0 * static_cast<double>(contacts) / static_cast<double>(tile_size), t.rest.setup_s);
    return t;
  }();
  return tiles;
}

// n / tile_size copies of the tile, nx x nz side by side in the horizontal plane.
Packing replicate(const Packing& one, std::size_t n) {
  if (n % tile_size != 0)
    throw std::runtime_error(fmt::format("{} is not a multiple of {}", n, tile_size));
  const std::size_t copies = n / tile_size;
  std::size_t nx = static_cast<std::size_t>(std::sqrt(static_cast<double>(copies)));
  while (copies % nx != 0)
    --nx;
  const std::size_t nz = copies / nx;
  Packing out;
  out.particles.reserve(n);
  out.hi = {one.hi.x * static_cast<double>(nz), one.hi.y, one.hi.z * static_cast<double>(nx)};
  for (std::size_t a = 0; a < nz; ++a) {
    for (std::size_t b = 0; b < nx; ++b) {
      const Vec3 shift{one.hi.x * static_cast<double>(a), 0.0, one.hi.z * static_cast<double>(b)};
      for (std::size_t i = 0; i < one.particles.size(); ++i) {
        out.particles.add(one.particles.position()[i] + shift, one.particles.radius()[i], density);
      }
    }
  }
  out.setup_s = one.setup_s;
  return out;
}

const Packing& packing(std::size_t n, bool loaded) {
  static std::map<std::pair<std::size_t, bool>, Packing> cache;
  const auto key = std::make_pair(n, loaded);
  if (const auto it = cache.find(key); it != cache.end())
    return it->second;
  return cache.emplace(key, replicate(loaded ? tile().loaded : tile().rest, n)).first->second;
}

// Seconds per particle-step as an inverted rate: printed with its SI prefix (e.g. "55ns"), in
// seconds in the JSON output.
benchmark::Counter per_particle(std::size_t n, const benchmark::State& state) {
  return benchmark::Counter(static_cast<double>(n) * static_cast<double>(state.iterations()),
                            benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void report(benchmark::State& state, const Simulation& sim, std::size_t n,
            std::size_t builds_before) {
  state.counters["time_per_particle_step"] = per_particle(n, state);
  state.counters["particles"] = static_cast<double>(n);
  state.counters["contacts_per_particle"] =
      2.0 * static_cast<double>(sim.pair_contacts()) / static_cast<double>(n);
  state.counters["neighbors_per_particle"] =
      static_cast<double>(sim.neighbor_list().size()) / static_cast<double>(n);
  state.counters["wall_contacts"] = static_cast<double>(sim.wall_contacts());
  state.counters["rebuilds"] = static_cast<double>(sim.neighbor_list().builds() - builds_before);
  state.counters["threads"] = sim.parameters().threads;
}

void run_steps(benchmark::State& state, bool loaded) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const auto threads = static_cast<int>(state.range(1));
  const Packing& pk = packing(n, loaded);
  Simulation sim(pk.particles, study_parameters(loaded ? loaded_gravity : 9.81, threads));
  sim.add_wall(box_wall(pk.hi));
  sim.prepare();
  sim.run(20); // warm caches and the contact history
  const std::size_t builds = sim.neighbor_list().builds();
  try {
    for (auto _ : state) {
      sim.step();
    }
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  benchmark::DoNotOptimize(sim.particles().position().data());
  report(state, sim, n, builds);
}

void BM_Step(benchmark::State& state) {
  run_steps(state, false);
}
void BM_StepLoaded(benchmark::State& state) {
  run_steps(state, true);
}

void BM_NeighborBuild(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const Packing& pk = packing(n, false);
  NeighborRange range;
  range.skin = 0.1 * d_min;
  VerletList list;
  for (auto _ : state) {
    list.build(pk.particles, range);
    benchmark::DoNotOptimize(list.neighbors().data());
  }
  state.counters["time_per_particle"] = per_particle(n, state);
  state.counters["neighbors_per_particle"] =
      static_cast<double>(list.size()) / static_cast<double>(n);
}

// Wall-clock timing (OpenMP threads), at least a second per case.
void timing(benchmark::internal::Benchmark* b) {
  b->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);
}

// Sizes 5,000 and 100,000, on one thread and on every hardware thread.
void sizes_and_threads(benchmark::internal::Benchmark* b) {
  timing(b);
  b->ArgNames({"N", "threads"});
  for (const std::int64_t n : {5'000, 100'000}) {
    b->Args({n, 1});
    if (hardware_threads() > 1)
      b->Args({n, hardware_threads()});
  }
}

void sizes(benchmark::internal::Benchmark* b) {
  timing(b);
  b->ArgName("N")->Arg(5'000)->Arg(100'000);
}

BENCHMARK(BM_Step)->Apply(sizes_and_threads);
BENCHMARK(BM_StepLoaded)->Apply(sizes_and_threads);
BENCHMARK(BM_NeighborBuild)->Apply(sizes);

} // namespace

BENCHMARK_MAIN();
