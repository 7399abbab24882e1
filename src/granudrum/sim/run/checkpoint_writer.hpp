// The checkpoint of a drum run: the file's framing (magic, version, size, checksum), the folder
// identity that a resume checks, and the writer of checkpoint.bin with its trigger.
#pragma once

#include "granudrum/core/binary_io.hpp"
#include "granudrum/io/bed_file.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/sim/run/trigger.hpp"

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

namespace granudrum {

/// Reads a checkpoint file and checks its framing (magic, version, size, checksum); returns the
/// payload. Throws Error naming the file and the problem (missing, truncated, corrupted, version).
std::string read_checkpoint_payload(const std::filesystem::path& path);
/// The same, and the file's format version in *version (1: ends with the wall time; 2: ends
/// with the folder identity that a resume checks).
std::string read_checkpoint_file(const std::filesystem::path& path, std::uint32_t* version);

/// What a checkpoint belongs to, so that a resume can check that the folder's other files are
/// the ones it was written with: the resolved configuration (run.threads aside, which may change
/// between segments), the bed and the time series up to the checkpoint's step.
struct FolderIdentity {
  std::string config;
  std::uint64_t bed_hash = 0;
  std::uint64_t step = 0;
  std::uint64_t series_rows = 0, series_bytes = 0, series_hash = 0;

  /// Written last in the payload, followed by its own size, so that a resume finds it before
  /// it parses the rest.
  void append_to(BinaryWriter& w) const;
  /// Splits the identity off the end of `payload`.
  static FolderIdentity split_from(std::string& payload, const std::string& what);
};

/// The rows of a series file, as whole lines, with the header.
struct SeriesText {
  std::string text;
  std::uint64_t rows = 0;
};

/// The rows of a series file up to and including `step` (all of them when step is the largest
/// value), as whole lines; nullopt when the file is missing.
std::optional<SeriesText> series_up_to(const std::filesystem::path& path, std::uint64_t step);

/// The writer of OUTDIR/checkpoint.bin (on the writer process) and its trigger
/// (run.checkpoint_every_rotations); it also checks, at a resume, that the folder is the one the
/// checkpoint was written in.
class CheckpointWriter {
public:
  /// `bed` must outlive the writer (its hash is taken at the first use). Its trigger is set by
  /// the run (run.checkpoint_every_rotations in steps).
  CheckpointWriter(std::filesystem::path outdir, const Config& config, const Bed& bed);

  /// Frames `payload` (the run's state) with the folder identity at `step` and writes it
  /// atomically, and the wall-clock seconds beside it (not in it: its bytes depend on the state
  /// alone).
  void write(BinaryWriter& payload, std::uint64_t step, double wall_seconds);
  /// At a resume: checks that the folder's configuration, bed and time series are the ones the
  /// checkpoint was written with; returns the series up to the checkpoint.
  SeriesText check_folder(const FolderIdentity& id);
  /// The wall-clock seconds of the segments before, as saved beside the checkpoint (0 if none).
  double read_wall_time() const;
  std::filesystem::path path() const { return outdir_ / "checkpoint.bin"; }

  PeriodicTrigger trigger;

private:
  std::uint64_t bed_hash();
  FolderIdentity folder_identity(std::uint64_t step);

  std::filesystem::path outdir_;
  std::string config_; ///< canonical: run.threads aside
  const Bed& bed_;
  std::optional<std::uint64_t> bed_hash_;
};

} // namespace granudrum
