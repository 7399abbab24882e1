// GranulePopulation: clusters of a sample, the overlap of previous and current granules, the
// identity and event rules of the header, and the restart text.
#include "granudrum/analysis/granule_population.hpp"

#include "granudrum/core/error.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <optional>
#include <tuple>

namespace granudrum {

std::string_view to_string(PopulationEventKind kind) {
  switch (kind) {
  case PopulationEventKind::Nucleation:
    return "nucleation";
  case PopulationEventKind::Coalescence:
    return "coalescence";
  case PopulationEventKind::Breakage:
    return "breakage";
  case PopulationEventKind::Accretion:
    return "accretion";
  case PopulationEventKind::Erosion:
    return "erosion";
  case PopulationEventKind::Disappearance:
    return "disappearance";
  }
  return "unknown";
}

GranulePopulation::GranulePopulation(std::size_t min_granule_size) : min_size_(min_granule_size) {
  if (min_granule_size < 2) {
    throw Error(fmt::format("GranulePopulation: min_granule_size = {} is below 2; a granule needs "
                            "at least two bridged particles",
                            min_granule_size));
  }
}

void GranulePopulation::index_members() {
  members_.clear();
  for (std::size_t g = 0; g < granules_.size(); ++g) {
    for (ParticleId id : granules_[g].members)
      members_.push_back({id, static_cast<std::uint32_t>(g), 0.0});
  }
  std::sort(members_.begin(), members_.end(),
            [](const Member& a, const Member& b) { return a.id < b.id; });
}

namespace {

// A link between previous granule p and current granule c with the particles they share.
struct Link {
  std::uint32_t p;
  std::uint32_t c;
  std::size_t count = 0;
  double volume_m3 = 0.0;
  bool structural = false;
};

// A cluster of the current sample with at least min_size particles.
struct Current {
  std::vector<std::uint32_t> indices; // into the sample's particles, by increasing id
  ParticleId smallest = 0;
};

constexpr std::uint32_t none = std::numeric_limits<std::uint32_t>::max();

void check_sample(std::uint64_t sample_count, double previous_time_s, double time_s,
                  std::span<const PopulationParticle> particles) {
  if (!std::isfinite(time_s)) {
    throw Error(fmt::format("GranulePopulation: sample time {} is not finite", time_s));
  }
  if (sample_count > 0 && !(time_s > previous_time_s)) {
    throw Error(fmt::format("GranulePopulation: sample time {} s is not after the previous "
                            "sample's {} s; samples must come in increasing time",
                            time_s, previous_time_s));
  }
  const std::size_t n = particles.size();
  if (n > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max())) {
    throw Error(fmt::format("GranulePopulation: {} wet particles are more than it can index", n));
  }
  for (const PopulationParticle& q : particles) {
    if (!(std::isfinite(q.volume_m3) && q.volume_m3 >= 0.0 && std::isfinite(q.liquid_m3) &&
          q.liquid_m3 >= 0.0 && std::isfinite(q.position_m.x) && std::isfinite(q.position_m.y) &&
          std::isfinite(q.position_m.z))) {
      throw Error(fmt::format("GranulePopulation: particle {} has a volume, liquid or position "
                              "that is negative or not finite",
                              q.id));
    }
  }
}

// Members, volume, liquid, centre and radius of gyration of granule g from its particles.
void measure_granule(Granule& g, const std::vector<std::uint32_t>& indices,
                     std::span<const PopulationParticle> particles) {
  g.count = indices.size();
  double total = 0.0;
  for (std::uint32_t i : indices) {
    const PopulationParticle& q = particles[i];
    g.members.push_back(q.id);
    g.volume_m3 += q.volume_m3;
    g.liquid_m3 += q.liquid_m3;
    g.centre_m += q.position_m * q.volume_m3;
    total += q.volume_m3;
  }
  // Particles of zero volume (allowed as input) would leave no centre: fall back to the mean.
  const bool weighted = total > 0.0;
  if (!weighted) {
    for (std::uint32_t i : indices)
      g.centre_m += particles[i].position_m;
  }
  g.centre_m = g.centre_m / (weighted ? total : static_cast<double>(g.count));
  double rg2 = 0.0;
  for (std::uint32_t i : indices) {
    const Vec3 d = particles[i].position_m - g.centre_m;
    rg2 += (weighted ? particles[i].volume_m3 : 1.0) * dot(d, d);
  }
  g.radius_of_gyration_m = std::sqrt(rg2 / (weighted ? total : static_cast<double>(g.count)));
}

void sort_parts(std::vector<GranulePart>& parts) {
  std::sort(parts.begin(), parts.end(), [](const GranulePart& a, const GranulePart& b) {
    if (a.count != b.count)
      return a.count > b.count;
    return a.granule < b.granule;
  });
}

} // namespace

