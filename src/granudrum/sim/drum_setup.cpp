// Drum wall, sizing and filling.
#include "granudrum/sim/drum_setup.hpp"

#include "granudrum/analysis/bed_measures.hpp"
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/walls/drum_mesh.hpp"
#include "granudrum/walls/stl_reader.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <unordered_map>

namespace granudrum {

double omega_from_froude(double froude, double diameter_m, double gravity_m_s2) {
  if (!(froude > 0.0) || !(diameter_m > 0.0) || !(gravity_m_s2 > 0.0)) {
    throw Error(fmt::format(
        "Froude number ({}), drum diameter ({} m) and gravity ({} m/s^2) must be positive", froude,
        diameter_m, gravity_m_s2));
  }
  return std::sqrt(2.0 * gravity_m_s2 * froude / diameter_m); // Fr = omega^2 d_c / (2 g)
}

double rotations(double omega_rad_s, double time_s) {
  return std::abs(omega_rad_s) * time_s / (2.0 * pi);
}

Wall make_drum_wall(const DrumGeometry& drum) {
  Wall w;
  w.name = "drum";
  w.mesh = drum.stl_file.empty()
               ? make_drum_mesh(drum.diameter_m, drum.length_m, drum.n_facets, true)
               : read_stl(drum.stl_file, drum.stl_scale_to_m);
  w.motion = RigidRotation({0.0, 0.0, 0.0}, {0.0, 0.0, 1.0}, drum.omega_rad_s);
  return w;
}

double drum_diameter_for_fill(double solid_volume_m3, double fill_level, double packing_fraction,
                              std::optional<double> length_m) {
  if (!(fill_level > 0.0 && fill_level < 2.0))
    throw Error(fmt::format("fill level s_f = {} must be in (0, 2)", fill_level));
  if (!(packing_fraction > 0.0 && packing_fraction < 1.0)) {
    throw Error(fmt::format("packing fraction {} must be in (0, 1)", packing_fraction));
  }
  // Bed cross-section = segment of height h = s_f R: area R^2 a(s_f).
  const double a = circular_segment_area(1.0, fill_level);
  const double bed_volume = solid_volume_m3 / packing_fraction;
  if (length_m)
    return 2.0 * std::sqrt(bed_volume / (a * *length_m));
  return 2.0 * std::cbrt(bed_volume / (2.0 * a)); // L = d_c = 2R: V = R^2 a 2R
}

namespace {

// Uniform hash grid for the insertion overlap test.
class InsertionGrid {
public:
  explicit InsertionGrid(double cell) : cell_(cell) {}
  bool overlaps(const Vec3& p, double r, std::span<const Vec3> pos,
                std::span<const double> rad) const {
    const auto c = key_of(p);
    for (long dx = -1; dx <= 1; ++dx)
      for (long dy = -1; dy <= 1; ++dy)
        for (long dz = -1; dz <= 1; ++dz) {
          const auto it = cells_.find(pack(c[0] + dx, c[1] + dy, c[2] + dz));
          if (it == cells_.end())
            continue;
          for (std::size_t j : it->second) {
            const double s = r + rad[j];
            if (norm2(p - pos[j]) < s * s)
              return true;
          }
        }
    return false;
  }
  void insert(const Vec3& p, std::size_t index) {
    const auto c = key_of(p);
    cells_[pack(c[0], c[1], c[2])].push_back(index);
  }

private:
  std::array<long, 3> key_of(const Vec3& p) const {
    return {static_cast<long>(std::floor(p.x / cell_)), static_cast<long>(std::floor(p.y / cell_)),
            static_cast<long>(std::floor(p.z / cell_))};
  }
  static std::uint64_t pack(long x, long y, long z) {
    const auto u = [](long v) { return static_cast<std::uint64_t>(v + (1L << 20)) & 0x1fffffULL; };
    return (u(x) << 42) | (u(y) << 21) | u(z);
  }
  double cell_;
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> cells_;
};

double kinetic_energy_per_particle(const ParticleStore& p) {
  const auto v = p.velocity();
  const auto w = p.angular_velocity();
  const auto m = p.mass();
  const auto ii = p.inv_inertia();
  double e = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    e += 0.5 * m[i] * norm2(v[i]);
    if (ii[i] > 0.0)
      e += 0.5 * norm2(w[i]) / ii[i];
  }
  return p.empty() ? 0.0 : e / static_cast<double>(p.size());
}

// The still drum of a fill, checked against the largest particle, and where particles go in.
struct FillSpace {
  DrumGeometry still;
  double R = 0.0;     // drum radius
  double R_in = 0.0;  // inscribed radius of the facetted drum
  double d_max = 0.0; // largest particle diameter
  double y_low = 0.0; // particles are inserted above this height
};

FillSpace fill_space(const FillParameters& params, const std::vector<double>& diameters) {
  if (diameters.empty())
    throw Error("fill: no particles to insert (particles.count = 0)");
  FillSpace space;
  space.still = params.drum;
  space.still.omega_rad_s = 0.0; // the drum stands still while it is filled
  space.R = 0.5 * space.still.diameter_m;
  space.R_in = drum_inscribed_radius(space.still.diameter_m, space.still.n_facets);
  space.d_max = *std::max_element(diameters.begin(), diameters.end());
  if (space.d_max >= std::min(space.R_in, 0.5 * space.still.length_m)) {
    throw Error(fmt::format(
        "fill: the largest particle ({} m) does not fit the drum (inscribed radius {} m, "
        "length {} m); make the drum larger",
        space.d_max, space.R_in, space.still.length_m));
  }
  const double f = std::clamp(params.insertion_height_fraction, 0.05, 1.0);
  space.y_low = space.R * (1.0 - 2.0 * f);
  return space;
}

SimulationParameters fill_simulation_parameters(const FillParameters& params,
                                                const FillSpace& space) {
  SimulationParameters sim_params = params.sim;
  sim_params.container = SimulationParameters::Container{space.R, 0.0, space.still.length_m};
  return sim_params;
}

// A fill: batches of particles, the largest first, inserted where they fit above the bed and
// left to fall (pour), then steps until the bed is still (settle).
class Filler {
public:
  Filler(const FillParameters& params, const std::vector<double>& diameters,
         const std::function<void(const FillProgress&)>& progress)
      : params_(params), diameters_(diameters), progress_(progress),
        space_(fill_space(params, diameters)), order_(diameters.size()), rng_(params.seed),
        sim_(ParticleStore{}, fill_simulation_parameters(params, space_), /*allow_empty=*/true),
        fall_time_(std::sqrt(2.0 * (space_.R - space_.y_low) /
                             std::max(1e-12, norm(params.sim.gravity)))) {
    for (std::size_t k = 0; k < order_.size(); ++k)
      order_[k] = k;
    std::stable_sort(order_.begin(), order_.end(),
                     [&](std::size_t a, std::size_t b) { return diameters[a] > diameters[b]; });
    sim_.add_wall(make_drum_wall(space_.still));
  }

