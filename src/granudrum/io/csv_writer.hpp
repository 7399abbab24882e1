// CsvWriter: the numeric time-series files (one row per sample) that survive a killed run and
// are appended to when a run resumes; read_csv_numeric reads them back (tests, resume, tools).
#pragma once

#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <span>
#include <string>
#include <vector>

namespace granudrum {

/// Writes a comma-separated file of numbers: one header line of column names, then rows.
/// Values are printed in the shortest form that reads back to the same double (fmt "{}"), and an
/// integral value below 2^53 in magnitude is printed as an integer ("1200", not "1200.0" or
/// "1.2e+03"); NaN and infinities print as "nan", "inf", "-inf". The file stays open; rows reach
/// the operating system at flush() (or when 64 KiB are pending), so a killed run keeps every row
/// written before its last flush(). A failed flush (disk full, read-only or vanished file system)
/// cuts the file back to its last complete row and keeps the pending rows for a later flush: the
/// file always holds whole rows, each once. I/O failures are OutputError naming the file and the
/// system's reason; bad arguments are Error.
class CsvWriter {
public:
  /// Opens `path` and writes the header, truncating any existing file. With append = true an
  /// existing non-empty file is reopened instead: its header must equal `columns` (Error
  /// otherwise) and an incomplete last line (a run killed mid-row) is cut off; a missing or
  /// empty file is started with the header as usual. Column names must be non-empty, unique and
  /// free of commas, quotes and line breaks.
  CsvWriter(std::filesystem::path path, std::vector<std::string> columns, bool append = false);
  /// Flushes what is pending, ignoring errors (call close() to see them), and closes.
  ~CsvWriter();
  CsvWriter(CsvWriter&& other) noexcept;
  CsvWriter& operator=(CsvWriter&&) = delete;
  CsvWriter(const CsvWriter&) = delete;
  CsvWriter& operator=(const CsvWriter&) = delete;

  /// Appends one row; throws Error when values.size() differs from the number of columns, and
  /// OutputError when the 64 KiB buffer had to be written and that failed.
  void row(std::span<const double> values);
  void row(std::initializer_list<double> values) {
    row(std::span<const double>(values.begin(), values.size()));
  }
  /// Hands the pending rows to the operating system (write; no fsync); throws OutputError on
  /// failure, after cutting the file back to its last complete row.
  void flush();
  /// Flushes and closes the file, reporting any error.
  void close();

  const std::filesystem::path& path() const { return path_; }
  const std::vector<std::string>& columns() const { return columns_; }

private:
  void check_open() const;
  [[noreturn]] void fail(const char* what, int err);

  std::filesystem::path path_;
  std::vector<std::string> columns_;
  int fd_ = -1;                 ///< opened with O_APPEND: every write lands at the end
  std::uint64_t committed_ = 0; ///< bytes of the file that are whole rows (or the header)
  std::string pending_;         ///< rows not yet handed to the operating system
};

/// Reads a CSV file written by CsvWriter (or write_snapshot_csv): a header line, then rows of
/// numbers, all with the header's number of fields. Blank lines are skipped, spaces around fields
/// and a trailing CR are ignored. Stores the column names in *header when header is not null.
/// Throws Error naming the file (and the line and column for malformed content) when the file
/// cannot be read, has no header, a row has the wrong number of fields, or a field is not a
/// number.
std::vector<std::vector<double>> read_csv_numeric(const std::filesystem::path& path,
                                                  std::vector<std::string>* header = nullptr);

} // namespace granudrum
