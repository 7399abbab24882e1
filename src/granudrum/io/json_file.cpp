// JSON files and the atomic file write (temporary file + rename, whole or piece by piece) used
// by the writers.
#include "granudrum/io/json_file.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/io/run_folder.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <system_error>
#include <unistd.h>
#include <utility>

namespace granudrum {

namespace {

std::string system_error_text(int err) {
  return err != 0 ? std::string(std::strerror(err)) : std::string("unknown I/O error");
}

} // namespace

AtomicFileWriter::AtomicFileWriter(std::filesystem::path path) : path_(std::move(path)) {
  if (path_.filename().empty()) {
    throw Error(fmt::format("cannot write '{}': the path names no file", path_.string()));
  }
  // The rename of commit() would replace a FIFO or a device node by a plain file (as root,
  // /dev/null).
  require_regular_or_absent(path_, "output");
  tmp_ = path_.parent_path() / fmt::format(".{}.tmp-{}", path_.filename().string(), ::getpid());
  errno = 0;
  file_ = std::fopen(tmp_.c_str(), "wb");
  if (file_ == nullptr) {
    const int err = errno;
    throw OutputError(fmt::format("cannot write '{}': cannot create temporary file '{}': {}",
                                  path_.string(), tmp_.string(), system_error_text(err)),
                      path_, err);
  }
}

AtomicFileWriter::~AtomicFileWriter() {
  if (done_)
    return;
  if (file_ != nullptr)
    std::fclose(file_);
  std::error_code ignored;
  std::filesystem::remove(tmp_, ignored);
}

OutputError AtomicFileWriter::fail(const std::string& what, int err) {
  if (file_ != nullptr) {
    std::fclose(file_);
    file_ = nullptr;
  }
  std::error_code ignored;
  std::filesystem::remove(tmp_, ignored);
  done_ = true;
  return OutputError(
      fmt::format("cannot write '{}': {}: {}", path_.string(), what, system_error_text(err)), path_,
      err);
}

void AtomicFileWriter::write(std::string_view bytes) {
  if (file_ == nullptr)
    throw Error(fmt::format("cannot write '{}': the file is closed", path_.string()));
  errno = 0;
  const std::size_t written = std::fwrite(bytes.data(), 1, bytes.size(), file_);
  if (written != bytes.size())
    throw fail("write failed", errno);
}

void AtomicFileWriter::commit() {
  if (file_ == nullptr)
    throw Error(fmt::format("cannot write '{}': the file is closed", path_.string()));
  errno = 0;
  // fclose flushes the buffer and closes: a full disk (or a network file system's deferred
  // error) shows up here at the latest.
  std::FILE* file = std::exchange(file_, nullptr);
  if (std::fclose(file) != 0)
    throw fail("write failed", errno);
  std::error_code ec;
  std::filesystem::rename(tmp_, path_, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp_, ignored);
    done_ = true;
    throw OutputError(fmt::format("cannot write '{}': rename from '{}' failed: {}", path_.string(),
                                  tmp_.string(), ec.message()),
                      path_, ec.value());
  }
  done_ = true;
}

void write_file_atomic(const std::filesystem::path& path, std::string_view contents) {
  AtomicFileWriter file(path);
  file.write(contents);
  file.commit();
}

void write_json_atomic(const std::filesystem::path& path, const nlohmann::json& value) {
  std::string text;
  try {
    text = value.dump(2);
  } catch (const nlohmann::json::exception& e) {
    throw Error(fmt::format("cannot write '{}': {}", path.string(), e.what()));
  }
  text += '\n';
  write_file_atomic(path, text);
}

nlohmann::json read_json(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    throw Error(fmt::format("cannot read '{}': it is a folder, not a file", path.string()));
  }
  errno = 0;
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int err = errno;
    throw Error(fmt::format("cannot read '{}': {}", path.string(), system_error_text(err)));
  }
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) {
    throw Error(fmt::format("cannot read '{}': read failed", path.string()));
  }
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw Error(fmt::format("'{}' is not valid JSON: {}", path.string(), e.what()));
  }
}

} // namespace granudrum
