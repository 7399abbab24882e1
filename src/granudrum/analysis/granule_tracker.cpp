// GranuleTracker: cluster building, identity choice, accretion/erosion bookkeeping, labels and
// the restart text.
#include "granudrum/analysis/granule_tracker.hpp"

#include "granudrum/core/error.hpp"

#include <algorithm>
#include <charconv>
#include <fmt/format.h>
#include <limits>

namespace granudrum {

GranuleTracker::GranuleTracker(std::vector<ParticleId> initial_members,
                               std::size_t disappear_threshold)
    : members_(std::move(initial_members)), disappear_threshold_(disappear_threshold) {
  std::sort(members_.begin(), members_.end());
  const auto dup = std::adjacent_find(members_.begin(), members_.end());
  if (dup != members_.end()) {
    throw Error(
        fmt::format("GranuleTracker: particle {} appears twice in the initial granule", *dup));
  }
  initial_size_ = members_.size();
  mark_disappeared_if_small();
}

void GranuleTracker::mark_disappeared_if_small() {
  if (!disappeared_ && members_.size() <= disappear_threshold_) {
    disappeared_ = true;
    disappeared_at_sample_ = sample_count_;
  }
}

std::optional<std::uint32_t> GranuleTracker::wet_index_of(ParticleId id) const {
  const auto it =
      std::lower_bound(id_index_.begin(), id_index_.end(), id,
                       [](const auto& entry, ParticleId key) { return entry.first < key; });
  if (it == id_index_.end() || it->first != id)
    return std::nullopt;
  return it->second;
}

namespace {

// Joined and left between two sorted memberships, by one merge walk.
struct MembershipChange {
  std::size_t joined = 0;
  std::size_t left = 0;
};

MembershipChange membership_change(const std::vector<ParticleId>& old_members,
                                   const std::vector<ParticleId>& new_members) {
  MembershipChange change;
  auto old_it = old_members.begin();
  auto new_it = new_members.begin();
  while (old_it != old_members.end() || new_it != new_members.end()) {
    if (new_it == new_members.end() || (old_it != old_members.end() && *old_it < *new_it)) {
      ++change.left;
      ++old_it;
    } else if (old_it == old_members.end() || *new_it < *old_it) {
      ++change.joined;
      ++new_it;
    } else {
      ++old_it;
      ++new_it;
    }
  }
  return change;
}

} // namespace

GranuleSample GranuleTracker::update(std::span<const ParticleId> wet_ids,
                                     std::span<const Bond> bridges) {
  const std::size_t n = wet_ids.size();
  // Labels are int32 and indices uint32; int32's range bounds both.
  if (n > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max())) {
    throw Error(fmt::format("GranuleTracker: {} wet particles are more than it can label", n));
  }
  index_wet_ids(wet_ids);
  unite_bridges(bridges);
  const std::size_t largest = find_roots(wet_ids);
  count_previous_members();
  const std::optional<std::uint32_t> best = choose_identity();
  collect_new_members(best);
  const MembershipChange change = membership_change(members_, new_members_);
  assign_labels(best);

  members_.swap(new_members_);
  ++sample_count_;
  accreted_total_ += change.joined;
  eroded_total_ += change.left;
  // N_g = N_g0 + N_g+ - N_g- holds by construction (|new| = |old| + joined - left); checked
  // always because a broken balance would silently corrupt every fitted rate.
  if (initial_size_ + accreted_total_ != eroded_total_ + members_.size()) {
    throw Error(fmt::format(
        "GranuleTracker: internal error, N_g = {} but N_g0 + N_g+ - N_g- = {} + {} - {}",
        members_.size(), initial_size_, accreted_total_, eroded_total_));
  }
  mark_disappeared_if_small();

  GranuleSample sample;
  sample.size = members_.size();
  sample.accreted_total = accreted_total_;
  sample.eroded_total = eroded_total_;
  sample.joined = change.joined;
  sample.left = change.left;
  sample.clusters = forest_.set_count();
  sample.largest_cluster = largest;
  sample.free_wet = n - members_.size();
  sample.disappeared = disappeared_;
  return sample;
}

void GranuleTracker::index_wet_ids(std::span<const ParticleId> wet_ids) {
  // Sorted (id, index) pairs: id -> index lookups without a map sized by the largest id, and
  // members in id order for free when the granule's cluster is collected.
  const std::size_t n = wet_ids.size();
  id_index_.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    id_index_[i] = {wet_ids[i], static_cast<std::uint32_t>(i)};
  std::sort(id_index_.begin(), id_index_.end());
  for (std::size_t k = 1; k < n; ++k) {
    if (id_index_[k].first == id_index_[k - 1].first) {
      throw Error(
          fmt::format("GranuleTracker: wet particle {} is listed twice", id_index_[k].first));
    }
  }
}

