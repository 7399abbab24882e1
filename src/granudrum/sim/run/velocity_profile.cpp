// VelocityProfile: binning the particles of the band across the flowing layer.
#include "granudrum/sim/run/velocity_profile.hpp"

#include "granudrum/io/json_file.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>

namespace granudrum {

void VelocityProfile::configure(double drum_radius, double bin_width) {
  radius_ = drum_radius;
  bin_ = bin_width;
  const auto n = static_cast<std::size_t>(std::ceil(2.0 * radius_ / bin_)) + 1;
  sum_v_.assign(n, 0.0);
  sum_speed_.assign(n, 0.0);
  count_.assign(n, 0.0);
}

void VelocityProfile::add(const ParticleStore& p, double beta_rad, double band_half_width) {
  // n_in points from the axis into the bed (the centroid direction), t along the surface.
  const Vec3 n_in{std::sin(beta_rad), -std::cos(beta_rad), 0.0};
  const Vec3 t_dir{std::cos(beta_rad), std::sin(beta_rad), 0.0};
  const auto x = p.position();
  const auto v = p.velocity();
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec3 xy{x[i].x, x[i].y, 0.0};
    if (std::abs(dot(xy, t_dir)) > band_half_width)
      continue;
    const double s = dot(xy, n_in) + radius_; // 0 at the far wall above, 2R at the bed's wall
    const auto b =
        static_cast<std::size_t>(std::clamp(s / bin_, 0.0, static_cast<double>(count_.size() - 1)));
    sum_v_[b] += dot(v[i], t_dir);
    sum_speed_[b] += norm(v[i]);
    count_[b] += 1.0;
  }
}

void VelocityProfile::save(BinaryWriter& out) const {
  out.put(radius_);
  out.put(bin_);
  out.put_vector(sum_v_);
  out.put_vector(sum_speed_);
  out.put_vector(count_);
}

void VelocityProfile::load(BinaryReader& in) {
  radius_ = in.get<double>();
  bin_ = in.get<double>();
  sum_v_ = in.get_vector<double>();
  sum_speed_ = in.get_vector<double>();
  count_ = in.get_vector<double>();
  if (sum_v_.size() != count_.size() || sum_speed_.size() != count_.size())
    in.fail("malformed velocity profile");
}

void VelocityProfile::write(const std::filesystem::path& path) const {
  std::string text = "distance_from_axis_m,v_along_surface_m_s,speed_m_s,samples\n";
  for (std::size_t b = 0; b < count_.size(); ++b) {
    if (count_[b] == 0.0)
      continue;
    // Signed distance from the axis along the normal into the bed (negative: above the axis).
    text += fmt::format("{},{},{},{}\n", (static_cast<double>(b) + 0.5) * bin_ - radius_,
                        sum_v_[b] / count_[b], sum_speed_[b] / count_[b], count_[b]);
  }
  write_file_atomic(path, text);
}

} // namespace granudrum
