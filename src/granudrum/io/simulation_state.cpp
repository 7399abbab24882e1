// The byte layout of the exact simulation state (little-endian, core/binary_io) and its checked
// reading.
#include "granudrum/io/simulation_state.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/sim/simulation.hpp"

#include <fmt/format.h>

namespace granudrum {

namespace {
constexpr std::uint32_t state_magic = 0x53444e47; // "GNDS"
// 2: ContactState without cached dashpot factors; 3: with the exact normal step's drift offset
// and the rolling torque; 4: with the exact tangential step's offset (each slot's ContactState
// and ContactSweepState one after the other, 152 bytes)
constexpr std::uint32_t state_version = 4;

// A history table as the count and then each slot's two parts, the layout of the single record
// that version 4 was written with.
void put_contact_table(BinaryWriter& out, const ContactTable& table) {
  out.put<std::uint64_t>(table.size());
  for (std::size_t s = 0; s < table.size(); ++s) {
    out.put(table.state(s));
    out.put(table.sweep(s));
  }
}

ContactTable get_contact_table(BinaryReader& in) {
  const auto n = in.get<std::uint64_t>();
  if (n > in.remaining() / (sizeof(ContactState) + sizeof(ContactSweepState)))
    in.fail("a length runs past the end of the data");
  ContactTable table;
  table.assign(static_cast<std::size_t>(n));
  for (std::size_t s = 0; s < table.size(); ++s) {
    const auto state = in.get<ContactState>(); // in this order (arguments have none)
    const auto sweep = in.get<ContactSweepState>();
    // A flag this version does not know would be read as some other state of the contact.
    if ((state.flags & ~ContactState::known_flags) != 0) {
      in.fail(
          fmt::format("contact history slot {} has flags {:#x} with unknown bits", s, state.flags));
    }
    table.set(s, state, sweep);
  }
  return table;
}

// The header: version, dt, clock and the wall angles (which it sets).
Simulation::Counters load_header(BinaryReader& in, Simulation& sim) {
  if (in.get<std::uint32_t>() != state_magic)
    in.fail("not a granudrum simulation state");
  const auto version = in.get<std::uint32_t>();
  if (version != state_version) {
    in.fail(fmt::format("simulation state version {} is not supported (this granudrum reads {})",
                        version, state_version));
  }
  const double run_dt = sim.parameters().dt;
  const auto dt = in.get<double>();
  if (dt != run_dt)
    in.fail(fmt::format("the state was saved with dt = {} s, the run uses {} s", dt, run_dt));
  Simulation::Counters c;
  c.time_s = in.get<double>();
  c.step = in.get<std::uint64_t>();
  std::vector<Wall>& walls = sim.walls();
  const auto n_walls = in.get<std::uint64_t>();
  if (n_walls != walls.size())
    in.fail(fmt::format("the state has {} walls, the run {}", n_walls, walls.size()));
  for (Wall& w : walls) {
    if (in.get<std::uint64_t>() != w.mesh.size())
      in.fail(fmt::format("wall '{}' has a different number of facets", w.name));
    w.motion.set_angle(in.get<double>());
  }
  return c;
}

// The two lists with their histories, checked against the particles and walls of the run.
ContactLists load_lists(BinaryReader& in, const ParticleStore& particles,
                        const std::vector<Wall>& walls, bool& ready, Simulation::Counters& c) {
  VerletList list;
  list.load(in, particles.size());
  ContactTable pair_history = get_contact_table(in);
  auto wall_offsets = in.get_vector<std::uint32_t>();
  auto wall_slots = in.get_vector<WallSlot>();
  ContactTable wall_history = get_contact_table(in);
  if (pair_history.size() != list.size())
    in.fail("pair history does not match the neighbour list");
  if (wall_offsets.size() != particles.size() + 1 || wall_history.size() != wall_slots.size() ||
      wall_offsets.back() != wall_slots.size()) {
    in.fail("wall list does not match the particles");
  }
  for (std::size_t i = 0; i < particles.size(); ++i) {
    if (wall_offsets[i] > wall_offsets[i + 1])
      in.fail("wall list offsets decrease");
  }
  for (const WallSlot& ws : wall_slots) {
    if (ws.wall >= walls.size() || ws.facet >= walls[ws.wall].mesh.size())
      in.fail("a wall slot is out of range");
  }
  const auto wall_build_time = in.get<double>();
  c.bridges_formed = in.get<std::uint64_t>();
  c.bridges_ruptured = in.get<std::uint64_t>();
  const auto sorts = in.get<std::uint64_t>();
  c.pair_contacts = static_cast<std::size_t>(in.get<std::uint64_t>());
  c.wall_contacts = static_cast<std::size_t>(in.get<std::uint64_t>());
  ready = in.get<std::uint8_t>() != 0;
  ContactLists lists;
  lists.adopt(std::move(list), std::move(pair_history), std::move(wall_offsets),
              std::move(wall_slots), std::move(wall_history), wall_build_time, sorts, ready);
  return lists;
}
} // namespace

void save_simulation_state(BinaryWriter& out, const Simulation& sim) {
  if (sim.distributed())
    throw Error("the state of one rank of a distributed run cannot be saved (not supported yet)");
  const Simulation::Counters c = sim.counters();
  const ContactLists& lists = sim.contact_lists();
  out.put(state_magic);
  out.put(state_version);
  out.put(sim.parameters().dt);
  out.put(c.time_s);
  out.put(c.step);
  out.put<std::uint64_t>(sim.walls().size());
  for (const Wall& w : sim.walls()) {
    out.put<std::uint64_t>(w.mesh.size());
    out.put(w.motion.angle());
  }
  sim.particles().save(out);
  lists.neighbor_list().save(out);
  put_contact_table(out, lists.pair_history());
  out.put_span(lists.wall_offsets());
  out.put_span(lists.wall_slots());
  put_contact_table(out, lists.wall_history());
  out.put(lists.wall_build_time());
  out.put(c.bridges_formed);
  out.put(c.bridges_ruptured);
  out.put(lists.sorts());
  out.put<std::uint64_t>(c.pair_contacts);
  out.put<std::uint64_t>(c.wall_contacts);
  out.put<std::uint8_t>(sim.ready() ? 1 : 0);
}

void load_simulation_state(BinaryReader& in, Simulation& sim) {
  Simulation::Counters c = load_header(in, sim);
  sim.particles().load(in);
  bool ready = false;
  ContactLists lists = load_lists(in, sim.particles(), sim.walls(), ready, c);
  sim.adopt_exact_state(std::move(lists), c);
}

} // namespace granudrum
