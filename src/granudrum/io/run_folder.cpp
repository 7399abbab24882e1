// Run folder marker, the --force guard, the regular-file rule and the folder lock.
#include "granudrum/io/run_folder.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <iterator>
#include <sys/file.h>
#include <unistd.h>
#include <utility>

namespace granudrum {

namespace {

namespace fs = std::filesystem;

// Whether `inner` is `outer` or lies below it, after resolving links and "..", so that "-o .."
// and "-o $PWD" are seen for what they are.
bool is_within(const fs::path& inner, const fs::path& outer) {
  std::error_code ec;
  const fs::path a = fs::weakly_canonical(fs::absolute(inner, ec), ec);
  const fs::path b = fs::weakly_canonical(fs::absolute(outer, ec), ec);
  if (ec)
    return false;
  auto i = a.begin();
  for (auto j = b.begin(); j != b.end(); ++j, ++i) {
    if (j->empty() && std::next(j) == b.end())
      break; // a trailing separator
    if (i == a.end() || *i != *j)
      return false;
  }
  return true;
}

std::string how_to_proceed(const fs::path& dir) {
  return fmt::format("choose another -o, or delete '{}' yourself if you mean it", dir.string());
}

} // namespace

void check_run_folder_replaceable(const fs::path& dir, std::span<const fs::path> inputs) {
  std::error_code ec;
  const auto status = fs::status(dir, ec);
  if (!fs::is_directory(status)) {
    throw Error(fmt::format("--force replaces only a run folder of granudrum, and '{}' is not a "
                            "folder (a file or a device); {}",
                            dir.string(), how_to_proceed(dir)));
  }
  if (is_within(fs::current_path(ec), dir)) {
    throw Error(fmt::format("--force will not delete '{}': it is the current folder or holds it; "
                            "{}",
                            dir.string(), how_to_proceed(dir)));
  }
  for (const fs::path& input : inputs) {
    if (!input.empty() && is_within(input, dir)) {
      throw Error(fmt::format("--force will not delete '{}': it holds '{}', an input of this "
                              "run; write the output elsewhere (another -o)",
                              dir.string(), input.string()));
    }
  }
  if (fs::is_empty(dir, ec))
    return;
  if (!fs::exists(dir / run_marker_name, ec)) {
    throw Error(fmt::format(
        "--force will not delete '{}': it holds files but no '{}' marker, so granudrum did not "
        "make it (or an older granudrum did, before run folders carried the marker); {}",
        dir.string(), run_marker_name, how_to_proceed(dir)));
  }
}

void write_run_marker(const fs::path& dir) {
  write_file_atomic(dir / run_marker_name,
                    "granudrum run folder: --force may replace it; the lock of a running run\n");
}

void require_regular_or_absent(const fs::path& path, std::string_view what) {
  std::error_code ec;
  const auto status = fs::symlink_status(path, ec);
  if (ec || !fs::exists(status))
    return;
  const auto target = fs::is_symlink(status) ? fs::status(path, ec) : status;
  if (fs::is_regular_file(target) || (fs::is_symlink(status) && !fs::exists(target)))
    return;
  const char* kind = fs::is_directory(target) ? "a folder"
                     : fs::is_fifo(target)    ? "a FIFO (named pipe)"
                     : fs::is_socket(target)  ? "a socket"
                     : fs::is_block_file(target) || fs::is_character_file(target)
                         ? "a device"
                         : "not a regular file";
  throw Error(fmt::format("{} '{}' is {}; granudrum writes only regular files and will not "
                          "replace it, even with --force: give a file name (-o)",
                          what, path.string(), kind));
}

void require_readable_regular_file(const fs::path& path, std::string_view what) {
  std::error_code ec;
  const auto status = fs::status(path, ec);
  if (ec || !fs::exists(status) || fs::is_regular_file(status))
    return;
  throw Error(fmt::format("{} '{}' is {}, not a file; give a regular file", what, path.string(),
                          fs::is_directory(status) ? "a folder"
                          : fs::is_fifo(status)    ? "a FIFO (named pipe)"
                                                   : "a device or socket"));
}

RunFolderLock::RunFolderLock(const fs::path& dir) {
  const fs::path marker = dir / run_marker_name;
  std::error_code ec;
  if (!fs::exists(marker, ec))
    write_run_marker(dir);
  fd_ = ::open(marker.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) {
    throw Error(fmt::format("cannot open '{}' to lock the run folder: {}", marker.string(),
                            std::strerror(errno)));
  }
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK) {
      throw Error(fmt::format("another granudrum process is working in '{}' (it holds the lock of "
                              "'{}'); wait for it to end or stop it, then try again",
                              dir.string(), marker.string()));
    }
    throw Error(
        fmt::format("cannot lock the run folder '{}': {}", dir.string(), std::strerror(err)));
  }
}

RunFolderLock::~RunFolderLock() {
  if (fd_ >= 0)
    ::close(fd_); // closing releases the lock
}

RunFolderLock::RunFolderLock(RunFolderLock&& other) noexcept : fd_(std::exchange(other.fd_, -1)) {}

RunFolderLock& RunFolderLock::operator=(RunFolderLock&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0)
      ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
  }
  return *this;
}

bool RunFolderLock::held_elsewhere(const fs::path& dir) {
  const int fd = ::open((dir / run_marker_name).c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0)
    return false;
  const bool held = ::flock(fd, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);
  return held;
}

} // namespace granudrum
