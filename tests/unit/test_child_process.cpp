// Unit tests of run_program (io/child_process.hpp): arguments passed as they are, without a
// shell, the output and errors in the log, the exit status, a program that is not installed.
#include "granudrum/core/error.hpp"
#include "granudrum/io/child_process.hpp"

#include "support/files.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <unistd.h>

namespace granudrum {
namespace {

namespace fs = std::filesystem;
using testing::read_text;

fs::path fresh_dir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("granudrum-child-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(RunProgram, PassesEachArgumentAsItIsWithoutAShell) {
  // A folder whose name a shell string would break on (a quote, a space, a $).
  const fs::path dir = fresh_dir("it's a $HOME");
  const fs::path log = dir / "plot.log";
  EXPECT_TRUE(run_program(
      {"sh", "-c", "printf '%s|' \"$0\" \"$1\"; echo err >&2", "a 'b'", (dir / "x;y").string()},
      log));
  EXPECT_EQ(read_text(log), "a 'b'|" + (dir / "x;y").string() + "|err\n");
  fs::remove_all(dir);
}

TEST(RunProgram, FailsOnANonZeroExitAndEmptiesAnOldLog) {
  const fs::path dir = fresh_dir("exit");
  const fs::path log = dir / "plot.log";
  EXPECT_TRUE(run_program({"sh", "-c", "echo a long first log"}, log));
  EXPECT_FALSE(run_program({"sh", "-c", "echo two; exit 3"}, log));
  EXPECT_EQ(read_text(log), "two\n");
  fs::remove_all(dir);
}

TEST(RunProgram, AProgramThatIsNotInstalledFailsAndTheLogSaysSo) {
  const fs::path dir = fresh_dir("missing");
  const fs::path log = dir / "plot.log";
  EXPECT_FALSE(run_program({"granudrum-no-such-program-here", "x"}, log));
  const std::string text = read_text(log);
  EXPECT_NE(text.find("granudrum-no-such-program-here"), std::string::npos) << text;
  EXPECT_NE(text.find("cannot be started"), std::string::npos) << text;
  EXPECT_THROW(run_program({}, log), Error);
  fs::remove_all(dir);
}

} // namespace
} // namespace granudrum
