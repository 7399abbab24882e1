// run_program: posix_spawnp with the output redirected into a file, then waitpid.
#include "granudrum/io/child_process.hpp"

#include "granudrum/core/error.hpp"

#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <fmt/format.h>
#include <fstream>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

namespace granudrum {

namespace {
// posix_spawn's file actions, released on every path out.
class SpawnFileActions {
public:
  SpawnFileActions() { ::posix_spawn_file_actions_init(&actions_); }
  ~SpawnFileActions() { ::posix_spawn_file_actions_destroy(&actions_); }
  SpawnFileActions(const SpawnFileActions&) = delete;
  SpawnFileActions& operator=(const SpawnFileActions&) = delete;
  posix_spawn_file_actions_t* get() { return &actions_; }

private:
  posix_spawn_file_actions_t actions_{};
};
} // namespace

bool run_program(const std::vector<std::string>& argv, const std::filesystem::path& log_file) {
  if (argv.empty())
    throw Error("run_program: no program to run");
  std::vector<char*> args;
  for (const std::string& a : argv)
    args.push_back(const_cast<char*>(a.c_str())); // posix_spawn does not change them
  args.push_back(nullptr);
  const std::string log = log_file.string();
  SpawnFileActions actions;
  // The child's stdout into the log, its stderr onto the same file (the shell's `> LOG 2>&1`).
  ::posix_spawn_file_actions_addopen(actions.get(), STDOUT_FILENO, log.c_str(),
                                     O_WRONLY | O_CREAT | O_TRUNC, 0644);
  ::posix_spawn_file_actions_adddup2(actions.get(), STDOUT_FILENO, STDERR_FILENO);
  pid_t pid = 0;
  // environ (unistd.h): the child gets this process's environment, PATH and PYTHONPATH included.
  const int err = ::posix_spawnp(&pid, args[0], actions.get(), nullptr, args.data(), environ);
  if (err != 0) {
    std::ofstream(log_file, std::ios::trunc)
        << fmt::format("{}: cannot be started: {}\n", argv[0], std::strerror(err));
    return false;
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) // a signal handler (SIGINT: stop the run) interrupts the wait only
      return false;
  }
  return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

} // namespace granudrum
