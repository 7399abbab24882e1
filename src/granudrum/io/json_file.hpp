// JSON files (summary, resolved configuration) and the atomic whole-file write that every
// output writer uses: write to a temporary name in the same folder, then rename over the target.
#pragma once

#include "granudrum/core/error.hpp"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>

namespace granudrum {

/// An output file could not be written: its folder is missing or unwritable, the disk is full,
/// the file system is read-only. what() names the file and the system's reason ("No space left
/// on device"); error_code() is the errno value (0 when unknown), so that a caller such as the
/// drum run can add what to do about it. Every writer of granudrum::io throws it for I/O
/// failures (and plain Error for bad arguments).
class OutputError : public Error {
public:
  OutputError(const std::string& what, std::filesystem::path path, int error_code)
      : Error(what), path_(std::move(path)), error_code_(error_code) {}
  const std::filesystem::path& path() const { return path_; }
  int error_code() const { return error_code_; }

private:
  std::filesystem::path path_;
  int error_code_ = 0;
};

/// Writes `contents` to `path` atomically: a reader sees either the old file or the complete new
/// one, never a partial file, even if the process is killed mid-write. The data go to a hidden
/// temporary file in the same folder (".<name>.tmp-<pid>"), which is then renamed over `path`.
/// Throws OutputError naming `path` and the system error text when the folder is missing or
/// unwritable, the disk is full (every write and the close are checked), or the rename fails; the
/// temporary file is removed in that case and an existing `path` is left as it was. Does not fsync:
/// the file survives a killed process, not a power cut. An existing `path` that is not a regular
/// file (a folder, FIFO, device or socket) is refused with Error and left alone.
void write_file_atomic(const std::filesystem::path& path, std::string_view contents);

/// The writer behind write_file_atomic, for a file written piece by piece: a large output (a
/// binary .vtu) is streamed to its temporary file instead of being assembled in memory first.
/// The constructor checks `path` and creates the temporary file, write() appends, commit()
/// closes and renames it over `path`; each throws as write_file_atomic does. A writer destroyed
/// before commit() (an error, an exception of the caller) removes its temporary file and leaves
/// `path` as it was.
class AtomicFileWriter {
public:
  explicit AtomicFileWriter(std::filesystem::path path);
  AtomicFileWriter(const AtomicFileWriter&) = delete;
  AtomicFileWriter& operator=(const AtomicFileWriter&) = delete;
  ~AtomicFileWriter();

  void write(std::string_view bytes);
  void commit();

private:
  // Removes the temporary file and returns the OutputError of `what` failing with errno `err`.
  OutputError fail(const std::string& what, int err);

  std::filesystem::path path_;
  std::filesystem::path tmp_;
  std::FILE* file_ = nullptr; ///< open until commit() or failure
  bool done_ = false;         ///< committed, or failed and cleaned up
};

/// Writes `value` pretty-printed (2-space indent, trailing newline) with write_file_atomic.
/// Throws OutputError naming the file on I/O failure, Error when a string is not valid UTF-8.
void write_json_atomic(const std::filesystem::path& path, const nlohmann::json& value);

/// Reads and parses a JSON file. Throws Error naming the file when it cannot be read, or naming
/// the file, line and column when it is not valid JSON.
nlohmann::json read_json(const std::filesystem::path& path);

} // namespace granudrum