void GranuleTracker::unite_bridges(std::span<const Bond> bridges) {
  forest_.reset(id_index_.size());
  for (const Bond& bond : bridges) {
    if (bond.a == bond.b)
      continue;
    const auto ia = wet_index_of(bond.a);
    const auto ib = wet_index_of(bond.b);
    if (!ia || !ib) {
      throw Error(fmt::format(
          "GranuleTracker: bridge {}-{} joins particle {}, which is not in the wet list "
          "(bridges form between wet particles only)",
          bond.a, bond.b, ia ? bond.b : bond.a));
    }
    forest_.unite(*ia, *ib);
  }
}

std::size_t GranuleTracker::find_roots(std::span<const ParticleId> wet_ids) {
  const std::size_t n = wet_ids.size();
  root_.resize(n);
  previous_in_.assign(n, 0);
  smallest_id_.assign(n, invalid_particle_id);
  std::size_t largest = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto r = static_cast<std::uint32_t>(forest_.find(i));
    root_[i] = r;
    smallest_id_[r] = std::min(smallest_id_[r], wet_ids[i]);
    if (r == i)
      largest = std::max(largest, forest_.size_of(i));
  }
  return largest;
}

void GranuleTracker::count_previous_members() {
  // Both lists are sorted by id, so one merge walk.
  const std::size_t n = id_index_.size();
  std::size_t k = 0;
  for (const ParticleId id : members_) {
    while (k < n && id_index_[k].first < id)
      ++k;
    if (k == n)
      break;
    if (id_index_[k].first == id)
      ++previous_in_[root_[id_index_[k].second]];
  }
}

std::optional<std::uint32_t> GranuleTracker::choose_identity() {
  // Most previous members, then the larger cluster, then the smaller smallest id.
  const std::size_t n = root_.size();
  std::optional<std::uint32_t> best;
  for (std::uint32_t r = 0; r < n; ++r) {
    if (root_[r] != r || previous_in_[r] == 0)
      continue;
    if (!best) {
      best = r;
      continue;
    }
    const std::uint32_t b = *best;
    const std::size_t size_r = forest_.size_of(r);
    const std::size_t size_b = forest_.size_of(b);
    if (previous_in_[r] != previous_in_[b]) {
      if (previous_in_[r] > previous_in_[b])
        best = r;
    } else if (size_r != size_b) {
      if (size_r > size_b)
        best = r;
    } else if (smallest_id_[r] < smallest_id_[b]) {
      best = r;
    }
  }
  return best;
}

void GranuleTracker::collect_new_members(std::optional<std::uint32_t> best) {
  new_members_.clear();
  if (best) {
    for (const auto& [id, index] : id_index_) {
      if (root_[index] == *best)
        new_members_.push_back(id);
    }
  }
}

void GranuleTracker::assign_labels(std::optional<std::uint32_t> best) {
  // The granule 0, the rest by decreasing size then increasing smallest id.
  const std::size_t n = root_.size();
  order_.clear();
  for (std::uint32_t r = 0; r < n; ++r) {
    if (root_[r] == r && (!best || r != *best))
      order_.push_back(r);
  }
  std::sort(order_.begin(), order_.end(), [this](std::uint32_t x, std::uint32_t y) {
    const std::size_t sx = forest_.size_of(x);
    const std::size_t sy = forest_.size_of(y);
    if (sx != sy)
      return sx > sy;
    return smallest_id_[x] < smallest_id_[y];
  });
  root_label_.resize(n);
  if (best)
    root_label_[*best] = 0;
  for (std::size_t k = 0; k < order_.size(); ++k)
    root_label_[order_[k]] = static_cast<std::int32_t>(k + 1);
  labels_.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    labels_[i] = root_label_[root_[i]];
}

std::string GranuleTracker::serialize() const {
  std::string s;
  s += fmt::format("granudrum-granule-tracker {}\n", format_version);
  s += fmt::format("initial_size {}\n", initial_size_);
  s += fmt::format("disappear_threshold {}\n", disappear_threshold_);
  s += fmt::format("accreted_total {}\n", accreted_total_);
  s += fmt::format("eroded_total {}\n", eroded_total_);
  s += fmt::format("sample_count {}\n", sample_count_);
  s += fmt::format("disappeared {}\n", disappeared_ ? 1 : 0);
  if (disappeared_at_sample_) {
    s += fmt::format("disappeared_at_sample {}\n", *disappeared_at_sample_);
  } else {
    s += "disappeared_at_sample none\n";
  }
  s += fmt::format("members {}\n", members_.size());
  // A fixed number of ids per line keeps the lines short for people reading a checkpoint.
  constexpr std::size_t per_line = 16;
  for (std::size_t k = 0; k < members_.size(); ++k) {
    s += fmt::format("{}", members_[k]);
    s += (k % per_line == per_line - 1 || k + 1 == members_.size()) ? '\n' : ' ';
  }
  s += "end\n";
  return s;
}

namespace {

// Line-by-line reader of the tracker text; every failure names the line.
class TrackerReader {
public:
  explicit TrackerReader(std::string_view text) : text_(text) {}

