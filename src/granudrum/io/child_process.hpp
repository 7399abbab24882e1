// Starting another program from an argument vector (no shell, so no quoting of paths) with its
// output into a file, and waiting for it: the run's pictures (tools/plot_drum.py).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace granudrum {

/// Runs argv[0], found on the PATH, with the arguments argv[1..], its standard output and error
/// into `log_file` (created or emptied), and waits for it. Returns true when it started and
/// exited with status 0. When it cannot be started (not installed) the log says so, as a shell
/// would have. Never throws for the child's failure; throws Error for an empty argv.
bool run_program(const std::vector<std::string>& argv, const std::filesystem::path& log_file);

} // namespace granudrum
