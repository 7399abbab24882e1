// The pictures of a finished run: tools/plot_drum.py OUTDIR --all, started without a shell.
#pragma once

#include <filesystem>

namespace granudrum {

/// The script that draws the pictures: TOOLS_DIR/plot_drum.py.
std::filesystem::path plot_script(const std::filesystem::path& tools_dir);

/// Runs `python3 TOOLS_DIR/plot_drum.py OUTDIR --all` (python3 from the PATH) with its output
/// into OUTDIR/plot.log and waits for it. Returns true when it exited with status 0; false when
/// python3 is missing or the script fails (plot.log says why).
bool draw_pictures(const std::filesystem::path& tools_dir, const std::filesystem::path& outdir);

} // namespace granudrum
