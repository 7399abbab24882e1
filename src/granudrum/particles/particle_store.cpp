// ParticleStore implementation: adding particles, reordering, id bookkeeping.
#include "granudrum/particles/particle_store.hpp"

#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <numeric>

namespace granudrum {

ParticleId ParticleStore::add(const Vec3& position, double radius, double density) {
  if (!(radius > 0.0) || !(density > 0.0)) {
    throw Error(fmt::format("particle radius ({} m) and density ({} kg/m^3) must be positive",
                            radius, density));
  }
  const double mass = density * 4.0 / 3.0 * pi * radius * radius * radius; // m = rho 4/3 pi R^3
  const ParticleId id = next_id_;
  add_with_id(id, position, radius, mass);
  return id;
}

void ParticleStore::add_with_id(ParticleId id, const Vec3& position, double radius, double mass) {
  if (id == invalid_particle_id)
    throw Error("particle id 0xffffffff is reserved");
  if (id < index_of_id_.size() && index_of_id_[id] < size()) {
    throw Error(fmt::format("duplicate particle id {}", id));
  }
  if (!(radius > 0.0) || !(mass > 0.0)) {
    throw Error(fmt::format("particle {}: radius ({} m) and mass ({} kg) must be positive", id,
                            radius, mass));
  }
  position_.push_back(position);
  velocity_.push_back({});
  angular_velocity_.push_back({});
  force_.push_back({});
  torque_.push_back({});
  radius_.push_back(radius);
  mass_.push_back(mass);
  inv_mass_.push_back(1.0 / mass);
  inv_inertia_.push_back(1.0 / (0.4 * mass * radius * radius)); // I = 2/5 m R^2
  liquid_volume_.push_back(0.0);
  wet_.push_back(0);
  id_.push_back(id);
  if (id >= index_of_id_.size())
    index_of_id_.resize(id + 1, static_cast<std::size_t>(-1));
  index_of_id_[id] = size() - 1;
  next_id_ = std::max(next_id_, id + 1);
}

void ParticleStore::reserve(std::size_t n) {
  for (auto* v : {&position_, &velocity_, &angular_velocity_, &force_, &torque_})
    v->reserve(n);
  for (auto* v : {&radius_, &mass_, &inv_mass_, &inv_inertia_, &liquid_volume_})
    v->reserve(n);
  wet_.reserve(n);
  id_.reserve(n);
}

void ParticleStore::clear() {
  *this = ParticleStore{};
}

void ParticleStore::truncate(std::size_t n) {
  if (n >= size())
    return;
  for (std::size_t k = n; k < id_.size(); ++k)
    index_of_id_[id_[k]] = static_cast<std::size_t>(-1);
  for (auto* v : {&position_, &velocity_, &angular_velocity_, &force_, &torque_})
    v->resize(n);
  for (auto* v : {&radius_, &mass_, &inv_mass_, &inv_inertia_, &liquid_volume_})
    v->resize(n);
  wet_.resize(n);
  id_.resize(n);
}

namespace {
template <class T>
void apply_order(std::vector<T>& field, std::span<const std::size_t> order,
                 std::vector<T>& scratch) {
  scratch.resize(field.size());
  for (std::size_t k = 0; k < order.size(); ++k)
    scratch[k] = field[order[k]];
  // Copied back, not swapped: the field keeps its storage, which the Python package's arrays
  // view (docs/python.md), so that a reordering never leaves them pointing at freed memory.
  std::copy(scratch.begin(), scratch.end(), field.begin());
}
} // namespace

void ParticleStore::sort_by_id() {
  std::vector<std::size_t> order(size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return id_[a] < id_[b]; });
  permute(order);
}

void ParticleStore::permute(std::span<const std::size_t> order) {
  if (order.size() != size())
    throw Error("ParticleStore::permute: order has the wrong length");
  std::vector<Vec3> sv;
  for (auto* v : {&position_, &velocity_, &angular_velocity_, &force_, &torque_})
    apply_order(*v, order, sv);
  std::vector<double> sd;
  for (auto* v : {&radius_, &mass_, &inv_mass_, &inv_inertia_, &liquid_volume_})
    apply_order(*v, order, sd);
  std::vector<std::uint8_t> su;
  apply_order(wet_, order, su);
  std::vector<ParticleId> si;
  apply_order(id_, order, si);
  rebuild_index_of_id();
}