// The working state of one update(): the sample indexed by id, its granules and their links to
// the previous ones. Each method is one phase; update() calls them in order and each reads what
// the ones before it filled.
class GranulePopulation::Update {
public:
  Update(GranulePopulation& population, double time_s,
         std::span<const PopulationParticle> particles);

  void unite_bridges(std::span<const Bond> bridges);
  void find_current_granules();
  void link_previous_granules();
  void choose_heirs();
  void choose_sources();
  void make_granules();
  void find_events();
  void commit();

private:
  std::optional<std::uint32_t> index_of(ParticleId id) const;
  PopulationEvent event(PopulationEventKind kind, GranuleId id, std::size_t count,
                        double volume) const;
  void current_granule_events();
  void previous_granule_events();
  void erosion_events();
  void check_balances() const;

  GranulePopulation& pop_;
  const double time_s_;
  const std::span<const PopulationParticle> particles_;
  const std::size_t n_prev_;
  // (id, index) sorted by id: id lookups by binary search, clusters in id order for free.
  std::vector<std::pair<ParticleId, std::uint32_t>> by_id_;
  std::vector<Current> current_;
  std::vector<std::int32_t> granule_of_index_;
  std::vector<Link> links_;
  std::vector<std::uint32_t> heir_;    // per previous granule: its heir in current_, or none
  std::vector<std::size_t> heir_link_; // per previous granule: the link to its heir
  std::vector<std::uint32_t> source_;  // per current granule: the previous one it goes on, or none
  std::vector<Granule> next_;          // the granules of this sample, in the order of current_
  std::vector<std::vector<std::size_t>> in_, out_; // structural links into each C, out of each P
  std::vector<std::size_t> accreted_, eroded_;
};

const std::vector<PopulationEvent>&
GranulePopulation::update(double time_s, std::span<const PopulationParticle> particles,
                          std::span<const Bond> bridges) {
  check_sample(sample_count_, time_s_, time_s, particles);
  Update step(*this, time_s, particles);
  step.unite_bridges(bridges);
  step.find_current_granules();
  step.link_previous_granules();
  step.choose_heirs();
  step.choose_sources();
  step.make_granules();
  events_.clear();
  if (sample_count_ > 0)
    step.find_events();
  step.commit();
  return events_;
}

GranulePopulation::Update::Update(GranulePopulation& population, double time_s,
                                  std::span<const PopulationParticle> particles)
    : pop_(population), time_s_(time_s), particles_(particles),
      n_prev_(population.granules_.size()) {
  const std::size_t n = particles.size();
  by_id_.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    by_id_[i] = {particles[i].id, static_cast<std::uint32_t>(i)};
  std::sort(by_id_.begin(), by_id_.end());
  for (std::size_t k = 1; k < n; ++k) {
    if (by_id_[k].first == by_id_[k - 1].first) {
      throw Error(
          fmt::format("GranulePopulation: wet particle {} is listed twice", by_id_[k].first));
    }
  }
}

std::optional<std::uint32_t> GranulePopulation::Update::index_of(ParticleId id) const {
  const auto it = std::lower_bound(by_id_.begin(), by_id_.end(), id,
                                   [](const auto& e, ParticleId key) { return e.first < key; });
  if (it == by_id_.end() || it->first != id)
    return std::nullopt;
  return it->second;
}

void GranulePopulation::Update::unite_bridges(std::span<const Bond> bridges) {
  pop_.forest_.reset(particles_.size());
  for (const Bond& bond : bridges) {
    if (bond.a == bond.b)
      continue;
    const auto ia = index_of(bond.a);
    const auto ib = index_of(bond.b);
    if (!ia || !ib) {
      throw Error(fmt::format(
          "GranulePopulation: bridge {}-{} joins particle {}, which is not in the wet list "
          "(bridges form between wet particles only)",
          bond.a, bond.b, ia ? bond.b : bond.a));
    }
    pop_.forest_.unite(*ia, *ib);
  }
}

