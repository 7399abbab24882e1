// STL input and output for wall meshes: ASCII and binary files read into a FacetMesh with
// checks that turn every malformed file into an Error naming the file, the place and the problem.
#pragma once

#include "granudrum/walls/facet_mesh.hpp"

#include <filesystem>
#include <iosfwd>
#include <string_view>

namespace granudrum {

/// Reads an ASCII or binary STL file. STL carries no units: each coordinate is multiplied by
/// `scale_to_m` (e.g. 1e-3 for a file in millimetres). Each triangle becomes one facet, in file
/// order. Throws Error when the file cannot be read or is malformed.
FacetMesh read_stl(const std::filesystem::path& path, double scale_to_m = 1.0);

/// Parses the bytes of an STL file; `name_for_errors` is the file name used in messages.
/// A file is binary when its size is 84 + 50 n with n the triangle count stored at byte 80
/// (binary files may begin with "solid" too), ASCII when it starts with "solid" and holds only
/// text, and otherwise rejected. An ASCII loop may hold more than three vertices; it becomes
/// one convex polygon facet.
FacetMesh parse_stl(std::string_view bytes, std::string_view name_for_errors,
                    double scale_to_m = 1.0);

/// Writes the mesh as ASCII STL, each n-gon as a fan of n - 2 triangles around its first vertex,
/// with coordinates in metres printed so that they read back exactly. Throws Error when the
/// stream fails.
void write_stl_ascii(const FacetMesh& mesh, std::ostream& out,
                     std::string_view solid_name = "granudrum");

} // namespace granudrum
