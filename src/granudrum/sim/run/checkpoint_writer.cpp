// The checkpoint file of a drum run: framing, folder identity, the resume's checks.
#include "granudrum/sim/run/checkpoint_writer.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/io/run_folder.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fmt/format.h>
#include <fstream>
#include <iterator>
#include <sstream>
#include <vector>

namespace granudrum {

namespace {

constexpr std::string_view checkpoint_magic = "GRANUDRUM-CHECKPOINT\n";
// Version 3: the contact history holds the exact normal step's drift offset and the rolling
// torque, and the file ends with the folder identity (below) instead of the wall-clock time of
// version 1, so that its bytes depend on the state alone. Version 4: the contact history also
// holds the exact tangential step's offset. Version 5: the run's state holds the liquid added by
// the spray and the drops (RunState). Older versions are refused.
constexpr std::uint32_t checkpoint_version = 5;
constexpr std::string_view wall_time_file = ".granudrum-wall-time";

std::string canonical_config(const Config& config) {
  Config c = config;
  c.run.threads = 0;
  return to_toml(c);
}

// The keys whose lines differ between two resolved configurations ("granulation.enabled = false
// here, true in the checkpoint").
std::string config_differences(const std::string& saved, const std::string& here) {
  const auto lines = [](const std::string& t) {
    std::vector<std::string> out;
    std::istringstream in(t);
    std::string l;
    while (std::getline(in, l))
      out.push_back(l);
    return out;
  };
  const auto a = lines(saved), b = lines(here);
  if (a.size() != b.size())
    return "its keys differ";
  std::string section, out;
  int shown = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    if (a[k].starts_with('['))
      section = a[k].substr(1, a[k].find(']') - 1);
    if (a[k] == b[k])
      continue;
    if (shown++ == 6) {
      out += "; and more";
      break;
    }
    const auto eq_a = a[k].find(" = "), eq_b = b[k].find(" = ");
    if (eq_a != std::string::npos && eq_b != std::string::npos &&
        a[k].substr(0, eq_a) == b[k].substr(0, eq_b)) {
      out += fmt::format("{}{}.{} = {} in config.toml, {} when the checkpoint was written",
                         out.empty() ? "" : "; ", section, a[k].substr(0, eq_a),
                         b[k].substr(eq_b + 3), a[k].substr(eq_a + 3));
    } else {
      out += fmt::format("{}[{}] '{}' in config.toml, '{}' when the checkpoint was written",
                         out.empty() ? "" : "; ", section, b[k], a[k]);
    }
  }
  return out;
}

} // namespace

void FolderIdentity::append_to(BinaryWriter& w) const {
  BinaryWriter block;
  block.put_string(config);
  block.put(bed_hash);
  block.put(step);
  block.put(series_rows);
  block.put(series_bytes);
  block.put(series_hash);
  w.put_string(block.bytes());
  w.put<std::uint64_t>(block.bytes().size());
}

FolderIdentity FolderIdentity::split_from(std::string& payload, const std::string& what) {
  if (payload.size() < 16)
    throw Error(what + " is truncated (no folder identity)");
  std::uint64_t size = 0;
  std::memcpy(&size, payload.data() + payload.size() - 8, 8);
  if (size > payload.size() - 16)
    throw Error(what + " has a malformed folder identity");
  const std::size_t start = payload.size() - 16 - size;
  BinaryReader in(std::string_view(payload).substr(start, size + 8), what);
  if (in.get<std::uint64_t>() != size) // the block's length prefix repeats its size
    in.fail("malformed folder identity");
  FolderIdentity id;
  id.config = in.get_string();
  id.bed_hash = in.get<std::uint64_t>();
  id.step = in.get<std::uint64_t>();
  id.series_rows = in.get<std::uint64_t>();
  id.series_bytes = in.get<std::uint64_t>();
  id.series_hash = in.get<std::uint64_t>();
  if (!in.at_end())
    in.fail("malformed folder identity");
  payload.resize(start);
  return id;
}

std::optional<SeriesText> series_up_to(const std::filesystem::path& path, std::uint64_t step) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    return std::nullopt;
  SeriesText kept;
  std::string line;
  bool header = true;
  while (std::getline(in, line)) {
    if (in.eof())
      break; // a partial last line (a run killed mid-row)
    if (header) {
      kept.text += line + "\n";
      header = false;
      continue;
    }
    const auto comma = line.find(',');
    if (comma == std::string::npos)
      break;
    double s = 0.0;
    try {
      s = std::stod(line.substr(0, comma));
    } catch (const std::exception&) {
      break;
    }
    if (s > static_cast<double>(step))
      break;
    kept.text += line + "\n";
    ++kept.rows;
  }
  return kept;
}

