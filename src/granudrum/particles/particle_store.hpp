// ParticleStore: the particle state in structure-of-arrays form, with a stable id per particle
// that survives reordering (spatial sorting, migration), and the id -> index map.
#pragma once

#include "granudrum/core/binary_io.hpp"
#include "granudrum/core/vec3.hpp"

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace granudrum {

using ParticleId = std::uint32_t;
inline constexpr ParticleId invalid_particle_id = 0xffffffffu;

class ParticleStore {
public:
  /// Adds a sphere of the given radius (m) and density (kg/m^3) at rest; returns its id.
  /// Mass m = rho 4/3 pi R^3, inertia I = 2/5 m R^2 (docs/study.md §1).
  ParticleId add(const Vec3& position, double radius, double density);
  /// Adds a particle with a given id (bed and checkpoint readers); ids must be unique.
  void add_with_id(ParticleId id, const Vec3& position, double radius, double mass);

  std::size_t size() const { return id_.size(); }
  bool empty() const { return id_.empty(); }
  void reserve(std::size_t n);
  void clear();
  /// Drops the particles at storage index n and beyond and forgets their ids; keeps the
  /// capacity (ghost particles, migration). No effect when n >= size().
  void truncate(std::size_t n);

  // Field access: spans over the storage index 0..size()-1.
  std::span<Vec3> position() { return position_; }
  std::span<const Vec3> position() const { return position_; }
  std::span<Vec3> velocity() { return velocity_; }
  std::span<const Vec3> velocity() const { return velocity_; }
  std::span<Vec3> angular_velocity() { return angular_velocity_; }
  std::span<const Vec3> angular_velocity() const { return angular_velocity_; }
  std::span<Vec3> force() { return force_; }
  std::span<const Vec3> force() const { return force_; }
  std::span<Vec3> torque() { return torque_; }
  std::span<const Vec3> torque() const { return torque_; }
  std::span<const double> radius() const { return radius_; }
  std::span<const double> mass() const { return mass_; }
  std::span<const double> inv_mass() const { return inv_mass_; }
  /// Inverse moment of inertia (1/(kg m^2)); zero locks the rotation of that particle.
  std::span<double> inv_inertia() { return inv_inertia_; }
  std::span<const double> inv_inertia() const { return inv_inertia_; }
  std::span<std::uint8_t> wet() { return wet_; }
  std::span<const std::uint8_t> wet() const { return wet_; }
  /// Liquid carried by each particle (m^3): V_l = w V_g for wet particles, 0 for dry (docs/study.md
  /// §3).
  std::span<double> liquid_volume() { return liquid_volume_; }
  std::span<const double> liquid_volume() const { return liquid_volume_; }
  std::span<const ParticleId> id() const { return id_; }

  /// Storage index of a particle id, or size() when the id is unknown.
  std::size_t index_of(ParticleId id) const {
    return id < index_of_id_.size() && index_of_id_[id] < size() ? index_of_id_[id] : size();
  }
  ParticleId max_id() const { return next_id_; }

  /// Reorders the storage: new index k holds the particle that was at old index order[k]. Each
  /// field keeps its buffer (the spans and the Python package's arrays stay valid).
  void permute(std::span<const std::size_t> order);
  /// Reorders the storage by increasing id (the canonical order of portable states).
  void sort_by_id();

  /// Exact state for checkpoints (every field, bit for bit).
  void save(BinaryWriter& out) const;
  void load(BinaryReader& in);

  double min_radius() const;
  double max_radius() const;
  double total_mass() const;

private:
  void rebuild_index_of_id();

  std::vector<Vec3> position_, velocity_, angular_velocity_, force_, torque_;
  std::vector<double> radius_, mass_, inv_mass_, inv_inertia_, liquid_volume_;
  std::vector<std::uint8_t> wet_;
  std::vector<ParticleId> id_;
  std::vector<std::size_t> index_of_id_;
  ParticleId next_id_ = 0;
};

} // namespace granudrum
