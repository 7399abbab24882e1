// ContactForces: the force evaluation of a step over the run's contact model (the pair and wall
// loops), the threads' rows, and the dissipative pairs it leaves for the sweep between the kicks.
#pragma once

#include "granudrum/contact/contact_model.hpp"
#include "granudrum/core/timer.hpp"
#include "granudrum/integrate/dissipative_pair_list.hpp"
#include "granudrum/integrate/dissipative_step.hpp"
#include "granudrum/liquid/liquid_bridges.hpp"
#include "granudrum/particles/particle_store.hpp"
#include "granudrum/sim/contact_lists.hpp"
#include "granudrum/walls/wall.hpp"

#include <algorithm>
#include <cstdint>
#include <span>
#include <vector>

namespace granudrum {

/// What one force evaluation reads and writes. Particles [0, owned) are owned, the rest ghosts
/// (copies of other MPI ranks' particles; none on one process).
struct ForceFrame {
  ParticleStore& particles;
  ContactLists& lists;
  const std::vector<Wall>& walls;
  PhaseTimers& timers;
  std::size_t owned;
  DissipationScheme scheme;
  Vec3 gravity; ///< m/s^2
  int threads;
};

/// The half-kick of one particle: v += f dt/2 / m, omega += tau dt/2 / I.
struct HalfKick {
  std::span<Vec3> velocity, angular_velocity;
  std::span<const Vec3> force, torque;
  std::span<const double> inv_mass, inv_inertia;
  explicit HalfKick(ParticleStore& p)
      : velocity(p.velocity()), angular_velocity(p.angular_velocity()), force(p.force()),
        torque(p.torque()), inv_mass(p.inv_mass()), inv_inertia(p.inv_inertia()) {}
  void operator()(std::size_t i, double half_dt) const {
    velocity[i] += force[i] * (half_dt * inv_mass[i]);
    angular_velocity[i] += torque[i] * (half_dt * inv_inertia[i]);
  }
};

/// The pair contact with the largest overlap of the last evaluation (overlap / smaller radius).
struct WorstOverlap {
  double ratio = 0.0;
  std::uint32_t i = 0, j = 0;
};

class ContactForces {
public:
  ContactForces(const ContactLaw& particle, const LiquidParameters& liquid, const ContactLaw& wall)
      : pair_model_(make_pair_model(particle, liquid)), wall_model_(make_wall_model(wall)) {}

  /// Contiguous owner rows with about the same work per thread (after a rebuild).
  void split_rows(const ContactLists& lists, std::size_t particle_count, int threads);
  /// The conservative forces at the current positions (spring_dt = dt in a step, 0 in a
  /// preparation: springs not advanced) and the dissipative pairs of the sweep. `liquid` is
  /// marked due when a bridge formed or broke, and redistributed here when due if
  /// `redistribute` (the ranks of a distributed run redistribute together, afterwards).
  void compute(const ForceFrame& frame, double spring_dt, LiquidBridges& liquid, bool redistribute);

  /// The second half-kick of the owned particles and the dissipative sweep (one process). With
  /// `substeps` > 1 (odd) the kick-damp-kick window is cut into that many windows with the
  /// forces frozen (SweepSubstep): a kick of h/2, then a substep's sweep and a kick of h each,
  /// the last kick taken back by half_dt - h/2 so that the next step's first half-kick completes
  /// the window; the velocities are left as without substeps, after a kick of half_dt in all.
  void kick_and_dissipate(ParticleStore& particles, double half_dt, double dt, int substeps = 1);
  /// The sweep with ghosts, in two calls with the ghosts' velocities refreshed between: the
  /// reverse half of the owned pairs, then the owned-ghost pairs (both passes, in id order) and
  /// the forward pass of the owned pairs.
  void dissipate_reverse_owned(ParticleStore& particles, double dt);
  void dissipate(ParticleStore& particles, double dt);

  /// Of the last evaluation: contacts counted on this rank (owner owned), bridges formed and
  /// ruptured, the worst overlap.
  std::size_t pair_contacts() const { return pair_contacts_; }
  std::size_t wall_contacts() const { return wall_contacts_; }
  std::uint64_t bridges_formed() const { return formed_; }
  std::uint64_t bridges_ruptured() const { return ruptured_; }
  WorstOverlap worst_overlap() const;
  /// Each particle's pairs in the sweep (Simulation::contact_counts).
  std::span<const std::uint32_t> contact_counts() const { return contact_count_; }
  /// The ghosts' counts from their owners (entries [owned, size) of `counts` are read).
  void set_ghost_contact_counts(std::size_t owned, std::span<const double> counts);