  std::string_view next_line() {
    if (pos_ >= text_.size())
      fail("the text ends early (missing lines)");
    const std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos)
      fail("the text is truncated (last line has no newline)");
    const std::string_view line = text_.substr(pos_, end - pos_);
    pos_ = end + 1;
    ++line_no_;
    return line;
  }

  bool at_end() const { return pos_ >= text_.size(); }

  // A line "key value"; returns the value.
  std::string_view field(std::string_view key) {
    const std::string_view line = next_line();
    if (line.size() <= key.size() || line.substr(0, key.size()) != key || line[key.size()] != ' ') {
      fail(fmt::format("expected '{} <value>', found '{}'", key, line));
    }
    return line.substr(key.size() + 1);
  }

  std::uint64_t number(std::string_view token, std::string_view what) const {
    std::uint64_t value = 0;
    const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (token.empty() || ec != std::errc{} || ptr != token.data() + token.size()) {
      fail(fmt::format("{} '{}' is not a non-negative integer", what, token));
    }
    return value;
  }

  std::uint64_t number_field(std::string_view key) { return number(field(key), key); }

  [[noreturn]] void fail(const std::string& why) const {
    throw Error(fmt::format("granule tracker state, line {}: {}", line_no_, why));
  }

private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::size_t line_no_ = 0;
};

} // namespace

GranuleTracker GranuleTracker::deserialize(std::string_view text) {
  TrackerReader in(text);
  const std::uint64_t version = in.number_field("granudrum-granule-tracker");
  if (version != static_cast<std::uint64_t>(format_version)) {
    in.fail(fmt::format("unsupported version {} (this build reads version {})", version,
                        format_version));
  }
  GranuleTracker t;
  const std::uint64_t initial = in.number_field("initial_size");
  const std::uint64_t threshold = in.number_field("disappear_threshold");
  if (initial > std::numeric_limits<std::uint32_t>::max() ||
      threshold > std::numeric_limits<std::uint32_t>::max()) {
    in.fail("initial_size or disappear_threshold is out of range");
  }
  t.initial_size_ = static_cast<std::size_t>(initial);
  t.disappear_threshold_ = static_cast<std::size_t>(threshold);
  t.accreted_total_ = in.number_field("accreted_total");
  t.eroded_total_ = in.number_field("eroded_total");
  t.sample_count_ = in.number_field("sample_count");
  const std::string_view disappeared = in.field("disappeared");
  if (disappeared != "0" && disappeared != "1")
    in.fail(fmt::format("disappeared '{}' is not 0 or 1", disappeared));
  t.disappeared_ = disappeared == "1";
  const std::string_view at = in.field("disappeared_at_sample");
  if (at != "none")
    t.disappeared_at_sample_ = in.number(at, "disappeared_at_sample");
  if (t.disappeared_ != t.disappeared_at_sample_.has_value()) {
    in.fail("disappeared and disappeared_at_sample disagree");
  }
  if (t.disappeared_at_sample_ && *t.disappeared_at_sample_ > t.sample_count_) {
    in.fail("disappeared_at_sample is after sample_count");
  }
  const std::uint64_t count = in.number_field("members");
  if (count > std::numeric_limits<std::uint32_t>::max())
    in.fail("members count is out of range");

  // Reserve no more than the text could hold, so a damaged count cannot force a huge allocation.
  t.members_.reserve(std::min<std::size_t>(static_cast<std::size_t>(count), text.size() / 2));
  while (true) {
    const std::string_view line = in.next_line();
    if (line == "end")
      break;
    // Single spaces between ids, none at either end: serialize() writes nothing else.
    for (std::size_t p = 0;;) {
      const std::size_t q = std::min(line.find(' ', p), line.size());
      const std::uint64_t id = in.number(line.substr(p, q - p), "member id");
      if (id >= invalid_particle_id)
        in.fail(fmt::format("member id {} is out of range", id));
      if (!t.members_.empty() && id <= t.members_.back()) {
        in.fail(fmt::format("member ids are not strictly increasing at {}", id));
      }
      t.members_.push_back(static_cast<ParticleId>(id));
      if (q == line.size())
        break;
      p = q + 1;
    }
    if (t.members_.size() > count)
      in.fail(fmt::format("more member ids than the {} announced", count));
  }
  if (t.members_.size() != count) {
    in.fail(fmt::format("{} member ids where {} were announced", t.members_.size(), count));
  }
  if (!in.at_end())
    in.fail("unexpected text after 'end'");

  if (t.initial_size_ + t.accreted_total_ != t.eroded_total_ + t.members_.size()) {
    in.fail(fmt::format("members {} != initial_size + accreted_total - eroded_total = {} + {} - {}",
                        t.members_.size(), t.initial_size_, t.accreted_total_, t.eroded_total_));
  }
  if (t.members_.size() <= t.disappear_threshold_ && !t.disappeared_) {
    in.fail("the granule is at or below its threshold but not marked disappeared");
  }
  if (t.sample_count_ == 0 && (t.accreted_total_ != 0 || t.eroded_total_ != 0)) {
    in.fail("accretion or erosion counted before any sample");
  }
  return t;
}

} // namespace granudrum
