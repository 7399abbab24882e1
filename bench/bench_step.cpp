// Benchmark of one full Simulation::step() on a dense polydisperse packing: size ratio 5,
// volume-uniform (d = 10-50 um), the study's contact parameters (k_n = 100, k_t = 80 N/m,
// gamma_n = gamma_t = 5e-5 N s/m, mu = 0.5), dt = 1e-7 s, in a closed box of six facets.
//
// The packing is made once per size, outside the timed loop: random sequential insertion,
// largest first, at a solid fraction of 0.40 in a flat box (0.3 mm high), then compacted under a
// strong gravity (2e4 m/s^2) with twenty times the study's damping (the exact dissipative step is
// stable for any damping), then brought to rest under normal gravity. The timed loop steps that
// bed with the study's parameters.
//
//   BM_Step/N           one step() (forces, dissipative step, integration; the neighbour list is
//                       rebuilt only when a particle has moved by half the skin, so rarely in this
//                       bed at rest: the 'rebuilds' counter says how often)
//   BM_NeighborBuild/N  one VerletList::build of the same packing (skin 0.1 d_min), the cost a
//                       flowing bed adds every few tens of steps
//
// Counters: ns_per_particle_step (wall-clock time / (particles x steps)), contacts and list
// neighbours per particle, rebuilds during the timed loop, threads.
#include "granudrum/core/constants.hpp"
#include "granudrum/core/rng.hpp"
#include "granudrum/particles/size_distribution.hpp"
#include "granudrum/neighbor/verlet_list.hpp"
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
constexpr double insertion_fraction = 0.40;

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
  add({Vec3{lo.x, lo.y, lo.z}, Vec3{lo.x, lo.y, hi.z}, Vec3{hi.x, lo.y, hi.z}, Vec3{hi.x, lo.y, lo.z}});
  add({Vec3{lo.x, hi.y, lo.z}, Vec3{hi.x, hi.y, lo.z}, Vec3{hi.x, hi.y, hi.z}, Vec3{lo.x, hi.y, hi.z}});
  add({Vec3{lo.x, lo.y, lo.z}, Vec3{lo.x, hi.y, lo.z}, Vec3{lo.x, hi.y, hi.z}, Vec3{lo.x, lo.y, hi.z}});
  add({Vec3{hi.x, lo.y, lo.z}, Vec3{hi.x, lo.y, hi.z}, Vec3{hi.x, hi.y, hi.z}, Vec3{hi.x, hi.y, lo.z}});
  add({Vec3{lo.x, lo.y, lo.z}, Vec3{hi.x, lo.y, lo.z}, Vec3{hi.x, hi.y, lo.z}, Vec3{lo.x, hi.y, lo.z}});
  add({Vec3{lo.x, lo.y, hi.z}, Vec3{lo.x, hi.y, hi.z}, Vec3{hi.x, hi.y, hi.z}, Vec3{hi.x, lo.y, hi.z}});
  return mesh;
}

Wall box_wall(const Vec3& hi) {
  Wall w;
  w.name = "box";
  w.mesh = box_mesh(hi);
  return w;
}

// The study's contact law (SPEC 9), with the dashpots scaled by `damping`.
SimulationParameters study_parameters(double gravity, double damping) {
  SimulationParameters p;
  p.dt = dt;
  p.gravity = {0.0, -gravity, 0.0};
  for (ContactLaw* law : {&p.particle, &p.wall}) {
    law->normal.k_n = 100.0;
    law->tangential.k_t = 80.0;
    law->tangential.mu = 0.5;
    law->gamma_n = 5e-5 * damping;
    law->gamma_t = 5e-5 * damping;
  }
  p.skin = 0.1 * d_min;
  return p;
}

// Random sequential insertion, largest first, into the box sized for the insertion fraction.
Packing insert(std::size_t n) {
  const SizeDistribution dist(d_min, alpha);
  Rng rng(20240611u + n);
  std::vector<double> d = dist.sample(n, rng);
  std::sort(d.begin(), d.end(), [](double a, double b) { return a > b; });
  double solid = 0.0;
  for (const double x : d) solid += pi / 6.0 * x * x * x;
  const double width = std::cbrt(solid / insertion_fraction), box_height = width; // a cube
  Packing pk;
  pk.hi = {width, box_height, width};

  const double cell = dist.d_max();
  const auto cells = [&](double len) { return static_cast<long>(std::ceil(len / cell)); };
  const long nx = cells(width), ny = cells(box_height), nz = cells(width);
  std::vector<std::vector<std::uint32_t>> grid(static_cast<std::size_t>(nx * ny * nz));
  const auto index = [&](long i, long j, long k) { return static_cast<std::size_t>((i * ny + j) * nz + k); };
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
      const Vec3 c{rng.uniform(r, width - r), rng.uniform(r, box_height - r), rng.uniform(r, width - r)};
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
      if (!free) continue;
      grid[index(ci, cj, ck)].push_back(static_cast<std::uint32_t>(pos.size()));
      pos.push_back(c);
      rad.push_back(r);
      pk.particles.add(c, r, density);
      placed = true;
    }
    if (!placed) throw std::runtime_error(fmt::format("insertion failed at particle {} of {}", pos.size() + 1, n));
  }
  return pk;
}