void GranulePopulation::Update::find_current_granules() {
  // Clusters of at least min_size_, by decreasing count then smallest id (the order in which new
  // ids are issued).
  const std::size_t n = particles_.size();
  std::vector<std::int32_t> cluster_of_root(n, -1);
  for (const auto& [id, index] : by_id_) {
    const std::size_t root = pop_.forest_.find(index);
    if (pop_.forest_.size_of(root) < pop_.min_size_)
      continue;
    if (cluster_of_root[root] < 0) {
      cluster_of_root[root] = static_cast<std::int32_t>(current_.size());
      current_.push_back({{}, id});
    }
    current_[static_cast<std::size_t>(cluster_of_root[root])].indices.push_back(index);
  }
  std::sort(current_.begin(), current_.end(), [](const Current& a, const Current& b) {
    if (a.indices.size() != b.indices.size())
      return a.indices.size() > b.indices.size();
    return a.smallest < b.smallest;
  });
  granule_of_index_.assign(n, -1);
  for (std::size_t c = 0; c < current_.size(); ++c) {
    for (std::uint32_t i : current_[c].indices)
      granule_of_index_[i] = static_cast<std::int32_t>(c);
  }
}

void GranulePopulation::Update::link_previous_granules() {
  // Overlaps of each previous granule with the current ones.
  std::vector<std::vector<std::pair<std::uint32_t, double>>> hits(n_prev_);
  for (const Member& m : pop_.members_) {
    const auto i = index_of(m.id);
    if (!i || granule_of_index_[*i] < 0)
      continue;
    hits[m.granule].push_back({static_cast<std::uint32_t>(granule_of_index_[*i]), m.volume_m3});
  }
  for (std::uint32_t p = 0; p < n_prev_; ++p) {
    auto& h = hits[p];
    std::sort(h.begin(), h.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (std::size_t k = 0; k < h.size(); ++k) {
      if (k == 0 || h[k].first != h[k - 1].first)
        links_.push_back({p, h[k].first, 0, 0.0, false});
      ++links_.back().count;
      links_.back().volume_m3 += h[k].second;
    }
  }
}

void GranulePopulation::Update::choose_heirs() {
  // heir(P): most shared particles, then the larger C, then the smaller smallest member.
  heir_.assign(n_prev_, none);
  heir_link_.assign(n_prev_, 0);
  for (std::size_t k = 0; k < links_.size(); ++k) {
    const Link& l = links_[k];
    const std::uint32_t h = heir_[l.p];
    bool better = h == none;
    if (!better) {
      const Link& b = links_[heir_link_[l.p]];
      const std::size_t size_l = current_[l.c].indices.size();
      const std::size_t size_b = current_[b.c].indices.size();
      better = std::tie(l.count, size_l) > std::tie(b.count, size_b) ||
               (l.count == b.count && size_l == size_b &&
                current_[l.c].smallest < current_[b.c].smallest);
    }
    if (better) {
      heir_[l.p] = l.c;
      heir_link_[l.p] = k;
    }
  }
  for (Link& l : links_)
    l.structural = heir_[l.p] == l.c || l.count >= pop_.min_size_;
}

void GranulePopulation::Update::choose_sources() {
  // Identity of each C: among the P whose heir it is, the one that gave most particles, then the
  // larger P, then the older id. The rest get new ids in the order of `current_`.
  const std::vector<Granule>& previous = pop_.granules_;
  source_.assign(current_.size(), none);
  for (const Link& l : links_) {
    if (heir_[l.p] != l.c)
      continue;
    const std::uint32_t s = source_[l.c];
    bool better = s == none;
    if (!better) {
      const Link& b = links_[heir_link_[s]];
      better = std::tie(l.count, previous[l.p].count) > std::tie(b.count, previous[s].count) ||
               (l.count == b.count && previous[l.p].count == previous[s].count &&
                previous[l.p].id < previous[s].id);
    }
    if (better)
      source_[l.c] = l.p;
  }
}

void GranulePopulation::Update::make_granules() {
  next_.resize(current_.size());
  for (std::size_t c = 0; c < current_.size(); ++c) {
    Granule& g = next_[c];
    if (source_[c] != none) {
      g.id = pop_.granules_[source_[c]].id;
      g.born_s = pop_.granules_[source_[c]].born_s;
    } else {
      g.id = pop_.next_id_++;
      g.born_s = time_s_;
    }
    measure_granule(g, current_[c].indices, particles_);
  }
}

PopulationEvent GranulePopulation::Update::event(PopulationEventKind kind, GranuleId id,
                                                 std::size_t count, double volume) const {
  PopulationEvent e;
  e.kind = kind;
  e.time_s = time_s_;
  e.previous_time_s = pop_.time_s_;
  e.granule = id;
  e.count = count;
  e.volume_m3 = volume;
  return e;
}

void GranulePopulation::Update::find_events() {
  in_.resize(current_.size());
  out_.resize(n_prev_);
  for (std::size_t k = 0; k < links_.size(); ++k) {
    if (!links_[k].structural)
      continue;
    in_[links_[k].c].push_back(k);
    out_[links_[k].p].push_back(k);
  }
  accreted_.assign(current_.size(), 0);
  eroded_.assign(n_prev_, 0);
  current_granule_events();
  previous_granule_events();
  erosion_events();
  check_balances();
  std::stable_sort(pop_.events_.begin(), pop_.events_.end(),
                   [](const PopulationEvent& a, const PopulationEvent& b) {
                     return std::tie(a.kind, a.granule, a.particle) <
                            std::tie(b.kind, b.granule, b.particle);
                   });
}

void GranulePopulation::Update::current_granule_events() {
  std::vector<PopulationEvent>& events = pop_.events_;
  const std::vector<Member>& members = pop_.members_;
  for (std::size_t c = 0; c < current_.size(); ++c) {
    const Granule& g = next_[c];
    if (in_[c].empty()) {
      events.push_back(event(PopulationEventKind::Nucleation, g.id, g.count, g.volume_m3));
      continue;
    }
    if (in_[c].size() >= 2) {
      PopulationEvent e = event(PopulationEventKind::Coalescence, g.id, g.count, g.volume_m3);
      for (std::size_t k : in_[c])
        e.parts.push_back({pop_.granules_[links_[k].p].id, links_[k].count, links_[k].volume_m3});
      sort_parts(e.parts);
      events.push_back(std::move(e));
    }
    // Accretion: members that were in no previous granule or came over a non-structural link.
    for (std::uint32_t i : current_[c].indices) {
      const ParticleId id = particles_[i].id;
      const auto m = std::lower_bound(members.begin(), members.end(), id,
                                      [](const Member& a, ParticleId key) { return a.id < key; });
      bool counted = false;
      if (m != members.end() && m->id == id) {
        for (std::size_t k : in_[c])
          counted = counted || links_[k].p == m->granule;
      }
      if (!counted) {
        PopulationEvent e = event(PopulationEventKind::Accretion, g.id, 1, particles_[i].volume_m3);
        e.particle = id;
        events.push_back(std::move(e));
        ++accreted_[c];
      }
    }
  }
}

void GranulePopulation::Update::previous_granule_events() {
  for (std::uint32_t p = 0; p < n_prev_; ++p) {
    const Granule& g = pop_.granules_[p];
    if (heir_[p] == none) {
      pop_.events_.push_back(event(PopulationEventKind::Disappearance, g.id, g.count, g.volume_m3));
      continue;
    }
    if (out_[p].size() >= 2) {
      PopulationEvent e = event(PopulationEventKind::Breakage, g.id, g.count, g.volume_m3);
      for (std::size_t k : out_[p])
        e.parts.push_back({next_[links_[k].c].id, links_[k].count, links_[k].volume_m3});
      sort_parts(e.parts);
      pop_.events_.push_back(std::move(e));
    }
  }
}

void GranulePopulation::Update::erosion_events() {
  // Members of a P with an heir that are in no granule now or left over a non-structural link.
  // members_ is in id order, so erosions come out in id order.
  for (const Member& m : pop_.members_) {
    if (heir_[m.granule] == none)
      continue;
    const auto i = index_of(m.id);
    bool counted = false;
    if (i && granule_of_index_[*i] >= 0) {
      const auto c = static_cast<std::uint32_t>(granule_of_index_[*i]);
      for (std::size_t k : out_[m.granule])
        counted = counted || links_[k].c == c;
    }
    if (!counted) {
      PopulationEvent e =
          event(PopulationEventKind::Erosion, pop_.granules_[m.granule].id, 1, m.volume_m3);
      e.particle = m.id;
      pop_.events_.push_back(std::move(e));
      ++eroded_[m.granule];
    }
  }
}

void GranulePopulation::Update::check_balances() const {
  // The balances of the header hold by construction; a broken one would corrupt every rate
  // computed from the events, so they are checked always.
  std::vector<std::size_t> in_sum(current_.size(), 0), out_sum(n_prev_, 0);
  for (const Link& l : links_) {
    if (l.structural) {
      in_sum[l.c] += l.count;
      out_sum[l.p] += l.count;
    }
  }
  for (std::size_t c = 0; c < current_.size(); ++c) {
    if (!in_[c].empty() && in_sum[c] + accreted_[c] != next_[c].count) {
      throw Error(fmt::format("GranulePopulation: internal error, granule {} has {} particles "
                              "but {} came over links and {} by accretion",
                              next_[c].id, next_[c].count, in_sum[c], accreted_[c]));
    }
  }
  const std::vector<Granule>& previous = pop_.granules_;
  for (std::uint32_t p = 0; p < n_prev_; ++p) {
    if (heir_[p] != none && out_sum[p] + eroded_[p] != previous[p].count) {
      throw Error(fmt::format("GranulePopulation: internal error, granule {} had {} particles "
                              "but {} went over links and {} by erosion",
                              previous[p].id, previous[p].count, out_sum[p], eroded_[p]));
    }
  }
}

void GranulePopulation::Update::commit() {
  std::sort(next_.begin(), next_.end(),
            [](const Granule& a, const Granule& b) { return a.id < b.id; });
  pop_.granules_ = std::move(next_);
  pop_.index_members();
  for (Member& m : pop_.members_)
    m.volume_m3 = particles_[*index_of(m.id)].volume_m3;
  pop_.time_s_ = time_s_;
  ++pop_.sample_count_;
}

std::string GranulePopulation::serialize() const {
  std::string s;
  s += fmt::format("granudrum-granule-population {}\n", format_version);
  s += fmt::format("min_granule_size {}\n", min_size_);
  s += fmt::format("sample_count {}\n", sample_count_);
  s += fmt::format("time_s {}\n", time_s_); // fmt's shortest form reads back exactly
  s += fmt::format("next_id {}\n", next_id_);
  s += fmt::format("granules {}\n", granules_.size());
  for (const Granule& g : granules_) {
    s +=
        fmt::format("granule {} {} {} {} {} {} {} {} {}\n", g.id, g.count, g.volume_m3, g.liquid_m3,
                    g.centre_m.x, g.centre_m.y, g.centre_m.z, g.radius_of_gyration_m, g.born_s);
    // Each member with its volume: a member no longer wet at the next sample still needs it.
    for (ParticleId id : g.members) {
      const auto m = std::lower_bound(members_.begin(), members_.end(), id,
                                      [](const Member& a, ParticleId key) { return a.id < key; });
      s += fmt::format("{} {}\n", id, m->volume_m3);
    }
  }
  s += "end\n";
  return s;
}

namespace {

// Line-by-line reader of the population text; every failure names the line.
class PopulationReader {
public:
  explicit PopulationReader(std::string_view text) : text_(text) {}

  std::vector<std::string_view> line_tokens() {
    if (pos_ >= text_.size())
      fail("the text ends early (missing lines)");
    const std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos)
      fail("the text is truncated (last line has no newline)");
    const std::string_view line = text_.substr(pos_, end - pos_);
    pos_ = end + 1;
    ++line_no_;
    std::vector<std::string_view> tokens;
    for (std::size_t p = 0; p < line.size();) {
      const std::size_t q = std::min(line.find(' ', p), line.size());
      if (q > p)
        tokens.push_back(line.substr(p, q - p));
      p = q + 1;
    }
    return tokens;
  }

  // A line "key v1 v2 ...", with exactly `values` values after the key.
  std::vector<std::string_view> keyed(std::string_view key, std::size_t values) {
    auto t = line_tokens();
    if (t.empty() || t[0] != key || t.size() != values + 1) {
      fail(fmt::format("expected '{}' and {} value(s)", key, values));
    }
    t.erase(t.begin());
    return t;
  }

  std::uint64_t integer(std::string_view token, std::string_view what) const {
    std::uint64_t value = 0;
    const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (token.empty() || ec != std::errc{} || ptr != token.data() + token.size())
      fail(fmt::format("{} '{}' is not a non-negative integer", what, token));
    return value;
  }

  double real(std::string_view token, std::string_view what) const {
    double value = 0.0;
    const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (token.empty() || ec != std::errc{} || ptr != token.data() + token.size() ||
        !std::isfinite(value))
      fail(fmt::format("{} '{}' is not a finite number", what, token));
    return value;
  }

  bool at_end() const { return pos_ >= text_.size(); }

  [[noreturn]] void fail(const std::string& why) const {
    throw Error(fmt::format("granule population state, line {}: {}", line_no_, why));
  }

private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::size_t line_no_ = 0;
};

} // namespace

