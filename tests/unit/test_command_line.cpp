// The program's command line (apps/granudrum/command_line.cpp): the exit status of a parse and
// the checks of option combinations, the resume's among them, made before any file is read.
#include "command_line.hpp"
#include "granudrum/core/error.hpp"
#include "support/files.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <optional>
#include <string>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

// A folder with a configuration file and a run folder to resume, for the existence checks of
// the parse.
class CommandLineChecks : public ::testing::Test {
protected:
  void SetUp() override {
    dir_ = testing::own_test_folder("command_line_checks");
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "out");
    std::ofstream(dir_ / "c.toml") << "";
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  // Parses `args` (after the program name) into cl; the parse's own exit status, if any.
  std::optional<int> parse(CommandLine& cl, std::initializer_list<std::string> args) const {
    std::vector<std::string> all = {"granudrum"};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<const char*> argv;
    for (const auto& a : all)
      argv.push_back(a.c_str());
    return cl.parse(static_cast<int>(argv.size()), argv.data());
  }
  // Parses and checks: the Error's message, or "" when the combination is accepted.
  std::string refusal(std::initializer_list<std::string> args) const {
    CommandLine cl;
    EXPECT_EQ(parse(cl, args), std::nullopt);
    try {
      cl.check();
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  }

  fs::path dir_;
};

TEST_F(CommandLineChecks, AResumeTakesItsFolderAlone) {
  EXPECT_EQ(refusal({"run", "--resume", path("out")}), "");
  EXPECT_EQ(refusal({"run", "--resume", path("out"), "--stop-at-rotations", "2"}), "");
  const std::string own_configuration =
      "--resume continues a run with its own saved configuration; give no CONFIG, --bed or --set";
  EXPECT_EQ(refusal({"run", path("c.toml"), "--resume", path("out")}), own_configuration);
  EXPECT_EQ(refusal({"run", "--resume", path("out"), "--set", "run.rotations=1"}),
            own_configuration);
  EXPECT_EQ(refusal({"run", "--resume", path("out"), "--bed", path("c.toml")}), own_configuration);
  const std::string elsewhere = refusal({"run", "--resume", path("out"), "-o", path("new")});
  EXPECT_EQ(elsewhere.rfind("--resume continues the run in its own folder '" + path("out") +
                                "'; give no -o or --force",
                            0),
            0u)
      << elsewhere;
  EXPECT_EQ(refusal({"run", "--resume", path("out"), "--force"}), elsewhere);
}

TEST_F(CommandLineChecks, StopAtRotationsMustBePositive) {
  EXPECT_EQ(refusal({"run", "--resume", path("out"), "--stop-at-rotations", "0"}),
            "--stop-at-rotations 0 is not a number of rotations after the start; give N_r > 0");
  EXPECT_EQ(refusal({"run", path("c.toml"), "-o", path("new"), "--stop-at-rotations", "-1"}),
            "--stop-at-rotations -1 is not a number of rotations after the start; give N_r > 0");
}

TEST_F(CommandLineChecks, ARunNeedsItsConfigurationAndOutputFolder) {
  EXPECT_EQ(refusal({"run", path("c.toml"), "-o", path("new")}), "");
  EXPECT_EQ(refusal({"run", "-o", path("new")}),
            "give a configuration file (granudrum run CONFIG -o OUTDIR), or --resume OUTDIR");
  EXPECT_EQ(refusal({"run", path("c.toml")}), "give the output folder with -o OUTDIR");
}

TEST_F(CommandLineChecks, ParseErrorsExitWithOneAndHelpWithZero) {
  CommandLine bad;
  EXPECT_EQ(parse(bad, {"walk"}), 1);
  CommandLine help;
  EXPECT_EQ(parse(help, {"--help"}), 0);
  CommandLine missing;
  EXPECT_EQ(parse(missing, {"run", "--resume", path("absent")}), 1); // not an existing folder
}

} // namespace
} // namespace granudrum