void ParticleStore::rebuild_index_of_id() {
  std::fill(index_of_id_.begin(), index_of_id_.end(), static_cast<std::size_t>(-1));
  for (std::size_t k = 0; k < id_.size(); ++k)
    index_of_id_[id_[k]] = k;
}

void ParticleStore::save(BinaryWriter& out) const {
  for (const auto* v : {&position_, &velocity_, &angular_velocity_, &force_, &torque_})
    out.put_vector(*v);
  for (const auto* v : {&radius_, &mass_, &inv_mass_, &inv_inertia_, &liquid_volume_})
    out.put_vector(*v);
  out.put_vector(wet_);
  out.put_vector(id_);
  out.put(next_id_);
}

void ParticleStore::load(BinaryReader& in) {
  ParticleStore s;
  for (auto* v : {&s.position_, &s.velocity_, &s.angular_velocity_, &s.force_, &s.torque_})
    *v = in.get_vector<Vec3>();
  for (auto* v : {&s.radius_, &s.mass_, &s.inv_mass_, &s.inv_inertia_, &s.liquid_volume_})
    *v = in.get_vector<double>();
  s.wet_ = in.get_vector<std::uint8_t>();
  s.id_ = in.get_vector<ParticleId>();
  s.next_id_ = in.get<ParticleId>();
  const std::size_t n = s.id_.size();
  for (const auto* v : {&s.position_, &s.velocity_, &s.angular_velocity_, &s.force_, &s.torque_}) {
    if (v->size() != n)
      in.fail("particle fields of different lengths");
  }
  for (const auto* v : {&s.radius_, &s.mass_, &s.inv_mass_, &s.inv_inertia_, &s.liquid_volume_}) {
    if (v->size() != n)
      in.fail("particle fields of different lengths");
  }
  if (s.wet_.size() != n)
    in.fail("particle fields of different lengths");
  // What add() guarantees of every particle, so that a state is one the step can start from (a
  // negative radius made the neighbour grid's cells negative and crashed the first rebuild).
  for (std::size_t k = 0; k < n; ++k) {
    if (!(std::isfinite(s.radius_[k]) && s.radius_[k] > 0.0 && std::isfinite(s.mass_[k]) &&
          s.mass_[k] > 0.0))
      in.fail("a particle's radius or mass is not a positive number");
    if (!(std::isfinite(s.inv_mass_[k]) && s.inv_mass_[k] >= 0.0 &&
          std::isfinite(s.inv_inertia_[k]) && s.inv_inertia_[k] >= 0.0 &&
          std::isfinite(s.liquid_volume_[k]) && s.liquid_volume_[k] >= 0.0))
      in.fail("a particle's inverse mass, inverse inertia or liquid is negative or not finite");
    for (const auto* v : {&s.position_, &s.velocity_, &s.angular_velocity_}) {
      if (!is_finite((*v)[k]))
        in.fail("a particle's position or velocity is not finite");
    }
  }
  // The next id sizes the id table: bound it by the particle count (a hostile value would
  // otherwise ask for gigabytes).
  if (static_cast<std::uint64_t>(s.next_id_) >
      std::max<std::uint64_t>(16 * static_cast<std::uint64_t>(n), 1u << 24)) {
    in.fail("the next particle id is out of range for the particle count");
  }
  for (ParticleId id : s.id_) {
    if (id >= s.next_id_)
      in.fail("a particle id is not below the next id");
  }
  s.index_of_id_.assign(s.next_id_, static_cast<std::size_t>(-1));
  for (std::size_t k = 0; k < n; ++k) {
    if (s.index_of_id_[s.id_[k]] != static_cast<std::size_t>(-1))
      in.fail("duplicate particle id");
    s.index_of_id_[s.id_[k]] = k;
  }
  *this = std::move(s);
}

double ParticleStore::min_radius() const {
  return radius_.empty() ? 0.0 : *std::min_element(radius_.begin(), radius_.end());
}
double ParticleStore::max_radius() const {
  return radius_.empty() ? 0.0 : *std::max_element(radius_.begin(), radius_.end());
}
double ParticleStore::total_mass() const {
  double m = 0;
  for (double v : mass_)
    m += v;
  return m;
}

} // namespace granudrum
