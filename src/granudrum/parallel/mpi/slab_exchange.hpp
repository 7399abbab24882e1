// SlabExchange: the messages between neighbour ranks of a SlabDecomposition (migration, ghost
// exchange and the per-step ghost update) and the distributed balance; part of granudrum_mpi.
#pragma once

#include "granudrum/core/binary_io.hpp"
#include "granudrum/parallel/local_domain.hpp"
#include "granudrum/parallel/slab_decomposition.hpp"

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <mpi.h>

namespace granudrum {

struct MigrationReport {
  std::size_t sent = 0;     ///< particles this rank sent (a particle passed on counts again)
  std::size_t received = 0; ///< particles this rank received
  int passes = 0;           ///< neighbour exchanges needed (more than one after a large rebalance)
};

struct RebalanceReport {
  double imbalance_before = 1.0; ///< max owned count / mean owned count
  double imbalance_after = 1.0;
  bool rebalanced = false;
};

/// Rank r talks to r - 1 and r + 1 only, with MPI_Sendrecv: the byte counts first, then the
/// payloads. Every call is collective over the communicator and every rank passes the same
/// decomposition. A failure on one rank (a malformed buffer, a particle with no owner) becomes
/// an Error on every rank (the failing rank's own message there, "failed on rank k" elsewhere),
/// so that no rank is left waiting; the distributed state is then incomplete and the run must
/// stop. Buffers are kept between calls: no allocation per step beyond their growth.
class SlabExchange {
public:
  /// Works on `comm` (not owned; it must outlive this object).
  explicit SlabExchange(MPI_Comm comm);

  int rank() const { return rank_; }
  int size() const { return size_; }

  /// Sends every owned particle, with its history records, to the rank that owns its position;
  /// ghosts are dropped. Passes through the ranks between when a particle moved more than one
  /// slab (after a rebalance), until no rank holds a misplaced particle.
  MigrationReport migrate(LocalDomain& domain, const SlabDecomposition& slabs);
  /// Replaces the ghosts with copies of the neighbours' particles inside this rank's halo
  /// (after migrate, at each neighbour-list rebuild).
  void exchange_ghosts(LocalDomain& domain, const SlabDecomposition& slabs);
  /// Refreshes position, velocity and angular velocity of the same ghosts (every step); one
  /// message each way, no counts (both sides know the lists).
  void update_ghosts(LocalDomain& domain);
  /// Refreshes velocity and angular velocity of the same ghosts (after the second half-kick).
  void update_ghost_velocities(LocalDomain& domain);
  /// Sends one value per owned particle sent as a ghost (`values` by storage index) and writes
  /// the neighbours' values into `values` at the ghosts' indices.
  void update_ghost_values(LocalDomain& domain, std::span<double> values);
  /// Sends the pair records owned by the ghosts of the last exchange_ghosts to the ranks that
  /// hold them (LocalDomain::ghost_pair_history), after exchange_ghosts.
  void exchange_ghost_records(LocalDomain& domain);

  /// Owned particle count of every rank, in rank order.
  std::span<const std::size_t> owned_counts(const LocalDomain& domain);
  double imbalance(const LocalDomain& domain) {
    return SlabDecomposition::imbalance(owned_counts(domain));
  }
  /// New cuts balancing the owned particles (or their weights) of all ranks: a histogram of
  /// `bins_per_rank` x ranks bins over the global extent, summed on rank 0, whose cuts are
  /// broadcast, so every rank gets the same bits. Does not move particles (migrate does).
  void balance(SlabDecomposition& slabs, const LocalDomain& domain,
               std::span<const double> weights = {}, std::size_t bins_per_rank = 256);
  /// balance + migrate when the imbalance passes the decomposition's threshold.
  RebalanceReport rebalance_if_needed(SlabDecomposition& slabs, LocalDomain& domain);

private:
  /// Moves to_below / to_above (as filled) into recv_below_ / recv_above_; counts first.
  void exchange(const BinaryWriter& to_below, const BinaryWriter& to_above);
  /// The two payloads only, each receive of at most the given bytes (both sides know them).
  void exchange_payloads(const BinaryWriter& to_below, const BinaryWriter& to_above,
                         std::size_t from_below_bytes, std::size_t from_above_bytes);
  void check_ranks(const SlabDecomposition& slabs) const;
  /// The payload exchange of a per-ghost buffer of `item_bytes` per ghost (both sides know
  /// the sizes).
  void exchange_ghost_list(const LocalDomain& domain, std::size_t item_bytes);

  MPI_Comm comm_;
  int rank_ = 0;
  int size_ = 1;
  int below_ = MPI_PROC_NULL;
  int above_ = MPI_PROC_NULL;
  BinaryWriter send_below_, send_above_;
  std::string recv_below_, recv_above_;
  std::vector<std::size_t> counts_;
  std::vector<std::uint64_t> gathered_;
};

} // namespace granudrum
