// Probe and random wetting of the settled bed (docs/study.md §7, liquid/wetting.hpp), checked
// against quantities recomputed here from the bed itself: the mass-weighted centre, the distances
// of the centres from it, V_l = w V_g, and the counts N_g0 and N_w.
#include "granudrum/core/error.hpp"
#include "granudrum/core/rng.hpp"
#include "granudrum/liquid/wetting.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <set>
#include <vector>

namespace granudrum {
namespace {

constexpr double rho = 3500.0;

// A bed of n spheres of radii 5..25 um (size ratio 5) at random, non-overlapping-ish positions
// in a lower half-box, with no symmetry that could tie the probe distances.
ParticleStore make_bed(std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  ParticleStore p;
  const double cell = 55e-6;
  const std::size_t per_row = 10;
  for (std::size_t k = 0; k < n; ++k) {
    const double ix = static_cast<double>(k % per_row);
    const double iz = static_cast<double>((k / per_row) % per_row);
    const double iy = static_cast<double>(k / (per_row * per_row));
    const Vec3 jitter{rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5};
    const double r = 5e-6 + 20e-6 * rng.uniform();
    p.add(Vec3{ix * cell, iy * cell, iz * cell} + jitter * 4e-6, r, rho);
  }
  return p;
}

Vec3 centre_of_mass(const ParticleStore& p) {
  Vec3 c{};
  double m = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    c += p.position()[k] * p.mass()[k];
    m += p.mass()[k];
  }
  return c / m;
}

std::set<ParticleId> as_set(const std::vector<ParticleId>& v) {
  return {v.begin(), v.end()};
}

TEST(Wetting, ProbeHoldsExactlyTheGranuleAndTheOthersAreOutside) {
  ParticleStore bed = make_bed(500, 11);
  const std::size_t n_g0 = 100, n_w = 300;
  const double w = 0.09;
  const WettingResult res = wet_particles(bed, n_g0, n_w, w, 42);
  ASSERT_EQ(res.granule.size(), n_g0);
  ASSERT_EQ(res.free_wet.size(), n_w - n_g0);
  const Vec3 com = centre_of_mass(bed);

  // Exactly N_g0 centres lie within the probe radius, and they are the granule.
  std::set<ParticleId> inside;
  for (std::size_t k = 0; k < bed.size(); ++k) {
    if (norm(bed.position()[k] - com) <= res.probe_radius_m)
      inside.insert(bed.id()[k]);
  }
  EXPECT_EQ(inside.size(), n_g0);
  EXPECT_EQ(inside, as_set(res.granule));
  // They are the N_g0 centres nearest the centre of mass, listed nearest first.
  for (std::size_t q = 1; q < res.granule.size(); ++q) {
    const double a = norm(bed.position()[bed.index_of(res.granule[q - 1])] - com);
    const double b = norm(bed.position()[bed.index_of(res.granule[q])] - com);
    EXPECT_LE(a, b);
  }

  // The free wet particles: distinct, none in the granule, all outside the probe.
  const std::set<ParticleId> free_set = as_set(res.free_wet);
  EXPECT_EQ(free_set.size(), n_w - n_g0) << "free wet ids repeat";
  for (ParticleId id : res.free_wet) {
    EXPECT_EQ(inside.count(id), 0u);
    EXPECT_GT(norm(bed.position()[bed.index_of(id)] - com), res.probe_radius_m);
  }

  // Wet flags and liquid: V_l = w V_g on the N_w wet particles, none on the others.
  std::size_t wet_count = 0;
  double total = 0.0;
  for (std::size_t k = 0; k < bed.size(); ++k) {
    const ParticleId id = bed.id()[k];
    const bool should_be_wet = inside.count(id) != 0 || free_set.count(id) != 0;
    EXPECT_EQ(bed.wet()[k] != 0, should_be_wet);
    const double r = bed.radius()[k];
    const double v_g = 4.0 / 3.0 * std::numbers::pi * r * r * r;
    if (should_be_wet) {
      ++wet_count;
      EXPECT_NEAR(bed.liquid_volume()[k], w * v_g, 1e-14 * w * v_g); // round-off only
      total += w * v_g;
    } else {
      EXPECT_EQ(bed.liquid_volume()[k], 0.0);
    }
  }
  EXPECT_EQ(wet_count, n_w);
  EXPECT_NEAR(res.total_liquid_m3, total, 1e-12 * total);
}

TEST(Wetting, SameBedAndSeedGiveTheSameSetAlsoAfterPermutation) {
  ParticleStore a = make_bed(400, 5);
  ParticleStore b = make_bed(400, 5);
  ParticleStore c = make_bed(400, 5);
  // Reverse and shuffle the storage of c: ids follow the particles.
  std::vector<std::size_t> order(c.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  Rng rng(99);
  for (std::size_t k = order.size() - 1; k > 0; --k)
    std::swap(order[k], order[rng.below(k + 1)]);
  c.permute(order);
  ASSERT_NE(c.id()[0], a.id()[0]) << "the permutation must change the storage order";

  const WettingResult ra = wet_particles(a, 50, 150, 0.09, 7);
  const WettingResult rb = wet_particles(b, 50, 150, 0.09, 7);
  const WettingResult rc = wet_particles(c, 50, 150, 0.09, 7);
  EXPECT_EQ(ra.granule, rb.granule);
  EXPECT_EQ(ra.free_wet, rb.free_wet);
  EXPECT_EQ(ra.granule, rc.granule);
  EXPECT_EQ(ra.free_wet, rc.free_wet);
  EXPECT_EQ(ra.probe_radius_m, rc.probe_radius_m);
  // The flags and volumes follow the particles, not the storage slots.
  for (std::size_t k = 0; k < c.size(); ++k) {
    const std::size_t ka = a.index_of(c.id()[k]);
    EXPECT_EQ(c.wet()[k], a.wet()[ka]);
    EXPECT_EQ(c.liquid_volume()[k], a.liquid_volume()[ka]);
  }
}

TEST(Wetting, DifferentSeedsDrawDifferentFreeParticlesButTheSameGranule) {
  ParticleStore a = make_bed(400, 5);
  ParticleStore b = make_bed(400, 5);
  const WettingResult ra = wet_particles(a, 50, 150, 0.09, 1);
  const WettingResult rb = wet_particles(b, 50, 150, 0.09, 2);
  EXPECT_EQ(ra.granule, rb.granule); // the probe does not depend on the seed
  EXPECT_NE(as_set(ra.free_wet), as_set(rb.free_wet));
}

TEST(Wetting, FreeWetParticlesAreDrawnUniformlyAmongTheRest) {
  // Over S seeds each of the N - N_g0 particles outside the probe should be drawn with
  // probability p = (N_w - N_g0)/(N - N_g0). With N = 200, N_g0 = 20, N_w = 60 and S = 3000,
  // the expected count is 3000 * 40/180 = 666.7 with standard deviation sqrt(S p (1 - p)) = 22.8.
  // The seeds are fixed, so the test is deterministic; the bound of 6 standard deviations
  // (137) would be crossed by chance with probability ~1e-7 per particle for a uniform draw,
  // while a draw that favoured, say, low ids or near particles would exceed it by far.
  const std::size_t n = 200, n_g0 = 20, n_w = 60, seeds = 3000;
  const ParticleStore base = make_bed(n, 3);
  std::vector<int> count(n, 0);
  std::set<ParticleId> granule;
  for (std::size_t s = 0; s < seeds; ++s) {
    ParticleStore bed = base;
    const WettingResult res = wet_particles(bed, n_g0, n_w, 0.09, 1000 + s);
    if (s == 0)
      granule = as_set(res.granule);
    for (ParticleId id : res.free_wet)
      ++count[id];
  }
  const double p = static_cast<double>(n_w - n_g0) / static_cast<double>(n - n_g0);
  const double expected = static_cast<double>(seeds) * p;
  const double sd = std::sqrt(static_cast<double>(seeds) * p * (1.0 - p));
  for (ParticleId id = 0; id < n; ++id) {
    if (granule.count(id)) {
      EXPECT_EQ(count[id], 0) << "a granule particle was drawn as free wet";
    } else {
      EXPECT_NEAR(count[id], expected, 6.0 * sd) << "particle " << id;
    }
  }
}

TEST(Wetting, ErrorsForImpossibleCounts) {
  ParticleStore bed = make_bed(100, 1);
  EXPECT_THROW(wet_particles(bed, 60, 50, 0.09, 1), Error);  // N_g0 > N_w
  EXPECT_THROW(wet_particles(bed, 10, 101, 0.09, 1), Error); // N_w > N
  EXPECT_THROW(wet_particles(bed, 10, 50, -0.1, 1), Error);  // negative liquid content
  // The limits themselves are allowed: the whole bed wet, and N_g0 = N_w.
  ParticleStore all = make_bed(100, 1);
  const WettingResult r = wet_particles(all, 100, 100, 0.09, 1);
  EXPECT_EQ(r.granule.size(), 100u);
  EXPECT_TRUE(r.free_wet.empty());
  EXPECT_EQ(std::count(all.wet().begin(), all.wet().end(), std::uint8_t{1}), 100);
}

} // namespace
} // namespace granudrum

namespace granudrum {
namespace {

TEST(Wetting, FreeWetParticlesNeverTouchTheGranule) {
  // A dense simple-cubic lattice of slightly overlapping spheres: many particles touch the
  // probe's particles, and none of them may be drawn as a free wet particle.
  ParticleStore p;
  const double r = 5e-6, a = 2 * r * 0.999;
  for (int i = 0; i < 12; ++i)
    for (int j = 0; j < 12; ++j)
      for (int k = 0; k < 12; ++k)
        p.add({a * i, a * j, a * k}, r, 3500.0);
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    ParticleStore q = p;
    const WettingResult w = wet_particles(q, 100, 400, 0.09, seed);
    for (ParticleId f : w.free_wet) {
      const Vec3 xf = q.position()[q.index_of(f)];
      for (ParticleId g : w.granule) {
        EXPECT_GT(norm(xf - q.position()[q.index_of(g)]), 2 * r)
            << "free " << f << " touches " << g;
      }
    }
  }
}

} // namespace
} // namespace granudrum