double kinetic_per_particle(const ParticleStore& p) {
  double e = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) e += 0.5 * p.mass()[i] * norm2(p.velocity()[i]);
  return e / static_cast<double>(p.size());
}

// Scales the packing and its box about the origin corner by `c`.
void scale(Packing& pk, double c) {
  for (Vec3& x : pk.particles.position()) x = x * c;
  pk.hi = pk.hi * c;
}

const Packing& packing(std::size_t n) {
  static std::map<std::size_t, Packing> cache;
  if (const auto it = cache.find(n); it != cache.end()) return it->second;
  const auto start = std::chrono::steady_clock::now();
  Packing pk = insert(n);
  double solid = 0.0;
  for (const double m : pk.particles.mass()) solid += m / density;
  // Compress in steps of 1 % in length, frictionless and with 20x damping, relaxing 200 steps
  // after each, until the packing is jammed: 5 contacts per particle (or a solid fraction of 0.74).
  SimulationParameters prep = study_parameters(0.0, 20.0);
  prep.particle.tangential.mu = 0.0;
  prep.wall.tangential.mu = 0.0;
  double contacts_per_particle = 0.0, phi = 0.0;
  int stages = 0;
  while (true) {
    Simulation sim(pk.particles, prep);
    sim.add_wall(box_wall(pk.hi));
    sim.run(200);
    pk.particles = sim.particles();
    contacts_per_particle = 2.0 * static_cast<double>(sim.pair_contacts()) / static_cast<double>(n);
    phi = solid / (pk.hi.x * pk.hi.y * pk.hi.z);
    if (contacts_per_particle >= 5.0 || phi > 0.74) break;
    scale(pk, 0.99);
    ++stages;
  }
  // At rest under gravity with the study's law (friction on), then zero velocities.
  Simulation rest(pk.particles, study_parameters(9.81, 20.0));
  rest.add_wall(box_wall(pk.hi));
  rest.run(200);
  pk.particles = rest.particles();
  for (Vec3& v : pk.particles.velocity()) v = {};
  for (Vec3& w : pk.particles.angular_velocity()) w = {};
  pk.setup_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::fprintf(stderr,
               "packing of %zu particles: box %.3g x %.3g x %.3g mm after %d compressions, solid fraction %.3f, "
               "%.2f contacts per particle (%.2f after rest, kinetic energy %.2g J/particle), %zu wall contacts, "
               "set-up %.1f s\n",
               n, 1e3 * pk.hi.x, 1e3 * pk.hi.y, 1e3 * pk.hi.z, stages, phi, contacts_per_particle,
               2.0 * static_cast<double>(rest.pair_contacts()) / static_cast<double>(n), kinetic_per_particle(rest.particles()),
               rest.wall_contacts(), pk.setup_s);
  return cache.emplace(n, std::move(pk)).first->second;
}

void report(benchmark::State& state, const Simulation& sim, std::size_t n, std::size_t builds_before) {
  const double steps = static_cast<double>(state.iterations());
  // Rate of particle-steps per second, inverted: seconds per particle-step; x 1e9 by the scale.
  state.counters["ns_per_particle_step"] =
      benchmark::Counter(static_cast<double>(n) * steps * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["particles"] = static_cast<double>(n);
  state.counters["contacts_per_particle"] = 2.0 * static_cast<double>(sim.pair_contacts()) / static_cast<double>(n);
  state.counters["neighbors_per_particle"] = static_cast<double>(sim.neighbor_list().size()) / static_cast<double>(n);
  state.counters["wall_contacts"] = static_cast<double>(sim.wall_contacts());
  state.counters["rebuilds"] = static_cast<double>(sim.neighbor_list().builds() - builds_before);
#ifdef _OPENMP
  state.counters["threads"] = omp_get_max_threads();
#else
  state.counters["threads"] = 1;
#endif
}

void BM_Step(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const Packing& pk = packing(n);
  Simulation sim(pk.particles, study_parameters(9.81, 1.0));
  sim.add_wall(box_wall(pk.hi));
  sim.prepare();
  sim.run(20); // warm caches and the contact history
  const std::size_t builds = sim.neighbor_list().builds();
  for (auto _ : state) {
    sim.step();
  }
  benchmark::DoNotOptimize(sim.particles().position().data());
  report(state, sim, n, builds);
}

void BM_NeighborBuild(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const Packing& pk = packing(n);
  NeighborRange range;
  range.skin = 0.1 * d_min;
  VerletList list;
  for (auto _ : state) {
    list.build(pk.particles, range);
    benchmark::DoNotOptimize(list.neighbors().data());
  }
  state.counters["ns_per_particle_build"] =
      benchmark::Counter(static_cast<double>(n) * static_cast<double>(state.iterations()) * 1e-9,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["neighbors_per_particle"] = static_cast<double>(list.size()) / static_cast<double>(n);
}

BENCHMARK(BM_Step)->Arg(5'000)->Arg(100'000)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);
BENCHMARK(BM_NeighborBuild)->Arg(5'000)->Arg(100'000)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);

} // namespace

BENCHMARK_MAIN();