  void pour();
  double settle();
  FillResult result(double ke);

private:
  std::uint64_t steps_for(double t) const {
    return static_cast<std::uint64_t>(std::ceil(t / params_.sim.dt));
  }
  // The fill's stretches of steps are long (a batch falls for thousands of steps, on a large bed
  // for minutes): a stop request is looked at before every step.
  void check_stop() const {
    if (params_.stop_requested && params_.stop_requested->load()) {
      throw FillStopped(fmt::format("the fill was stopped on request at t = {:.4g} s simulated "
                                    "({} of {} particles inserted); nothing was written",
                                    sim_.time(), next_, order_.size()));
    }
  }
  void run_steps(std::uint64_t steps) {
    for (std::uint64_t s = 0; s < steps; ++s) {
      check_stop();
      sim_.step();
    }
  }
  void insert_batch();
  bool place(double r, InsertionGrid& grid);

  const FillParameters& params_;
  const std::vector<double>& diameters_;
  const std::function<void(const FillProgress&)>& progress_;
  const FillSpace space_;
  std::vector<std::size_t> order_; // particle indices, largest first
  Rng rng_;
  Simulation sim_;
  const double fall_time_;
  std::size_t next_ = 0; // in order_: the next particle to insert
};

void Filler::pour() {
  int stalled_batches = 0;
  while (next_ < order_.size()) {
    const std::size_t before = next_;
    insert_batch();
    sim_.invalidate_lists();
    if (next_ == before) {
      if (++stalled_batches > 20) {
        throw Error(
            fmt::format("fill: could not insert particle {} of {} (no free space after pouring); "
                        "make the drum larger (drum.diameter_m or a smaller drum.fill_level)",
                        next_ + 1, order_.size()));
      }
    } else {
      stalled_batches = 0;
    }
    if (next_ < order_.size()) {
      run_steps(steps_for(0.5 * fall_time_)); // let this batch fall out of the way
      if (progress_)
        progress_(
            {sim_.time(), next_, order_.size(), kinetic_energy_per_particle(sim_.particles())});
    }
  }
}

// Inserts as many of the remaining particles as fit above the current bed.
void Filler::insert_batch() {
  const ParticleStore& p = sim_.particles();
  InsertionGrid grid(space_.d_max);
  for (std::size_t k = 0; k < p.size(); ++k)
    grid.insert(p.position()[k], k);
  std::size_t failures = 0;
  while (next_ < order_.size() && failures < 50) {
    check_stop(); // a batch of a large bed inserts for seconds
    if (place(0.5 * diameters_[order_[next_]], grid)) {
      ++next_;
      failures = 0;
    } else {
      ++failures;
    }
  }
}

// Up to 200 random tries at a place for a particle of radius r that overlaps nothing.
bool Filler::place(double r, InsertionGrid& grid) {
  ParticleStore& p = sim_.particles();
  for (int attempt = 0; attempt < 200; ++attempt) {
    const double rho_max = space_.R_in - r;
    const double rr = rho_max * std::sqrt(rng_.uniform());
    const double phi = rng_.uniform(0.0, 2.0 * pi);
    const Vec3 c{rr * std::cos(phi), rr * std::sin(phi),
                 rng_.uniform(r, space_.still.length_m - r)};
    if (c.y - r < space_.y_low)
      continue;
    if (grid.overlaps(c, r, p.position(), p.radius()))
      continue;
    p.add(c, r, params_.density_kg_m3);
    grid.insert(c, p.size() - 1);
    return true;
  }
  return false;
}

// Steps until the mean kinetic energy per particle is below the threshold; returns it.
double Filler::settle() {
  const std::uint64_t check_every = std::max<std::uint64_t>(100, steps_for(1e-4));
  const double time_limit = sim_.time() + params_.max_time_s;
  double ke = kinetic_energy_per_particle(sim_.particles());
  run_steps(steps_for(0.5 * fall_time_));
  while (true) {
    ke = kinetic_energy_per_particle(sim_.particles());
    if (progress_)
      progress_({sim_.time(), next_, order_.size(), ke});
    if (ke < params_.ke_per_particle_J)
      break;
    if (sim_.time() > time_limit) {
      throw Error(fmt::format(
          "fill: the bed did not settle within fill.max_time_s = {} s (kinetic energy per "
          "particle {:.3g} J > fill.ke_per_particle_J = {:.3g} J); raise max_time_s or the "
          "threshold, or add damping",
          params_.max_time_s, ke, params_.ke_per_particle_J));
    }
    run_steps(check_every);
  }
  return ke;
}

FillResult Filler::result(double ke) {
  FillResult result;
  result.settled = true;
  result.time_s = sim_.time();
  result.steps = sim_.step_count();
  result.ke_per_particle_J = ke;
  result.particles = sim_.particles();
  const auto pos = result.particles.position();
  const auto rad = result.particles.radius();
  result.bed_height_m = bed_height(pos, rad, space_.R);
  result.fill_level = fill_level(result.bed_height_m, space_.still.diameter_m);
  try {
    result.packing_fraction = packing_fraction(pos, rad, space_.R, space_.still.length_m,
                                               result.bed_height_m, space_.d_max);
  } catch (const Error&) {
    result.packing_fraction = 0.0; // bed too thin for an interior estimate
  }
  return result;
}

} // namespace

FillResult fill_drum(const FillParameters& params, const std::vector<double>& diameters,
                     const std::function<void(const FillProgress&)>& progress) {
  Filler filler(params, diameters, progress);
  filler.pour();
  const double ke = filler.settle();
  return filler.result(ke);
}

} // namespace granudrum
