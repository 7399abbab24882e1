// JSON files and the atomic whole-file write (temporary file + rename) used by the writers.
#include "granudrum/io/json_file.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/io/run_folder.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <system_error>
#include <unistd.h>

namespace granudrum {

namespace {

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

std::string system_error_text(int err) {
  return err != 0 ? std::string(std::strerror(err)) : std::string("unknown I/O error");
}

} // namespace

void write_file_atomic(const std::filesystem::path& path, std::string_view contents) {
  namespace fs = std::filesystem;
  if (path.filename().empty()) {
    throw Error(fmt::format("cannot write '{}': the path names no file", path.string()));
  }
  // The rename below would replace a FIFO or a device node by a plain file (as root, /dev/null).
  require_regular_or_absent(path, "output");
  const fs::path tmp =
      path.parent_path() / fmt::format(".{}.tmp-{}", path.filename().string(), ::getpid());
  const auto fail = [&](const std::string& what, int err) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    return OutputError(
        fmt::format("cannot write '{}': {}: {}", path.string(), what, system_error_text(err)), path,
        err);
  };

  errno = 0;
  std::unique_ptr<std::FILE, FileCloser> file(std::fopen(tmp.c_str(), "wb"));
  if (!file) {
    const int err = errno;
    throw OutputError(fmt::format("cannot write '{}': cannot create temporary file '{}': {}",
                                  path.string(), tmp.string(), system_error_text(err)),
                      path, err);
  }
  errno = 0;
  const std::size_t written = std::fwrite(contents.data(), 1, contents.size(), file.get());
  if (written != contents.size()) {
    const int err = errno;
    file.reset();
    throw fail("write failed", err);
  }
  errno = 0;
  // fclose flushes the buffer and closes: a full disk (or a network file system's deferred
  // error) shows up here at the latest.
  if (std::fclose(file.release()) != 0) {
    const int err = errno;
    throw fail("write failed", err);
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw OutputError(fmt::format("cannot write '{}': rename from '{}' failed: {}", path.string(),
                                  tmp.string(), ec.message()),
                      path, ec.value());
  }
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