std::string read_checkpoint_file(const std::filesystem::path& path, std::uint32_t* version_out) {
  require_readable_regular_file(path, "checkpoint");
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw Error(fmt::format("cannot resume: no checkpoint '{}'", path.string()));
  std::ostringstream ss;
  ss << in.rdbuf();
  const std::string bytes = ss.str();
  const std::string what = fmt::format("checkpoint '{}'", path.string());
  if (!bytes.starts_with(checkpoint_magic))
    throw Error(what + " is not a granudrum checkpoint");
  BinaryReader header(std::string_view(bytes).substr(checkpoint_magic.size()), what);
  const auto version = header.get<std::uint32_t>();
  if (version != checkpoint_version) {
    throw Error(fmt::format("{} has format version {}; this granudrum reads version {} (a "
                            "checkpoint of another granudrum version: resume it with that "
                            "version, or start the run again from its bed)",
                            what, version, checkpoint_version));
  }
  const auto size = header.get<std::uint64_t>();
  const auto sum = header.get<std::uint64_t>();
  const std::size_t offset = checkpoint_magic.size() + 4 + 8 + 8;
  if (bytes.size() != offset + size)
    throw Error(what + " is truncated or has trailing bytes");
  std::string payload = bytes.substr(offset);
  if (fnv1a64(payload) != sum)
    throw Error(what + ": checksum mismatch; the file is corrupted");
  if (version_out)
    *version_out = version;
  return payload;
}

std::string read_checkpoint_payload(const std::filesystem::path& path) {
  return read_checkpoint_file(path, nullptr);
}

CheckpointWriter::CheckpointWriter(std::filesystem::path outdir, const Config& config,
                                   const Bed& bed)
    : outdir_(std::move(outdir)), config_(canonical_config(config)), bed_(bed) {}

std::uint64_t CheckpointWriter::bed_hash() {
  if (!bed_hash_)
    bed_hash_ = fnv1a64(format_bed(bed_));
  return *bed_hash_;
}

void CheckpointWriter::write(BinaryWriter& w, std::uint64_t step, double wall_seconds) {
  folder_identity(step).append_to(w);
  const std::string payload = w.take();
  BinaryWriter head;
  head.put(checkpoint_version);
  head.put<std::uint64_t>(payload.size());
  head.put(fnv1a64(payload));
  std::string file(checkpoint_magic);
  file += head.bytes();
  file += payload;
  write_file_atomic(path(), file);
  // Beside the checkpoint, not in it: its bytes depend on the state alone.
  write_file_atomic(outdir_ / wall_time_file, fmt::format("{}\n", wall_seconds));
}

double CheckpointWriter::read_wall_time() const {
  std::ifstream in(outdir_ / wall_time_file);
  double s = 0.0;
  return in >> s && std::isfinite(s) && s >= 0.0 ? s : 0.0;
}

SeriesText CheckpointWriter::check_folder(const FolderIdentity& id) {
  const std::string dir = outdir_.string();
  const std::string& config_here = config_;
  if (id.config != config_here) {
    throw Error(fmt::format(
        "cannot resume '{}': its config.toml is not the configuration the checkpoint was "
        "written with ({}). A resumed run goes on with the configuration it started with: put "
        "the values back, or start a new run with the changed configuration (granudrum run "
        "CONFIG --bed {} -o NEW)",
        dir, config_differences(id.config, config_here), (outdir_ / "bed.txt").string()));
  }
  if (id.bed_hash != bed_hash()) {
    throw Error(fmt::format(
        "cannot resume '{}': its bed.txt is not the bed the checkpoint was written from (it was "
        "replaced or edited); put the run's own bed.txt back, or start the run again in a new "
        "folder (-o NEW)",
        dir));
  }
  std::optional<SeriesText> series = series_up_to(outdir_ / "timeseries.csv", id.step);
  if (!series) {
    throw Error(fmt::format("cannot resume '{}': its timeseries.csv is missing, and the series "
                            "cannot go on without a gap; put it back, or start the run again "
                            "in a new folder (-o NEW)",
                            dir));
  }
  if (series->text.size() != id.series_bytes || fnv1a64(series->text) != id.series_hash) {
    throw Error(fmt::format(
        "cannot resume '{}': its timeseries.csv holds {} rows up to the checkpoint's step {}, "
        "but the checkpoint was written after {} rows{}: the file was trimmed, edited or "
        "replaced, and the series would have a gap. Put the run's own timeseries.csv back, or "
        "start the run again in a new folder (-o NEW)",
        dir, series->rows, id.step, id.series_rows,
        series->rows == id.series_rows ? " with other values" : ""));
  }
  return *series;
}

// The writer's identity of the folder at a checkpoint: the series file holds exactly the rows
// up to this step (each sample is flushed whole).
FolderIdentity CheckpointWriter::folder_identity(std::uint64_t step) {
  FolderIdentity id;
  id.config = config_;
  id.bed_hash = bed_hash();
  id.step = step;
  std::ifstream in(outdir_ / "timeseries.csv", std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  id.series_rows = static_cast<std::uint64_t>(std::count(text.begin(), text.end(), '\n'));
  id.series_rows -= std::min<std::uint64_t>(id.series_rows, 1); // the header
  id.series_bytes = text.size();
  id.series_hash = fnv1a64(text);
  return id;
}

} // namespace granudrum
