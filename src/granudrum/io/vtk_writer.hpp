// VTK XML output for ParaView: particles as vertex cells with their fields, the drum mesh as
// polygons in the world frame, and the .pvd collection that turns the frames into a time series.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace granudrum {

class ParticleStore;
class FacetMesh;
class RigidRotation;

/// How a .vtu file stores its arrays (output.vtk_format; docs/outputs.md). Every format is read
/// by VTK 9 and ParaView 5.11 as it is; the XML around the arrays is the same in all three.
enum class VtkFormat {
  /// The arrays' exact bytes, little-endian, in one appended block after the XML
  /// (format="appended", encoding "raw", header_type UInt64): 122 bytes per particle.
  binary,
  /// As binary, each array compressed by zlib in blocks of 32 KiB with VTK's block header
  /// (compressor="vtkZLibDataCompressor"): smaller, slower to write.
  binary_zlib,
  /// Text, every Float64 with 9 significant digits: readable by eye, about 200 bytes per
  /// particle and the slowest to write.
  ascii,
};

/// Writes the particles as a VTK XML UnstructuredGrid (.vtu), one VTK_VERTEX cell per particle.
/// PointData: radius (m), velocity (m/s, 3 components), speed (m/s), angular_velocity (rad/s,
/// 3), wet (UInt8, 0/1), id (UInt32), liquid_volume (m^3) and, when extra_int_field is not
/// empty, an Int32 array named extra_int_name (e.g. the granule label, -1 for none), which must
/// then hold one value per particle in storage order. Points: the positions (m), Float64.
/// Precision: the binary formats hold every value exactly; ascii prints every Float64 value,
/// positions included, with 9 significant digits ("%.9g"): a relative error below 5e-9, i.e.
/// 5 pm in a 1 mm drum. The file is written atomically (write_file_atomic); errors are Error
/// naming the file and the system error text.
void write_particles_vtu(const std::filesystem::path& path, const ParticleStore& particles,
                         VtkFormat format, std::span<const std::int32_t> extra_int_field = {},
                         std::string_view extra_int_name = "");

/// Writes the mesh as a VTK XML UnstructuredGrid of VTK_POLYGON cells, one per facet, with the
/// vertices moved to the world frame by `motion` (motion.to_world) and CellData "normal" (the
/// world-frame unit normal) and "facet" (the facet index). Each facet has its own copy of its
/// vertices. Same formats, precision, atomicity and errors as write_particles_vtu.
void write_mesh_vtu(const std::filesystem::path& path, const FacetMesh& mesh,
                    const RigidRotation& motion, VtkFormat format);

/// The ParaView collection (.pvd) of the frames of a run. Each add() rewrites the whole file
/// atomically, so a killed run still leaves a valid .pvd listing every frame written before.
class PvdWriter {
public:
  explicit PvdWriter(std::filesystem::path pvd_path);

  /// Records a frame at simulated time time_s (s); relative_file is the frame's path relative
  /// to the folder of the .pvd. Rewrites the .pvd; throws Error when time_s is not finite or
  /// the write fails (the frame stays recorded, so a later add() or write() retries).
  void add(double time_s, const std::filesystem::path& relative_file);
  /// Writes the .pvd with every frame added so far.
  void write() const;

  const std::filesystem::path& path() const { return path_; }
  std::size_t size() const { return frames_.size(); }

private:
  std::filesystem::path path_;
  std::vector<std::pair<double, std::string>> frames_; ///< (time, generic relative path)
};

} // namespace granudrum
