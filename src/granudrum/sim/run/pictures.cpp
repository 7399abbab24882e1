// draw_pictures: tools/plot_drum.py through run_program (an argument vector: any folder name).
#include "granudrum/sim/run/pictures.hpp"

#include "granudrum/io/child_process.hpp"

namespace granudrum {

std::filesystem::path plot_script(const std::filesystem::path& tools_dir) {
  return tools_dir / "plot_drum.py";
}

bool draw_pictures(const std::filesystem::path& tools_dir, const std::filesystem::path& outdir) {
  return run_program({"python3", plot_script(tools_dir).string(), outdir.string(), "--all"},
                     outdir / "plot.log");
}

} // namespace granudrum
