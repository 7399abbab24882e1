// Snapshot CSV writer: the compact per-particle frame that the plotting script reads.
#include "granudrum/io/snapshot_csv.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/core/vec3.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/particles/particle_store.hpp"

#include <fmt/format.h>

#include <iterator>
#include <string>

namespace granudrum {

void write_snapshot_csv(const std::filesystem::path& path, const ParticleStore& particles,
                        std::span<const std::int32_t> label) {
  const std::size_t n = particles.size();
  if (!label.empty() && label.size() != n) {
    throw Error(fmt::format("cannot write '{}': {} labels for {} particles", path.string(),
                            label.size(), n));
  }
  const auto position = particles.position();
  const auto velocity = particles.velocity();
  const auto radius = particles.radius();
  const auto wet = particles.wet();
  const auto id = particles.id();

  std::string out;
  out.reserve(64 + n * 140);
  out += "id,x,y,z,radius,vx,vy,vz,speed,wet,label\n";
  auto it = std::back_inserter(out);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& x = position[i];
    const Vec3& v = velocity[i];
    fmt::format_to(it, "{},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{},{}\n", id[i],
                   x.x, x.y, x.z, radius[i], v.x, v.y, v.z, norm(v), wet[i] != 0 ? 1 : 0,
                   label.empty() ? -1 : label[i]);
  }
  write_file_atomic(path, out);
}

} // namespace granudrum
