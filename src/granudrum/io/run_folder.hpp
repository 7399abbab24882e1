// The safety rules of the files granudrum writes: a run folder carries a marker, --force deletes
// only a folder with it, outputs are regular files only, and one process works in a folder.
#pragma once

#include <filesystem>
#include <span>
#include <string>
#include <string_view>

namespace granudrum {

/// The marker that a run folder carries from its creation: --force deletes only a folder that
/// holds it (a folder of an older granudrum has none; the refusal says what to do).
inline constexpr std::string_view run_marker_name = ".granudrum-run";

/// Throws Error when `dir` (which exists) may not be deleted by --force: it is not a folder, it
/// is or holds the current folder, it holds one of `inputs` (the run's configuration or bed),
/// or it holds files but no run marker. An empty folder may always be used.
void check_run_folder_replaceable(const std::filesystem::path& dir,
                                  std::span<const std::filesystem::path> inputs);

/// Writes the marker into the (new) run folder `dir`. Throws OutputError on failure.
void write_run_marker(const std::filesystem::path& dir);

/// Throws Error when `path` exists and is not a regular file (a folder, a FIFO, a device, a
/// socket): granudrum writes only regular files, and replacing one of those by a file (our
/// writes go to a temporary name and are renamed over the target) would destroy it. `what`
/// names the file in the message ("bed file").
void require_regular_or_absent(const std::filesystem::path& path, std::string_view what);

/// Throws Error when `path` exists and is not a regular file (a FIFO or /dev/zero would block or
/// never end): granudrum reads its inputs only from regular files. `what` names the input.
void require_readable_regular_file(const std::filesystem::path& path, std::string_view what);

/// An advisory lock (flock) on the marker of a run folder, held while a process works in it:
/// a second run or resume of the same folder is refused at once instead of interleaving its
/// writes with the first one's. The lock goes with the process (kill -9 included).
class RunFolderLock {
public:
  RunFolderLock() = default;
  /// Creates the marker when it is missing (a run folder of an older granudrum) and locks it;
  /// throws Error naming the folder when another process holds the lock.
  explicit RunFolderLock(const std::filesystem::path& dir);
  ~RunFolderLock();
  RunFolderLock(RunFolderLock&& other) noexcept;
  RunFolderLock& operator=(RunFolderLock&& other) noexcept;
  RunFolderLock(const RunFolderLock&) = delete;
  RunFolderLock& operator=(const RunFolderLock&) = delete;

  /// Whether another process holds the lock of `dir` now (false when it has no marker).
  static bool held_elsewhere(const std::filesystem::path& dir);

private:
  int fd_ = -1;
};

} // namespace granudrum
