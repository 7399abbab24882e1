// Where the program finds its Python plotting tools (tools/plot_drum.py and the others): the
// folder the run's pictures and the sweep's plots are drawn with.
#pragma once

#include <filesystem>

namespace granudrum {

/// $GRANUDRUM_TOOLS when set; else the first of ../share/granudrum/tools, ../tools and
/// ../../tools beside the executable `exe`, and `source_dir`/tools, that holds plot_drum.py;
/// empty when none does (the run then draws no pictures).
std::filesystem::path find_tools_dir(const std::filesystem::path& exe,
                                     const std::filesystem::path& source_dir);

/// find_tools_dir of this process's executable (/proc/self/exe).
std::filesystem::path find_tools_dir(const std::filesystem::path& source_dir);

} // namespace granudrum
