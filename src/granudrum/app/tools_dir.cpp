// Where the program finds its plotting tools (tools_dir.hpp).
#include "granudrum/app/tools_dir.hpp"

#include <cstdlib>
#include <system_error>

namespace granudrum {

std::filesystem::path find_tools_dir(const std::filesystem::path& exe,
                                     const std::filesystem::path& source_dir) {
  if (const char* env = std::getenv("GRANUDRUM_TOOLS"))
    return env;
  std::error_code ec;
  for (const auto& candidate :
       {exe.parent_path() / "../share/granudrum/tools", exe.parent_path() / "../tools",
        exe.parent_path() / "../../tools", source_dir / "tools"}) {
    if (std::filesystem::exists(candidate / "plot_drum.py", ec))
      return candidate;
  }
  return {};
}

std::filesystem::path find_tools_dir(const std::filesystem::path& source_dir) {
  std::error_code ec;
  return find_tools_dir(std::filesystem::canonical("/proc/self/exe", ec), source_dir);
}

} // namespace granudrum
