// The commit the program was built from, for the provenance of a run's results (summary.json,
// --version). Defined in a source generated at build time (cmake/GranudrumSourceId.cmake).
#pragma once

namespace granudrum {

/// `git describe --always --dirty` of the source tree at build time (a 12-digit commit, with
/// "-dirty" when the tree had uncommitted changes), or "unknown" when built outside git.
const char* source_id();

} // namespace granudrum