GranulePopulation GranulePopulation::deserialize(std::string_view text) {
  PopulationReader in(text);
  const auto version = in.integer(in.keyed("granudrum-granule-population", 1)[0], "version");
  if (version != static_cast<std::uint64_t>(format_version)) {
    in.fail(fmt::format("unsupported version {} (this build reads version {})", version,
                        format_version));
  }
  const auto min_size = in.integer(in.keyed("min_granule_size", 1)[0], "min_granule_size");
  if (min_size < 2 || min_size > std::numeric_limits<std::uint32_t>::max())
    in.fail("min_granule_size is below 2 or out of range");
  GranulePopulation pop(static_cast<std::size_t>(min_size));
  pop.sample_count_ = in.integer(in.keyed("sample_count", 1)[0], "sample_count");
  pop.time_s_ = in.real(in.keyed("time_s", 1)[0], "time_s");
  pop.next_id_ = in.integer(in.keyed("next_id", 1)[0], "next_id");
  const auto count = in.integer(in.keyed("granules", 1)[0], "granules");
  std::vector<double> volumes;
  for (std::uint64_t k = 0; k < count; ++k) {
    const auto t = in.keyed("granule", 9);
    Granule g;
    g.id = in.integer(t[0], "granule id");
    const auto members = in.integer(t[1], "granule count");
    if (members < min_size || members > text.size())
      in.fail(fmt::format("granule {} has {} members, below min_granule_size or more than the "
                          "text holds",
                          g.id, members));
    g.count = static_cast<std::size_t>(members);
    g.volume_m3 = in.real(t[2], "volume");
    g.liquid_m3 = in.real(t[3], "liquid");
    g.centre_m = {in.real(t[4], "centre x"), in.real(t[5], "centre y"), in.real(t[6], "centre z")};
    g.radius_of_gyration_m = in.real(t[7], "radius of gyration");
    g.born_s = in.real(t[8], "born");
    if (g.id >= pop.next_id_)
      in.fail(fmt::format("granule id {} is not below next_id {}", g.id, pop.next_id_));
    if (!pop.granules_.empty() && g.id <= pop.granules_.back().id)
      in.fail(fmt::format("granule ids are not strictly increasing at {}", g.id));
    for (std::size_t m = 0; m < g.count; ++m) {
      auto mt = in.line_tokens();
      if (mt.size() != 2)
        in.fail("expected a member line '<particle id> <volume>'");
      const auto id = in.integer(mt[0], "member id");
      if (id >= invalid_particle_id)
        in.fail(fmt::format("member id {} is out of range", id));
      if (!g.members.empty() && id <= g.members.back())
        in.fail(fmt::format("member ids are not strictly increasing at {}", id));
      g.members.push_back(static_cast<ParticleId>(id));
      volumes.push_back(in.real(mt[1], "member volume"));
    }
    pop.granules_.push_back(std::move(g));
  }
  if (in.line_tokens() != std::vector<std::string_view>{"end"})
    in.fail("expected 'end'");
  if (!in.at_end())
    in.fail("unexpected text after 'end'");
  if (pop.sample_count_ == 0 && !pop.granules_.empty())
    in.fail("granules listed before any sample");

  // Volumes in the order of the granules' members, then into the id-sorted member index.
  std::vector<std::pair<ParticleId, double>> volume_of;
  std::size_t v = 0;
  for (const Granule& g : pop.granules_) {
    for (ParticleId id : g.members)
      volume_of.push_back({id, volumes[v++]});
  }
  std::sort(volume_of.begin(), volume_of.end());
  pop.index_members();
  for (std::size_t k = 0; k < pop.members_.size(); ++k) {
    if (k > 0 && pop.members_[k].id == pop.members_[k - 1].id)
      in.fail(fmt::format("particle {} is a member of two granules", pop.members_[k].id));
    pop.members_[k].volume_m3 = volume_of[k].second;
  }
  return pop;
}

} // namespace granudrum