  /// The energy of the springs of the owned particles' contacts (J).
  double elastic_energy(const ParticleStore& particles, const ContactLists& lists,
                        const std::vector<Wall>& walls, std::size_t owned) const;

private:
  /// Per-thread share of the step: a contiguous range of owner rows (spatially sorted storage
  /// makes it a slab of the drum), its own force buffers and dissipative pairs.
  struct ThreadWork {
    std::size_t row_begin = 0, row_end = 0;
    /// Pair forces on particles outside this thread's rows (zero outside [ghost_lo, ghost_hi];
    /// the owning thread adds and clears them after the pair loop). Empty on one thread, whose
    /// rows are every particle.
    std::vector<Vec3> ghost_force, ghost_torque;
    std::size_t ghost_lo = 0, ghost_hi = 0; ///< touched entries of the ghost buffers, [lo, hi)
    DissipativePairList internal;       ///< pairs whose particles are all in this range (or a wall)
    DissipativePairList boundary;       ///< pairs reaching into another thread's range
    std::vector<DissipativePair> cross; ///< with ghosts: pairs of an owned particle and a ghost
    std::size_t contacts = 0, wall_contacts = 0;
    std::uint64_t formed = 0, ruptured = 0;
    WorstOverlap worst;
    bool liquid_dirty = false;
  };
  /// Where one thread's pair loop adds forces: its own rows straight into the force arrays,
  /// partners in other threads' rows into its ghost buffers (no atomics, no full-size reduction).
  struct ForceSink {
    Vec3* force;
    Vec3* torque;
    Vec3* ghost_force;
    Vec3* ghost_torque;
    std::size_t row_begin, row_end;
    std::size_t ghost_lo, ghost_hi;
    void add(std::size_t k, const Vec3& f) { add_to(force, ghost_force, k, f); }
    void add_torque(std::size_t k, const Vec3& t) { add_to(torque, ghost_torque, k, t); }
    void add_to(Vec3* own, Vec3* ghost, std::size_t k, const Vec3& value) {
      if (k >= row_begin && k < row_end) {
        own[k] += value;
        return;
      }
      ghost_lo = std::min(ghost_lo, k);
      ghost_hi = std::max(ghost_hi, k + 1);
      ghost[k] += value;
    }
  };
  /// The particle fields the loops read, and the evaluation's settings.
  struct Loop;

  void reset_work(std::size_t particle_count);
  /// One thread's share of compute(), inside its parallel region.
  void thread_forces(const ForceFrame& frame, double spring_dt, LiquidBridges& liquid,
                     bool redistribute, int tid);
  /// Adds the other threads' ghost contributions to the rows of thread `tid` and clears them.
  void gather_ghost_forces(const ForceFrame& frame, int tid);
  /// Thread 0, between the pair and the wall loops: counters, and the liquid when due.
  void finish_pairs(const ForceFrame& frame, LiquidBridges& liquid, bool redistribute);
  /// After the loops: counts, the cross pairs in id order, the explicit dashpots.
  void finish(const ForceFrame& frame);

  /// The one loop over particle pairs: geometry and accumulation; the physics is the model's.
  template <class Model>
  void pair_forces(const Loop& loop, const Model& model, ThreadWork& work, ForceSink& sink);
  /// A neighbour slot of row i as the pair loop found it (`d` = x_i - x_j, its squared norm).
  struct PairSlot {
    std::size_t i;
    std::uint32_t s;
    Vec3 d;
    double dist2;
    bool touching, wet_pair;
    std::uint64_t counted; ///< 1 where this rank counts the pair (owner particle owned)
  };
  /// One pair that touches or holds a bridge; returns whether it is a contact.
  template <class Model>
  bool pair_interaction(const Loop& loop, const Model& model, ThreadWork& work, ForceSink& sink,
                        const PairSlot& slot);
  /// The loop over particle-facet contacts, with the wall's contact model (no bridges).
  template <class Model>
  void wall_forces(const Loop& loop, const Model& model, ThreadWork& work);
  /// One touching facet contact's forces.
  template <class Model>
  void wall_contact(const Loop& loop, const Model& model, ThreadWork& work, std::size_t i,
                    std::uint32_t s);
  /// The closest point of each facet slot of row i; whether any touches.
  bool wall_points(const Loop& loop, std::size_t i, std::uint32_t begin, std::uint32_t end);
  /// A facet slot of row i that does not touch (or was dropped as a repeat).
  void wall_no_contact(const Loop& loop, ThreadWork& work, std::size_t i, std::uint32_t s);
  void push_dissipative(ThreadWork& work, const DissipativePair& p) const;
  /// A contact that opened inside the last step, for the sweep to give its exit velocity
  /// (`d` = x_i - x_j, `touch` = R_i + R_j).
  void push_separating(const Loop& loop, ThreadWork& work, std::size_t i, std::uint32_t j,
                       const Vec3& d, double touch, ContactState& h, ContactSweepState& sweep);
  void push_separating_wall(const Loop& loop, ThreadWork& work, std::size_t i, std::uint32_t slot);
  /// Counts each particle's contacts in the sweep (contact_count_), among which its load is
  /// shared (docs/models.md).
  void count_contacts(std::size_t particle_count);
  DissipativeState dissipative_state(ParticleStore& particles);

  PairContactModel pair_model_; ///< chosen once from the parameters (STYLE 4)
  WallContactModel wall_model_; ///< chosen once from the wall's law
  std::vector<ThreadWork> work_;
  std::vector<SurfacePoint> wall_points_;    ///< scratch: closest point of each wall slot this step
  std::vector<DissipativePair> cross_pairs_; ///< with ghosts: the cross pairs in id order
  std::vector<std::uint32_t> contact_count_; ///< sweep pairs of each particle (count_contacts)
  std::size_t owned_ = 0;                    ///< of the last evaluation
  std::size_t pair_contacts_ = 0, wall_contacts_ = 0;
  std::uint64_t formed_ = 0, ruptured_ = 0;
};

} // namespace granudrum
