// CsvWriter and read_csv_numeric: round-trip numeric CSV with header checks for resumed runs,
// written through a file descriptor so that a failed write can be cut back to whole rows.
#include "granudrum/io/csv_writer.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string_view>
#include <system_error>
#include <utility>

#include <fcntl.h>
#include <unistd.h>

namespace granudrum {

namespace {

std::string system_error_text(int err) {
  return err != 0 ? std::string(std::strerror(err)) : std::string("unknown I/O error");
}

std::string join_header(const std::vector<std::string>& columns) {
  std::string line;
  for (std::size_t c = 0; c < columns.size(); ++c) {
    if (c > 0)
      line += ',';
    line += columns[c];
  }
  return line;
}

std::string_view trim(std::string_view s) {
  const auto is_space = [](char ch) { return ch == ' ' || ch == '\t' || ch == '\r'; };
  while (!s.empty() && is_space(s.front()))
    s.remove_prefix(1);
  while (!s.empty() && is_space(s.back()))
    s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      fields.push_back(trim(line.substr(start)));
      return fields;
    }
    fields.push_back(trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
}

/// Shortest round-trip text of v, with integral values below 2^53 printed as integers.
void append_number(std::string& out, double v) {
  constexpr double exact_integer_limit = 9007199254740992.0; // 2^53
  if (v == std::trunc(v) && std::fabs(v) < exact_integer_limit) {
    if (v == 0.0 && std::signbit(v)) {
      out += "-0";
    } else {
      fmt::format_to(std::back_inserter(out), "{}", static_cast<long long>(v));
    }
  } else {
    fmt::format_to(std::back_inserter(out), "{}", v);
  }
}

} // namespace

CsvWriter::CsvWriter(std::filesystem::path path, std::vector<std::string> columns, bool append)
    : path_(std::move(path)), columns_(std::move(columns)) {
  namespace fs = std::filesystem;
  if (columns_.empty()) {
    throw Error(fmt::format("CSV file '{}': no columns given", path_.string()));
  }
  for (std::size_t c = 0; c < columns_.size(); ++c) {
    const std::string& name = columns_[c];
    if (name.empty() || name.find_first_of(",\"\r\n") != std::string::npos ||
        trim(name).size() != name.size()) {
      throw Error(fmt::format("CSV file '{}': column {} has an invalid name '{}' (it must be "
                              "non-empty, without commas, quotes, line breaks or outer spaces)",
                              path_.string(), c + 1, name));
    }
    if (std::find(columns_.begin(), columns_.begin() + static_cast<std::ptrdiff_t>(c), name) !=
        columns_.begin() + static_cast<std::ptrdiff_t>(c)) {
      throw Error(fmt::format("CSV file '{}': column '{}' appears twice", path_.string(), name));
    }
  }
  const std::string header = join_header(columns_);

  bool write_header = true;
  std::error_code ec;
  if (append && fs::is_regular_file(path_, ec) && fs::file_size(path_, ec) > 0 && !ec) {
    errno = 0;
    std::ifstream in(path_, std::ios::binary);
    if (!in) {
      const int err = errno;
      throw OutputError(
          fmt::format("cannot reopen '{}' to append: {}", path_.string(), system_error_text(err)),
          path_, err);
    }
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    in.close();
    const std::size_t first_newline = text.find('\n');
    std::string_view found = std::string_view(text).substr(0, first_newline);
    if (!found.empty() && found.back() == '\r')
      found.remove_suffix(1);
    if (first_newline == std::string::npos || found != header) {
      throw Error(fmt::format("cannot append to '{}': its header '{}' differs from the expected "
                              "'{}' (was it written by another version or configuration?)",
                              path_.string(), found, header));
    }
    // A run killed mid-row leaves an incomplete last line: cut it off before appending.
    const std::size_t last_newline = text.rfind('\n');
    if (last_newline + 1 < text.size()) {
      fs::resize_file(path_, last_newline + 1, ec);
      if (ec) {
        throw OutputError(fmt::format("cannot append to '{}': cutting off its incomplete last "
                                      "line failed: {}",
                                      path_.string(), ec.message()),
                          path_, ec.value());
      }
    }
    write_header = false;
  }

  // O_APPEND: after a failed write is cut off, the next write lands at the (new) end.
  const int flags = O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC | (write_header ? O_TRUNC : 0);
  errno = 0;
  fd_ = ::open(path_.c_str(), flags, 0666);
  if (fd_ < 0) {
    const int err = errno;
    throw OutputError(
        fmt::format("cannot open '{}' for writing: {}", path_.string(), system_error_text(err)),
        path_, err);
  }
  if (write_header) {
    pending_ = header;
    pending_ += '\n';
  } else {
    const off_t size = ::lseek(fd_, 0, SEEK_END);
    committed_ = size > 0 ? static_cast<std::uint64_t>(size) : 0;
  }
}

CsvWriter::CsvWriter(CsvWriter&& other) noexcept
    : path_(std::move(other.path_)), columns_(std::move(other.columns_)),
      fd_(std::exchange(other.fd_, -1)), committed_(other.committed_),
      pending_(std::move(other.pending_)) {}

CsvWriter::~CsvWriter() {
  if (fd_ < 0)
    return;
  try {
    flush();
  } catch (const Error&) {
    // A destructor cannot report: the file already holds whole rows only (flush cut it back).
  }
  ::close(fd_);
}

void CsvWriter::check_open() const {
  if (fd_ < 0) {
    throw Error(fmt::format("CSV file '{}' is closed", path_.string()));
  }
}

void CsvWriter::fail(const char* what, int err) {
  // Shrinking needs no space: the file keeps its complete rows, without a torn last one, and
  // the pending rows stay for a later flush. (If even that fails, for example on a file system
  // turned read-only, a resumed run cuts the incomplete line when it reopens the file.)
  if (::ftruncate(fd_, static_cast<off_t>(committed_)) != 0) {
    // Nothing more to do here: the error below is the one to report.
  }
  throw OutputError(
      fmt::format("cannot write '{}': {}: {}", path_.string(), what, system_error_text(err)), path_,
      err);
}

void CsvWriter::row(std::span<const double> values) {
  check_open();
  if (values.size() != columns_.size()) {
    throw Error(fmt::format("CSV file '{}': a row has {} values but the header has {} columns ({})",
                            path_.string(), values.size(), columns_.size(), join_header(columns_)));
  }
  for (std::size_t c = 0; c < values.size(); ++c) {
    if (c > 0)
      pending_ += ',';
    append_number(pending_, values[c]);
  }
  pending_ += '\n';
  constexpr std::size_t buffer_limit = 64 * 1024;
  if (pending_.size() >= buffer_limit)
    flush();
}

void CsvWriter::flush() {
  check_open();
  std::size_t done = 0;
  while (done < pending_.size()) {
    errno = 0;
    const ssize_t n = ::write(fd_, pending_.data() + done, pending_.size() - done);
    if (n < 0 && errno == EINTR)
      continue;
    if (n <= 0)
      fail("write failed", n < 0 ? errno : ENOSPC); // write() returning 0: no space either
    done += static_cast<std::size_t>(n);
  }
  committed_ += pending_.size();
  pending_.clear();
}

void CsvWriter::close() {
  if (fd_ < 0)
    return;
  flush();
  const int fd = std::exchange(fd_, -1);
  errno = 0;
  // close() reports what a network file system defers to it.
  if (::close(fd) != 0) {
    const int err = errno;
    throw OutputError(
        fmt::format("cannot write '{}': close failed: {}", path_.string(), system_error_text(err)),
        path_, err);
  }
}

std::vector<std::vector<double>> read_csv_numeric(const std::filesystem::path& path,
                                                  std::vector<std::string>* header) {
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
  std::string line;
  std::size_t line_number = 0;
  std::vector<std::string> names;
  while (std::getline(in, line)) {
    ++line_number;
    if (!trim(line).empty())
      break;
  }
  if (trim(line).empty()) {
    throw Error(
        fmt::format("'{}' is empty: expected a header line of column names", path.string()));
  }
  for (const std::string_view field : split_fields(line)) {
    if (field.empty()) {
      throw Error(fmt::format("'{}' line {}: the header has an empty column name", path.string(),
                              line_number));
    }
    names.emplace_back(field);
  }

  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    ++line_number;
    if (trim(line).empty())
      continue;
    const std::vector<std::string_view> fields = split_fields(line);
    if (fields.size() != names.size()) {
      throw Error(fmt::format("'{}' line {}: {} fields, but the header has {} columns",
                              path.string(), line_number, fields.size(), names.size()));
    }
    std::vector<double>& values = rows.emplace_back(fields.size());
    for (std::size_t c = 0; c < fields.size(); ++c) {
      std::string_view text = fields[c];
      if (text.size() > 1 && text.front() == '+' && text[1] != '-')
        text.remove_prefix(1);
      const char* end = text.data() + text.size();
      auto [ptr, err] = std::from_chars(text.data(), end, values[c]);
      if (err == std::errc::result_out_of_range && ptr == end) {
        // Overflow or a subnormal: strtod gives +-HUGE_VAL or the subnormal value.
        const std::string copy(text);
        values[c] = std::strtod(copy.c_str(), nullptr);
        err = std::errc();
      }
      if (text.empty() || ptr != end || err != std::errc()) {
        throw Error(fmt::format("'{}' line {}, column {} ('{}'): '{}' is not a number",
                                path.string(), line_number, c + 1, names[c], fields[c]));
      }
    }
  }
  if (in.bad()) {
    throw Error(
        fmt::format("cannot read '{}': read failed after line {}", path.string(), line_number));
  }
  if (header != nullptr)
    *header = std::move(names);
  return rows;
}

} // namespace granudrum
