// The distributed step on two ranks against one-process Simulations on every rank: first forces,
// the quick drum dry and wet, history across the cut, momentum and energy in free flight.
#include "granudrum/core/error.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/liquid/wetting.hpp"
#include "granudrum/parallel/mpi/distributed_simulation.hpp"
#include "granudrum/sim/drum_run.hpp"
#include "granudrum/sim/drum_setup.hpp"
#include "mpi/mpi_support.hpp"
#include "support/dem_scenes.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <string>
#include <vector>

namespace granudrum {
namespace {

using testing::allgather;
using testing::world;

class DistributedStep : public testing::RankReducedTest {};

// The quick wet example (examples/quick-wet.toml) at the size of the regression tests: 400
// particles of 40-80 um in a 0.69 mm drum, 40 in the seed granule, 100 wet in all.
Config quick_config() {
  const std::string toml = R"(
[particles]
count = 400
d_min_m = 40e-6
alpha = 2.0
seed = 7
[drum]
fill_level = 0.56
froude = 0.5
n_facets = 48
[fill]
ke_per_particle_J = 1e-16
[granulation]
enabled = true
n_granule = 40
n_wet = 100
[run]
dt_s = 4e-7
threads = 1
)";
  return parse_config(toml, "quick drum");
}

// The settled bed, made once per process (make_bed is deterministic: the same on both ranks).
const Bed& quick_bed() {
  static const Bed bed = make_bed(quick_config());
  return bed;
}

struct Scene {
  ParticleStore particles;
  SimulationParameters params;
  std::vector<Wall> walls;
};

enum class Wetness { dry, wet_global, wet_local };
const char* name(Wetness w) {
  return w == Wetness::dry ? "dry" : w == Wetness::wet_global ? "wet global" : "wet local";
}

// The quick drum, dry or with its wet particles (seed granule and free wet ones, w = 0.09), the
// bridge volumes shared in global or local mode (docs/study.md §3).
Scene drum_scene(Wetness wetness) {
  const bool wet = wetness != Wetness::dry;
  const Config config = quick_config();
  const Bed& bed = quick_bed();
  Scene s;
  s.particles = bed.particles;
  if (wet) {
    wet_particles(s.particles, config.granulation.n_granule, config.granulation.n_wet,
                  config.liquid.liquid_content, config.run.seed);
  }
  s.params = simulation_parameters(config, s.particles);
  s.params.liquid.enabled = wet;
  s.params.liquid.mode = wetness == Wetness::wet_local ? LiquidMode::Local : LiquidMode::Global;
  s.params.threads = 1;
  DrumGeometry d;
  d.diameter_m = bed.drum_diameter_m;
  d.length_m = bed.drum_length_m;
  d.n_facets = bed.drum_n_facets;
  d.omega_rad_s = omega_from_froude(0.5, d.diameter_m, 9.81);
  s.walls.push_back(make_drum_wall(d));
  return s;
}

Simulation one_rank(const Scene& s) {
  Simulation sim(s.particles, s.params);
  for (const Wall& w : s.walls)
    sim.add_wall(w);
  return sim;
}

// Particle k of the scene starts on rank k % size: every rank starts with particles all along
// the axis, and the first migration moves about half of them.
DistributedSimulation distributed(const Scene& s, DistributedSettings settings = {}) {
  const auto w = world();
  ParticleStore mine = testing::subset(s.particles, [&w](std::size_t k) {
    return static_cast<int>(k % static_cast<std::size_t>(w.size)) == w.rank;
  });
  DistributedSimulation d(MPI_COMM_WORLD, std::move(mine), s.params, std::move(settings));
  for (const Wall& wall : s.walls)
    d.add_wall(wall);
  return d;
}

struct OwnedState {
  ParticleId id = 0;
  int rank = 0;
  Vec3 position{}, velocity{}, force{};
};

// Every owned particle of every rank, by id (ids of the quick bed are 0..N-1).
std::vector<OwnedState> gather_owned(const DistributedSimulation& d) {
  const ParticleStore& p = d.simulation().particles();
  std::vector<OwnedState> mine;
  for (std::size_t i = 0; i < d.owned(); ++i)
    mine.push_back({p.id()[i], d.rank(), p.position()[i], p.velocity()[i], p.force()[i]});
  std::vector<OwnedState> all = allgather(mine);
  std::sort(all.begin(), all.end(),
            [](const OwnedState& a, const OwnedState& b) { return a.id < b.id; });
  return all;
}

// No particle lost or duplicated: the owned ids over the ranks are exactly the reference's.
void expect_each_particle_once(const std::vector<OwnedState>& all, const ParticleStore& ref) {
  ASSERT_EQ(all.size(), ref.size());
  for (std::size_t k = 0; k < all.size(); ++k) {
    EXPECT_EQ(all[k].id, static_cast<ParticleId>(k)) << "a particle lost or duplicated";
    EXPECT_LT(ref.index_of(all[k].id), ref.size());
  }
}

double worst_position_difference(const std::vector<OwnedState>& all, const ParticleStore& ref) {
  double worst = 0.0;
  for (const OwnedState& s : all)
    worst = std::max(worst, norm(s.position - ref.position()[ref.index_of(s.id)]));
  return worst;
}

// The (owner, other) ids of the bridges this rank owns, over all ranks, sorted.
std::vector<std::uint64_t> owned_bridge_keys(const Simulation& sim) {
  std::vector<std::uint64_t> keys;
  const auto ids = sim.particles().id();
  for (const WetSlot& w : sim.wet_slots()) {
    if (w.i < sim.owned_count() && sim.pair_history()[w.slot].bridged())
      keys.push_back(static_cast<std::uint64_t>(ids[w.i]) << 32 | ids[w.j]);
  }
  std::vector<std::uint64_t> all = allgather(keys);
  std::sort(all.begin(), all.end());
  return all;
}

std::vector<std::uint64_t> bridge_keys(const Simulation& sim) {
  std::vector<std::uint64_t> keys;
  const auto ids = sim.particles().id();
  for (const WetSlot& w : sim.wet_slots()) {
    if (sim.pair_history()[w.slot].bridged())
      keys.push_back(static_cast<std::uint64_t>(ids[w.i]) << 32 | ids[w.j]);
  }
  std::sort(keys.begin(), keys.end());
  return keys;
}

TEST_F(DistributedStep, FirstForcesBridgesAndContactsAreTheOneRankOnes) {
  for (const Wetness wetness : {Wetness::dry, Wetness::wet_global, Wetness::wet_local}) {
    const bool wet = wetness != Wetness::dry;
    const char* what = name(wetness);
    const Scene s = drum_scene(wetness);
    Simulation ref = one_rank(s);
    ref.prepare();
    DistributedSimulation d = distributed(s);
    d.prepare();
    const std::vector<OwnedState> all = gather_owned(d);
    expect_each_particle_once(all, ref.particles());
    // The same pair forces summed in another order (another storage order): round-off only.
    double scale = 0.0;
    for (const Vec3& f : ref.particles().force())
      scale = std::max(scale, norm(f));
    double worst = 0.0;
    for (const OwnedState& o : all)
      worst =
          std::max(worst, norm(o.force - ref.particles().force()[ref.particles().index_of(o.id)]));
    EXPECT_LE(worst, 1e-12 * scale) << what;
    EXPECT_EQ(d.pair_contacts(), ref.pair_contacts()) << what;
    // The same bridges, each owned by exactly one rank, with the same volume up to round-off
    // (the global pool is summed in another order).
    EXPECT_EQ(owned_bridge_keys(d.simulation()), bridge_keys(ref)) << what;
    const LiquidBalance lb = d.liquid_balance(), lr = ref.liquid_balance();
    EXPECT_EQ(lb.bridges, lr.bridges) << what;
    EXPECT_NEAR(lb.total(), lr.total(), 1e-13 * lr.total()) << what;
    EXPECT_NEAR(lb.in_bridges, lr.in_bridges, 1e-13 * lr.total()) << what;
    // Each bridge's volume as one rank has it: the local mode needs the bridge counts of the
    // ghosts from their owners, the global one the pool and count of every rank.
    double worst_volume = 0.0;
    const Simulation& sim = d.simulation();
    for (const WetSlot& w : sim.wet_slots()) {
      const ContactState& h = sim.pair_history()[w.slot];
      if (!h.bridged())
        continue;
      const auto slot =
          testing::pair_slot(ref, sim.particles().id()[w.i], sim.particles().id()[w.j]);
      EXPECT_TRUE(slot.has_value()); // (no ASSERT: the other rank goes on to a collective)
      if (!slot)
        continue;
      worst_volume = std::max(worst_volume,
                              std::abs(h.bridge_volume - ref.pair_history()[*slot].bridge_volume));
    }
    EXPECT_LE(worst_volume, 1e-13 * lr.total()) << what;
    if (wet) {
      EXPECT_GT(lr.bridges, 50u); // the seed granule's bridges
      // Bridges across the cut: some owned-ghost pair of this rank is bridged.
      std::size_t crossing = 0;
      for (const WetSlot& w : d.simulation().wet_slots()) {
        const bool cross = w.i >= d.owned() || w.j >= d.owned();
        crossing += cross && d.simulation().pair_history()[w.slot].bridged() ? 1 : 0;
      }
      EXPECT_GT(testing::sum_over_ranks(crossing), 0u) << "no bridge crosses the cut";
    }
  }
}

TEST_F(DistributedStep, QuickDrumRunsAsOnOneRank) {
  // Bound on the particle positions after 300 steps (0.12 ms), from one rank's. The sweep
  // handles the pairs in another order (those across the cut first) and the forces are summed
  // in another order, so the runs part at the level of the sweep's splitting error and then
  // diverge chaotically, exactly as two thread counts of one process do (docs/ARCHITECTURE.md):
  // measured on this scene, distributed vs one rank 3.7e-8 m dry and 1.6e-7 m wet, two threads
  // vs one 2.5e-8 m and 1.6e-7 m. Bounds: 2e-3 d_min dry, 1e-2 d_min wet (d_min = 40 um).
  constexpr std::uint64_t steps = 300;
  for (const Wetness wetness : {Wetness::dry, Wetness::wet_global, Wetness::wet_local}) {
    const bool wet = wetness != Wetness::dry;
    const char* what = name(wetness);
    const Scene s = drum_scene(wetness);
    Simulation ref = one_rank(s);
    ref.prepare();
    DistributedSimulation d = distributed(s);
    d.prepare();
    const double liquid0 = d.liquid_balance().total();
    double worst_liquid = 0.0;
    for (std::uint64_t k = 0; k < steps; ++k) {
      ref.step();
      d.step();
      if (wet && k % 25 == 0)
        worst_liquid = std::max(worst_liquid, std::abs(d.liquid_balance().total() - liquid0));
    }
    const std::vector<OwnedState> all = gather_owned(d);
    expect_each_particle_once(all, ref.particles());
    const double w = worst_position_difference(all, ref.particles());
    const double d_min = 2.0 * ref.particles().min_radius();
    RecordProperty(std::string(what) + " max_position_difference_m", fmt::format("{:.3g}", w));
    EXPECT_LT(w, (wet ? 1e-2 : 2e-3) * d_min) << what << ": " << w << " m";
    EXPECT_GT(d.stats().rebuilds, 0u);
    EXPECT_LT(d.stats().imbalance, 1.1);
    if (wet) {
      // Liquid conserved by the distributed bookkeeping (each bridge once, by its owner) to
      // round-off, as on one rank (docs/models.md: 1e-12).
      EXPECT_LE(worst_liquid, 1e-12 * liquid0);
      const std::vector<std::uint64_t> keys = owned_bridge_keys(d.simulation());
      EXPECT_TRUE(std::adjacent_find(keys.begin(), keys.end()) == keys.end())
          << "a bridge counted twice";
      // The same bridges but for the odd one whose forming or breaking the parted trajectories
      // put a step apart.
      const std::vector<std::uint64_t> ref_keys = bridge_keys(ref);
      std::vector<std::uint64_t> differ;
      std::set_symmetric_difference(keys.begin(), keys.end(), ref_keys.begin(), ref_keys.end(),
                                    std::back_inserter(differ));
      EXPECT_LE(differ.size(), 2u);
      EXPECT_EQ(d.liquid_balance().bridges, keys.size());
    }
  }
}

// One wet pair (25 and 15 um, in contact with a bridge) rolling down an incline along the axis
// across a fixed cut; floor y = 0, gravity tilted 20 degrees toward +z.
Scene rolling_pair_scene() {
  Scene s;
  const double rho = 3500.0, ra = 25e-6, rb = 15e-6, z0 = 480e-6, v0 = 0.2;
  const double dx = std::sqrt((ra + rb) * (ra + rb) - (ra - rb) * (ra - rb)) - 0.05e-6;
  s.particles.add_with_id(2, Vec3{0.0, ra, z0}, ra, testing::sphere_mass(ra, rho));
  s.particles.add_with_id(1, Vec3{dx, rb, z0}, rb, testing::sphere_mass(rb, rho));
  for (std::size_t i = 0; i < 2; ++i) {
    const double r = s.particles.radius()[i];
    s.particles.velocity()[i] = {0.0, 0.0, v0};
    s.particles.angular_velocity()[i] = {v0 / r, 0.0, 0.0}; // rolling
    s.particles.wet()[i] = 1;
    s.particles.liquid_volume()[i] = 0.09 * 4.0 / 3.0 * pi * r * r * r;
  }
  s.params.dt = 2e-7;
  s.params.skin = 2e-6;
  s.params.threads = 1;
  const double theta = 20.0 * pi / 180.0;
  s.params.gravity = {0.0, -9.81 * std::cos(theta), 9.81 * std::sin(theta)};
  s.params.liquid.enabled = true;
  FacetMesh floor;
  floor.add_polygon(testing::square_y(-300e-6, 300e-6, 0.0, 1000e-6));
  s.walls.push_back(testing::make_wall(std::move(floor), "floor"));
  return s;
}

TEST_F(DistributedStep, AContactAndABridgeKeepTheirHistoryAcrossTheCut) {
  if (world().size != 2)
    GTEST_SKIP() << "needs two ranks";
  const Scene s = rolling_pair_scene();
  Simulation ref = one_rank(s);
  ref.prepare();
  DistributedSettings settings;
  settings.initial_cuts_m = {500e-6};
  settings.rebalance_threshold = 1e9; // the cut stays where it is
  DistributedSimulation d = distributed(s, settings);
  d.prepare();
  const ParticleId a = 2, b = 1; // a owns the pair (larger radius)
  struct PairView {
    int owner_rank = -1;
    ContactState state;
    ContactState wall_state; // a's floor contact
  };
  // The pair's record as the rank owning a holds it (VerletList::owns), gathered to all ranks.
  const auto distributed_pair = [&] {
    const Simulation& sim = d.simulation();
    std::vector<PairView> mine;
    const std::size_t ia = sim.particles().index_of(a);
    if (ia < d.owned()) {
      PairView v;
      v.owner_rank = d.rank();
      if (const auto slot = testing::pair_slot(sim, a, b))
        v.state = sim.pair_history()[*slot];
      if (const auto ws = testing::wall_slot(sim, a, 0, 0))
        v.wall_state = sim.wall_history()[*ws];
      mine.push_back(v);
    }
    const std::vector<PairView> all = allgather(mine);
    return all.size() == 1 ? all.front() : PairView{};
  };
  const auto reference_pair = [&] {
    PairView v;
    if (const auto slot = testing::pair_slot(ref, a, b))
      v.state = ref.pair_history()[*slot];
    if (const auto ws = testing::wall_slot(ref, a, 0, 0))
      v.wall_state = ref.wall_history()[*ws];
    return v;
  };
  EXPECT_EQ(distributed_pair().owner_rank, 0);
  double worst_spring = 0.0, spring_scale = 0.0, worst_wall = 0.0, worst_volume = 0.0;
  int crossed_at = -1;
  constexpr int steps = 1500;
  for (int k = 1; k <= steps; ++k) {
    ref.step();
    d.step();
    const PairView got = distributed_pair(), want = reference_pair();
    ASSERT_GE(got.owner_rank, 0);
    if (crossed_at < 0 && got.owner_rank == 1)
      crossed_at = k;
    EXPECT_EQ(got.state.flags, want.state.flags) << "step " << k;
    worst_spring =
        std::max(worst_spring, norm(got.state.tangential_spring - want.state.tangential_spring));
    spring_scale = std::max(spring_scale, norm(want.state.tangential_spring));
    worst_wall = std::max(
        worst_wall, norm(got.wall_state.tangential_spring - want.wall_state.tangential_spring));
    worst_volume =
        std::max(worst_volume, std::abs(got.state.bridge_volume - want.state.bridge_volume));
    EXPECT_EQ(got.state.bridge_age, want.state.bridge_age) << "step " << k;
  }
  // The owner crossed during the run, and every history lived through it: the spring and the
  // bridge as one rank has them (a reset spring or a new bridge would differ by its whole
  // value), the bridge as old as the run.
  EXPECT_GT(crossed_at, 10);
  EXPECT_LT(crossed_at, steps - 10);
  const PairView end = distributed_pair();
  EXPECT_TRUE(end.state.touching() && end.state.bridged());
  EXPECT_GT(norm(end.state.tangential_spring), 1e-3 * spring_scale);
  EXPECT_GT(spring_scale, 0.0);
  EXPECT_LE(worst_spring, 1e-9 * spring_scale);
  EXPECT_LE(worst_wall, 1e-9 * norm(reference_pair().wall_state.tangential_spring));
  EXPECT_LE(worst_volume, 1e-12 * ref.liquid_balance().total());
  EXPECT_NEAR(end.state.bridge_age, steps * s.params.dt, 2.0 * s.params.dt);
  EXPECT_GT(d.stats().rebuilds, 5u);
  EXPECT_EQ(d.stats().rebalances, 0u);
  RecordProperty("crossed_at_step", crossed_at);
  RecordProperty("max_spring_difference_m", fmt::format("{:.3g}", worst_spring));
}

TEST_F(DistributedStep, TheRollingTorqueKeepsItsHistoryAcrossTheCut) {
  // The same pair with rolling resistance (mu_r = 0.1 for the pair and the floor; tan(20 deg) =
  // 0.36 > mu_r, so it rolls on across the cut): the rolling torque of the pair and of a's floor
  // contact, carried by the history records, follow the one-rank ones to round-off.
  if (world().size != 2)
    GTEST_SKIP() << "needs two ranks";
  Scene s = rolling_pair_scene();
  s.params.particle.rolling_friction = 0.1;
  s.params.wall.rolling_friction = 0.1;
  Simulation ref = one_rank(s);
  ref.prepare();
  DistributedSettings settings;
  settings.initial_cuts_m = {500e-6};
  settings.rebalance_threshold = 1e9;
  DistributedSimulation d = distributed(s, settings);
  d.prepare();
  const ParticleId a = 2, b = 1;
  // The torques (pair, a's floor contact) as the rank owning a holds them, gathered to all.
  const auto distributed_torques = [&] {
    const Simulation& sim = d.simulation();
    std::vector<std::array<Vec3, 2>> mine;
    if (sim.particles().index_of(a) < d.owned()) {
      std::array<Vec3, 2> t{};
      if (const auto slot = testing::pair_slot(sim, a, b))
        t[0] = sim.pair_sweep(*slot).rolling_torque;
      if (const auto ws = testing::wall_slot(sim, a, 0, 0))
        t[1] = sim.wall_sweep(*ws).rolling_torque;
      mine.push_back(t);
    }
    const auto all = allgather(mine);
    return all.size() == 1 ? all.front() : std::array<Vec3, 2>{};
  };
  const auto owner_rank = [&] {
    const std::vector<int> r =
        allgather(d.simulation().particles().index_of(a) < d.owned() ? std::vector<int>{d.rank()}
                                                                     : std::vector<int>{});
    return r.size() == 1 ? r.front() : -1;
  };
  double worst = 0.0, scale = 0.0;
  int crossed_at = -1;
  constexpr int steps = 1500;
  for (int k = 1; k <= steps; ++k) {
    ref.step();
    d.step();
    const auto got = distributed_torques();
    Vec3 want_pair{}, want_wall{};
    if (const auto slot = testing::pair_slot(ref, a, b))
      want_pair = ref.pair_sweep(*slot).rolling_torque;
    if (const auto ws = testing::wall_slot(ref, a, 0, 0))
      want_wall = ref.wall_sweep(*ws).rolling_torque;
    worst = std::max({worst, norm(got[0] - want_pair), norm(got[1] - want_wall)});
    scale = std::max({scale, norm(want_pair), norm(want_wall)});
    if (crossed_at < 0 && owner_rank() == 1)
      crossed_at = k;
  }
  EXPECT_GT(crossed_at, 10);
  EXPECT_LT(crossed_at, steps - 10);
  EXPECT_GT(scale, 0.0);
  const auto end = distributed_torques();
  EXPECT_GT(norm(end[1]), 1e-3 * scale); // the floor contact's torque lived through the crossing
  EXPECT_LE(worst, 1e-9 * scale);
  RecordProperty("max_rolling_torque_difference_N_m", fmt::format("{:.3g}", worst));
}

// A cloud of 600 particles (radii 5, 15, 25 um) with random velocities in free flight under
// gravity, no walls: elastic frictionless contacts (gamma = 0, mu = 0).
Scene cloud_scene() {
  Scene s;
  Rng rng(2024);
  const double rho = 3500.0, spacing = 52e-6;
  const std::array<double, 3> radii = {5e-6, 15e-6, 25e-6};
  ParticleId id = 0;
  for (int ix = 0; ix < 6; ++ix) {
    for (int iy = 0; iy < 6; ++iy) {
      for (int iz = 0; iz < 16; ++iz) {
        const double r = radii[rng.uniform() < 0.5 ? 1 : (rng.uniform() < 0.5 ? 0 : 2)];
        const Vec3 x{ix * spacing, iy * spacing, iz * spacing};
        s.particles.add_with_id(id++, x, r, testing::sphere_mass(r, rho));
        const std::size_t i = s.particles.size() - 1;
        s.particles.velocity()[i] = {rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1),
                                     rng.uniform(-0.1, 0.1)};
      }
    }
  }
  s.params.dt = 1e-7;
  s.params.skin = 1e-6;
  s.params.threads = 1;
  s.params.particle.gamma_n = s.params.particle.gamma_t = 0.0;
  s.params.particle.tangential.mu = 0.0;
  return s;
}

