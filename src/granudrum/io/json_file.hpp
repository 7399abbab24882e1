// JSON files (summary, resolved configuration) and the atomic whole-file write that every
// output writer uses: write to a temporary name in the same folder, then rename over the target.
#pragma once

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string_view>

namespace granudrum {

/// Writes `contents` to `path` atomically: a reader sees either the old file or the complete new
/// one, never a partial file, even if the process is killed mid-write. The data go to a hidden
/// temporary file in the same folder (".<name>.tmp-<pid>"), which is then renamed over `path`.
/// Throws Error naming `path` and the system error text when the folder is missing or
/// unwritable, the disk is full (checked after close), or the rename fails; the temporary file is
/// removed in that case. Does not fsync: the file survives a killed process, not a power cut.
void write_file_atomic(const std::filesystem::path& path, std::string_view contents);

/// Writes `value` pretty-printed (2-space indent, trailing newline) with write_file_atomic.
/// Throws Error naming the file on I/O failure or when a string is not valid UTF-8.
void write_json_atomic(const std::filesystem::path& path, const nlohmann::json& value);

/// Reads and parses a JSON file. Throws Error naming the file when it cannot be read, or naming
/// the file, line and column when it is not valid JSON.
nlohmann::json read_json(const std::filesystem::path& path);

} // namespace granudrum
