// RigidRotation: the prescribed motion of a wall, a rotation at constant rate about a fixed
// axis (the drum). Walls are moved by prescription and never integrated (STYLE 10).
#pragma once

#include "granudrum/core/constants.hpp"
#include "granudrum/core/vec3.hpp"

#include <cmath>

namespace granudrum {

class RigidRotation {
public:
  RigidRotation() = default;
  /// axis_direction is normalised; omega_rad_s > 0 turns counter-clockwise about it.
  RigidRotation(const Vec3& axis_point, const Vec3& axis_direction, double omega_rad_s)
      : point_(axis_point), axis_(axis_direction / norm(axis_direction)), omega_(omega_rad_s) {}

  void advance(double dt) { set_angle(angle_ + omega_ * dt); }
  void set_angle(double angle_rad) {
    angle_ = std::remainder(angle_rad, 2.0 * pi);
    cos_ = std::cos(angle_);
    sin_ = std::sin(angle_);
  }
  double angle() const { return angle_; }
  double omega() const { return omega_; }
  const Vec3& axis_point() const { return point_; }
  const Vec3& axis_direction() const { return axis_; }

  /// Body frame -> world frame.
  Vec3 to_world(const Vec3& body) const { return point_ + rotate(body - point_, cos_, sin_); }
  /// World frame -> body frame.
  Vec3 to_body(const Vec3& world) const { return point_ + rotate(world - point_, cos_, -sin_); }
  /// Rotates a direction (no translation) from body to world.
  Vec3 direction_to_world(const Vec3& d) const { return rotate(d, cos_, sin_); }
  /// Velocity of the wall material at a world point: omega axis x (x - p).
  Vec3 velocity_at(const Vec3& world) const { return cross(axis_ * omega_, world - point_); }
  /// Acceleration of the wall material at a world point (centripetal).
  Vec3 acceleration_at(const Vec3& world) const {
    const Vec3 w = axis_ * omega_;
    return cross(w, cross(w, world - point_));
  }

private:
  // Rodrigues' rotation by the angle with cosine c and sine s about axis_.
  Vec3 rotate(const Vec3& v, double c, double s) const {
    return v * c + cross(axis_, v) * s + axis_ * (dot(axis_, v) * (1.0 - c));
  }

  Vec3 point_{};
  Vec3 axis_{0.0, 0.0, 1.0};
  double omega_ = 0.0;
  double angle_ = 0.0;
  double cos_ = 1.0;
  double sin_ = 0.0;
};

} // namespace granudrum
