// Simulation: owns all state of a DEM run (particles, walls, neighbour lists, pair history)
// and advances it by velocity-Verlet with the stable dissipative step (docs/study.md §1, 2, 4).
#pragma once

#include "granudrum/contact/contact_model.hpp"
#include "granudrum/contact/contact_state.hpp"
#include "granudrum/contact/contact_table.hpp"
#include "granudrum/contact/history_record.hpp"
#include "granudrum/core/timer.hpp"
#include "granudrum/integrate/dissipative_step.hpp"
#include "granudrum/integrate/stability.hpp"
#include "granudrum/io/portable_state.hpp"
#include "granudrum/liquid/bridge_liquid.hpp"
#include "granudrum/liquid/liquid_bridges.hpp"
#include "granudrum/liquid/liquid_model.hpp"
#include "granudrum/particles/particle_store.hpp"
#include "granudrum/sim/contact_forces.hpp"
#include "granudrum/sim/contact_lists.hpp"
#include "granudrum/sim/halo.hpp"
#include "granudrum/walls/wall.hpp"

#include <algorithm>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace granudrum {

struct SimulationParameters {
  double dt = 1e-7;              ///< s
  Vec3 gravity{0.0, -9.81, 0.0}; ///< m/s^2
  ContactLaw particle{};         ///< particle-particle
  ContactLaw wall{};             ///< particle-wall
  double skin = 1e-6;            ///< m, neighbour-list skin
  DissipationScheme scheme = DissipationScheme::Implicit;
  /// Substeps of the implicit sweep's kick-damp-kick window (odd; 1 = none): the over-damped
  /// creep of contact networks converges with them (SweepSubstep, docs/models.md).
  int sweep_substeps = 1;
  LiquidParameters liquid{}; ///< liquid bridges between wet particles (docs/study.md §3)
  /// Re-sort the particle storage spatially every this many neighbour rebuilds (0 = never).
  /// Ids are stable, so only storage indices change (ParticleStore::index_of).
  unsigned sort_every_rebuilds = 20;
  /// OpenMP threads for the step (0 = the OpenMP default). Results are deterministic for a given
  /// thread count; different counts sum forces in a different order (docs/ARCHITECTURE.md).
  int threads = 1;
  /// Blow-up guard: the run stops when an overlap exceeds this fraction of the smaller radius.
  double max_overlap_fraction = 0.25; // far beyond any stable linear-spring contact
  /// When set, a particle whose centre leaves the cylinder about the z axis of this radius and
  /// z range (plus its own radius) stops the run at once (a lost particle).
  struct Container {
    double radius = 0.0, z_min = 0.0, z_max = 0.0;
  };
  std::optional<Container> container;
};

/// What the step found when it stopped a run that left its valid state.
struct Diagnostic {
  struct Particle {
    ParticleId id = 0;
    Vec3 position{}, velocity{}, angular_velocity{}, force{};
    double radius = 0.0;
  };
  std::string kind; ///< "non-finite", "overlap", "lost particle"
  std::uint64_t step = 0;
  double time_s = 0.0;
  std::string detail; ///< the offending values and what to change
  std::vector<Particle> particles;
  std::string to_json_text() const;
};

struct Energies {
  double translational = 0.0; ///< J
  double rotational = 0.0;    ///< J
  double gravitational = 0.0; ///< J, -sum m g.x
  double elastic = 0.0;       ///< J, springs of the active contacts
  double total() const { return translational + rotational + gravitational + elastic; }
};

class Simulation {
public:
  /// allow_empty: particles will be added later (filling); otherwise an empty store is an error.
  Simulation(ParticleStore particles, SimulationParameters params, bool allow_empty = false);

  /// Adds a rigid wall; returns its index.
  std::size_t add_wall(Wall wall);

  void step();
  void run(std::uint64_t steps);

  ParticleStore& particles() { return particles_; }
  const ParticleStore& particles() const { return particles_; }
  std::vector<Wall>& walls() { return walls_; }
  const std::vector<Wall>& walls() const { return walls_; }
  const SimulationParameters& parameters() const { return params_; }
  /// Changes the time step (e.g. a coarser dt after filling); checked against the Verlet limit.
  void set_dt(double dt);

  double time() const { return time_; }
  std::uint64_t step_count() const { return step_; }
  Energies energies() const;
  /// Particle-particle contacts (overlapping pairs) at the last force evaluation.
  std::size_t pair_contacts() const { return pair_contacts_; }
  std::size_t wall_contacts() const { return wall_contacts_; }