TEST_F(DistributedStep, MomentumFollowsGravityExactlyAndEnergyIsKeptInFreeFlight) {
  const Scene s = cloud_scene();
  Simulation ref = one_rank(s);
  ref.prepare();
  DistributedSimulation d = distributed(s);
  d.prepare();
  double mass = 0.0, momentum_scale = 0.0;
  for (std::size_t i = 0; i < s.particles.size(); ++i) {
    mass += s.particles.mass()[i];
    momentum_scale += s.particles.mass()[i] * norm(s.particles.velocity()[i]);
  }
  const Vec3 p0 = d.momentum();
  const double e0 = d.energies().total();
  constexpr int steps = 2000;
  double worst_momentum = 0.0, worst_energy = 0.0, worst_energy_ref = 0.0;
  for (int k = 1; k <= steps; ++k) {
    d.step();
    ref.step();
    if (k % 100 == 0) {
      const Vec3 expected = p0 + s.params.gravity * (mass * k * s.params.dt);
      worst_momentum = std::max(worst_momentum, norm(d.momentum() - expected));
      worst_energy = std::max(worst_energy, std::abs(d.energies().total() - e0));
      worst_energy_ref = std::max(worst_energy_ref, std::abs(ref.energies().total() - e0));
    }
  }
  EXPECT_GT(d.pair_contacts() + ref.pair_contacts(), 0u);
  // sum m v changes by M g dt per step exactly but for round-off: every pair impulse, the
  // forces of a pair across the cut included, is applied opposite on its two particles.
  EXPECT_LE(worst_momentum, 1e-13 * momentum_scale);
  // Energy: velocity-Verlet with elastic frictionless contacts keeps it to O(dt^2) (measured
  // 1.6e-5 of the total on one rank and on two); the same drift as one rank.
  EXPECT_LE(worst_energy, 1e-4 * e0) << "one rank: " << worst_energy_ref;
  EXPECT_LE(worst_energy, 1.5 * worst_energy_ref + 1e-9 * e0);
  RecordProperty("energy_drift_J", fmt::format("{:.3g}", worst_energy));
  RecordProperty("energy_drift_one_rank_J", fmt::format("{:.3g}", worst_energy_ref));
}

// The ranks have no substeps of the sweep yet: a run that asks for them is refused with the key
// and what to do, not run without them.
TEST_F(DistributedStep, SubstepsOfTheSweepAreRefusedOnRanks) {
  Scene s = cloud_scene();
  s.params.sweep_substeps = 3;
  try {
    DistributedSimulation d = distributed(s);
    FAIL() << "a distributed run with run.sweep_substeps = 3 was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("run.sweep_substeps = 3"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("one process"), std::string::npos) << e.what();
  }
}

} // namespace
} // namespace granudrum