  StabilityInputs stability_inputs() const;
  StabilityReport stability() const { return stability_report(stability_inputs()); }

  const VerletList& neighbor_list() const { return lists_.neighbor_list(); }
  /// The history of each neighbour slot: what the force loop reads (pair_history) and the rest
  /// (pair_sweep: the exact step's offsets, the rolling torque, the recorded contact force).
  std::span<const ContactState> pair_history() const { return lists_.pair_history().states(); }
  const ContactSweepState& pair_sweep(std::size_t slot) const {
    return lists_.pair_history().sweep(slot);
  }
  std::span<const WallSlot> wall_slots() const { return lists_.wall_slots(); }
  std::span<const ContactState> wall_history() const { return lists_.wall_history().states(); }
  const ContactSweepState& wall_sweep(std::size_t slot) const {
    return lists_.wall_history().sweep(slot);
  }
  std::span<const std::uint32_t> wall_offsets() const { return lists_.wall_offsets(); }
  const ContactLists& contact_lists() const { return lists_; }
  const PhaseTimers& timers() const { return timers_; }
  /// Forces a neighbour rebuild before the next force evaluation (particles added, wetted, moved).
  void invalidate_lists() { lists_.invalidate(); }
  /// Computes the forces at the current positions without stepping (done before the first step):
  /// the halo spreads the particles, the run's stability is checked, the lists are built.
  void prepare();

  /// The diagnostic of the last SimulationError thrown by step(), if any.
  const std::optional<Diagnostic>& diagnostic() const { return diagnostic_; }

  /// The step's counters that an exact checkpoint keeps (io/simulation_state).
  struct Counters {
    double time_s = 0.0;
    std::uint64_t step = 0;
    std::uint64_t bridges_formed = 0, bridges_ruptured = 0;
    std::size_t pair_contacts = 0, wall_contacts = 0;
  };
  Counters counters() const;
  /// Whether the lists and forces are ready for the next step.
  bool ready() const { return prepared_ && lists_.valid(); }
  /// Continues from the parts of an exact checkpoint, which io/simulation_state reads and checks
  /// (the particles and the wall angles it puts in place itself): prepared when the lists are
  /// valid, the bridge volumes as saved.
  void adopt_exact_state(ContactLists lists, const Counters& counters);

  /// The state independent of the storage order and of how the run is split (particles, active
  /// history keyed by ids, clock; in canonical order): a checkpoint another number of ranks can
  /// continue. One process only (DistributedSimulation gathers its ranks' states).
  PortableState export_state() const;
  /// Continues from a portable state (a simulation built with the same parameters and walls):
  /// the particles as saved, forces and torques included, the lists rebuilt and the history put
  /// back into their slots, the clock and wall angles restored. The next step is the saved run's
  /// next step up to the order of the sums (the storage order and lists are rebuilt).
  void restore(PortableState state);
  /// Time, step, wall angles and bridge counters.
  RunClock clock() const;
  /// Sets them (the wall count must match); the particles are not touched.
  void set_clock(const RunClock& clock);

  /// Liquid held in bridges and on unbridged wet particles (docs/study.md §3 conservation).
  LiquidBalance liquid_balance() const;
  std::span<const WetSlot> wet_slots() const { return liquid_.slots(); }
  std::uint64_t bridges_formed() const { return bridges_formed_; }
  std::uint64_t bridges_ruptured() const { return bridges_ruptured_; }
  /// Largest gap at which the neighbour list keeps a wet-wet pair beyond contact (m).
  double wet_range() const;

  // ---- The halo: the other processes of the run (sim/halo.hpp, docs/ARCHITECTURE.md) -----------
  // The step and prepare call the halo at their exchange points. The default LocalHalo is one
  // process; a SlabHalo (parallel/mpi/, set by DistributedSimulation) makes this simulation one
  // MPI rank's part: particles [0, owned_count()) owned here, the rest ghosts (copies of other
  // ranks' particles, refreshed by the halo). Then the integration, the state checks, the wall
  // list and the counters see the owned particles only; the neighbour list leaves out pairs of
  // two ghosts; a pair of an owned particle and a ghost is computed on both ranks, each keeping
  // the force on its own particle; the liquid is redistributed by the halo.
  // The public calls below are what a halo needs of the simulation between its messages.

  /// Puts a halo of type H in place (before the first step); returns it. Invalidates the lists.
  template <class H, class... Args>
  H& emplace_halo(Args&&... args) {
    auto halo = std::make_unique<H>(std::forward<Args>(args)...);
    H& h = *halo;
    halo_ = std::move(halo);
    lists_.invalidate();
    prepared_ = false;
    return h;
  }
  std::size_t owned_count() const { return halo_->owned_count(particles_.size()); }
  /// Whether the halo exchanges with other processes (MPI ranks).
  bool distributed() const { return halo_->exchanges(); }
  /// Fixes the wet range of the neighbour list (m) instead of deriving it from the particles
  /// here: every rank must use the same one.
  void set_wet_range(double wet_range_m) { liquid_.fix_wet_range(wet_range_m); }

  /// Rebuilds the lists of the current particles, the history carried over from the old lists
  /// by particle ids (one process).
  void rebuild_lists();
  /// The active history of the pairs owned here (owner particle owned) and of the owned
  /// particles' facet contacts, keyed by particle ids; `pairs` and `walls` are replaced.
  void collect_history(std::vector<PairHistoryRecord>& pairs,
                       std::vector<WallHistoryRecord>& walls) const;
  /// Rebuilds the lists of the current particles (ghosts included) and puts the history back
  /// from records: those of the pairs owned here, those of the pairs the ghosts own and the
  /// facet contacts of the owned particles. Records of pairs not in the new list are dropped.
  void rebuild_lists_from(std::span<const PairHistoryRecord> pairs,
                          std::span<const PairHistoryRecord> ghost_pairs,
                          std::span<const WallHistoryRecord> walls);
  /// Stops the run (SimulationError, with a diagnostic) when the state is invalid.
  void check_state();

  /// A bridge formed or broke (or the lists were rebuilt) since the last redistribution.
  bool liquid_pending() const { return liquid_.pending(); }
  /// This rank's share of the global distribution; also counts each particle's bridges here.
  LiquidShare liquid_share();
  /// Global mode: every bridge here gets V_b (m^3), the global pool / the global bridge count.
  void set_bridge_volume(double v_b_m3);
  /// Local mode: V_b = V_li/n_i + V_lj/n_j with each particle's bridge count (`counts`, by
  /// storage index: bridge_counts() after liquid_share(), the ghosts' entries from their owners).
  void set_local_bridge_volumes(std::span<const double> counts);
  /// Each particle's pairs in the sweep at the last force evaluation (contacts touching or
  /// separating, lubricated bridges beyond contact; ghosts' entries as counted here until
  /// set_ghost_contact_counts).
  std::span<const std::uint32_t> contact_counts() const { return forces_.contact_counts(); }
  /// The ghosts' contact counts from their owners (`counts` by storage index; only the ghost
  /// entries are read).
  void set_ghost_contact_counts(std::span<const double> counts);
  /// Each particle's bridges in this rank's list (of the last liquid_share()).
  std::span<const std::uint32_t> bridge_counts() const { return liquid_.bridge_counts(); }

private:
  /// The step's phases (step() calls the halo between them).
  /// First half-kick and drift of the owned particles, wall motion, time. Returns the largest
  /// displacement of an owned particle since the last build (m; infinite when the list does
  /// not match the particles).
  double kick_and_drift();
  /// Whether the lists must be rebuilt before the forces, given the largest displacement of
  /// any particle here since the last build (m).
  bool needs_rebuild(double max_displacement_m) const;
  /// The second half-kick and the dissipative sweep: one pass on one process; with ghosts the
  /// kick, the halo's ghost velocities, then the sweep (owned-ghost pairs first, in id order).
  void second_kick_and_sweep();
  /// What a rebuild of the lists needs of the run now.
  ListSettings list_settings() const;
  /// After the lists changed: the wet slots, the wall scratch and the threads' rows follow.
  void lists_rebuilt();
  void compute_forces(double spring_dt);
  int thread_count() const;
  [[noreturn]] void fail(std::string kind, std::string detail, std::vector<std::size_t> indices);
  void kick(double half_dt);

  ParticleStore particles_;
  SimulationParameters params_;
  std::vector<Wall> walls_;
  ContactLists lists_;
  ContactForces forces_;
  std::size_t pair_contacts_ = 0, wall_contacts_ = 0;
  LiquidBridges liquid_;
  std::uint64_t bridges_formed_ = 0, bridges_ruptured_ = 0;
  std::optional<Diagnostic> diagnostic_;
  double time_ = 0.0;
  std::uint64_t step_ = 0;
  bool prepared_ = false;
  PhaseTimers timers_;
  std::unique_ptr<Halo> halo_ = std::make_unique<LocalHalo>();
};

} // namespace granudrum
