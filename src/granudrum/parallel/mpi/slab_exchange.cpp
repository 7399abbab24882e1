// SlabExchange: neighbour messages with MPI_Sendrecv (counts, then payloads), collective
// agreement on failures, and the histogram balance reduced on rank 0 and broadcast.
#include "granudrum/parallel/mpi/slab_exchange.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/parallel/particle_pack.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <exception>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <limits>

namespace granudrum {

namespace {

constexpr int tag_count = 9101;
constexpr int tag_payload = 9102;

/// Every rank learns whether any rank failed; the failing rank rethrows its own exception, the
/// others throw an Error naming the first failing rank.
void agree(MPI_Comm comm, int rank, int size, const std::exception_ptr& local, const char* what) {
  int first_failed = local ? rank : size;
  MPI_Allreduce(MPI_IN_PLACE, &first_failed, 1, MPI_INT, MPI_MIN, comm);
  if (local)
    std::rethrow_exception(local);
  if (first_failed < size) {
    throw Error(fmt::format("{}: failed on rank {} (its own error says why)", what, first_failed));
  }
}

/// MPI counts are int: a message must stay below 2 GiB.
void check_message_size(const BinaryWriter& out) {
  if (out.bytes().size() > static_cast<std::size_t>(INT_MAX)) {
    throw Error(fmt::format("a message of {} bytes is beyond MPI's int counts: use more ranks",
                            out.bytes().size()));
  }
}

/// A byte count as MPI's int (the sender checked it with check_message_size).
int as_count(std::size_t n) {
  return static_cast<int>(n);
}

} // namespace

SlabExchange::SlabExchange(MPI_Comm comm) : comm_(comm) {
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &size_);
  below_ = rank_ > 0 ? rank_ - 1 : MPI_PROC_NULL;
  above_ = rank_ + 1 < size_ ? rank_ + 1 : MPI_PROC_NULL;
  counts_.assign(static_cast<std::size_t>(size_), 0);
  gathered_.assign(static_cast<std::size_t>(size_), 0);
}

void SlabExchange::check_ranks(const SlabDecomposition& slabs) const {
  // Every rank holds the same decomposition, so every rank throws here or none does.
  if (slabs.ranks() != size_) {
    throw Error(fmt::format("slab decomposition for {} ranks used on a communicator of {} ranks",
                            slabs.ranks(), size_));
  }
}

void SlabExchange::exchange(const BinaryWriter& to_below, const BinaryWriter& to_above) {
  std::uint64_t up = to_above.bytes().size(), down = to_below.bytes().size();
  std::uint64_t from_below = 0, from_above = 0; // a receive from MPI_PROC_NULL leaves them 0
  MPI_Sendrecv(&up, 1, MPI_UINT64_T, above_, tag_count, &from_below, 1, MPI_UINT64_T, below_,
               tag_count, comm_, MPI_STATUS_IGNORE);
  MPI_Sendrecv(&down, 1, MPI_UINT64_T, below_, tag_count, &from_above, 1, MPI_UINT64_T, above_,
               tag_count, comm_, MPI_STATUS_IGNORE);
  exchange_payloads(to_below, to_above, static_cast<std::size_t>(from_below),
                    static_cast<std::size_t>(from_above));
}

void SlabExchange::exchange_payloads(const BinaryWriter& to_below, const BinaryWriter& to_above,
                                     std::size_t from_below_bytes, std::size_t from_above_bytes) {
  recv_below_.resize(from_below_bytes);
  recv_above_.resize(from_above_bytes);
  MPI_Status status;
  int got = 0;
  MPI_Sendrecv(to_above.bytes().data(), as_count(to_above.bytes().size()), MPI_BYTE, above_,
               tag_payload, recv_below_.data(), as_count(recv_below_.size()), MPI_BYTE, below_,
               tag_payload, comm_, &status);
  MPI_Get_count(&status, MPI_BYTE, &got);
  recv_below_.resize(below_ == MPI_PROC_NULL ? 0 : static_cast<std::size_t>(got));
  MPI_Sendrecv(to_below.bytes().data(), as_count(to_below.bytes().size()), MPI_BYTE, below_,
               tag_payload, recv_above_.data(), as_count(recv_above_.size()), MPI_BYTE, above_,
               tag_payload, comm_, &status);
  MPI_Get_count(&status, MPI_BYTE, &got);
  recv_above_.resize(above_ == MPI_PROC_NULL ? 0 : static_cast<std::size_t>(got));
}

MigrationReport SlabExchange::migrate(LocalDomain& domain, const SlabDecomposition& slabs) {
  check_ranks(slabs);
  MigrationReport report;
  for (;;) {
    std::exception_ptr failure;
    try {
      report.sent += domain.pack_emigrants(slabs, rank_, send_below_, send_above_);
      check_message_size(send_below_);
      check_message_size(send_above_);
    } catch (...) {
      failure = std::current_exception();
    }
    agree(comm_, rank_, size_, failure, "migrate");
    exchange(send_below_, send_above_);
    try {
      report.received += domain.unpack_immigrants(recv_below_);
      report.received += domain.unpack_immigrants(recv_above_);
    } catch (...) {
      failure = std::current_exception();
    }
    agree(comm_, rank_, size_, failure, "migrate");
    ++report.passes;
    unsigned long long misplaced = domain.misplaced(slabs, rank_);
    MPI_Allreduce(MPI_IN_PLACE, &misplaced, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm_);
    if (misplaced == 0)
      break;
    if (report.passes >= size_) {
      // Each pass moves every misplaced particle one slab closer: ranks - 1 passes suffice.
      const ParticleStore& p = domain.particles();
      std::string first;
      for (std::size_t i = 0; i < domain.owned() && first.empty(); ++i) {
        if (slabs.owner(p.position()[i]) != rank_) {
          first = fmt::format("; here (rank {}) particle {} at ({}, {}, {}) belongs to rank {}",
                              rank_, p.id()[i], p.position()[i].x, p.position()[i].y,
                              p.position()[i].z, slabs.owner(p.position()[i]));
        }
      }
      throw Error(fmt::format("migrate: {} particles still misplaced after {} passes (cuts {}){}",
                              misplaced, report.passes, fmt::join(slabs.cuts(), ", "), first));
    }
  }
  return report;
}

void SlabExchange::exchange_ghosts(LocalDomain& domain, const SlabDecomposition& slabs) {
  check_ranks(slabs);
  std::exception_ptr failure;
  try {
    domain.pack_ghosts(slabs, rank_, send_below_, send_above_);
    check_message_size(send_below_);
    check_message_size(send_above_);
  } catch (...) {
    failure = std::current_exception();
  }
  agree(comm_, rank_, size_, failure, "exchange_ghosts");
  exchange(send_below_, send_above_);
  try {
    domain.unpack_ghosts(recv_below_, recv_above_);
  } catch (...) {
    failure = std::current_exception();
  }
  agree(comm_, rank_, size_, failure, "exchange_ghosts");
}

void SlabExchange::exchange_ghost_list(const LocalDomain& domain, std::size_t item_bytes) {
  const auto expected = [item_bytes](std::size_t ghosts) {
    return ghosts == 0 ? std::size_t{0} : pack_header_bytes + ghosts * item_bytes;
  };
  exchange_payloads(send_below_, send_above_, expected(domain.ghosts_from_below()),
                    expected(domain.ghosts_from_above()));
}

void SlabExchange::update_ghosts(LocalDomain& domain) {
  // Nothing here can fail on one rank only: the lists were made together by exchange_ghosts
  // and hold ids, which a reordering of the storage keeps valid.
  domain.pack_ghost_update(send_below_, send_above_);
  exchange_ghost_list(domain, packed_ghost_update_bytes);
  domain.unpack_ghost_update(recv_below_, recv_above_);
}

void SlabExchange::update_ghost_velocities(LocalDomain& domain) {
  domain.pack_ghost_velocities(send_below_, send_above_);
  exchange_ghost_list(domain, packed_ghost_velocity_bytes);
  domain.unpack_ghost_velocities(recv_below_, recv_above_);
}

void SlabExchange::update_ghost_values(LocalDomain& domain, std::span<double> values) {
  domain.pack_ghost_values(values, send_below_, send_above_);
  exchange_ghost_list(domain, packed_ghost_value_bytes);
  domain.unpack_ghost_values(recv_below_, recv_above_, values);
}

void SlabExchange::exchange_ghost_records(LocalDomain& domain) {
  std::exception_ptr failure;
  try {
    domain.pack_ghost_records(send_below_, send_above_);
    check_message_size(send_below_);
    check_message_size(send_above_);
  } catch (...) {
    failure = std::current_exception();
  }
  agree(comm_, rank_, size_, failure, "exchange_ghost_records");
  exchange(send_below_, send_above_);
  try {
    domain.unpack_ghost_records(recv_below_, recv_above_);
  } catch (...) {
    failure = std::current_exception();
  }
  agree(comm_, rank_, size_, failure, "exchange_ghost_records");
}

std::span<const std::size_t> SlabExchange::owned_counts(const LocalDomain& domain) {
  std::uint64_t mine = domain.owned();
  MPI_Allgather(&mine, 1, MPI_UINT64_T, gathered_.data(), 1, MPI_UINT64_T, comm_);
  std::copy(gathered_.begin(), gathered_.end(), counts_.begin());
  return counts_;
}

void SlabExchange::balance(SlabDecomposition& slabs, const LocalDomain& domain,
                           std::span<const double> weights, std::size_t bins_per_rank) {
  check_ranks(slabs);
  const auto owned = domain.particles().position().first(domain.owned());
  // {min, -max} of the coordinates in one reduction.
  double extent[2] = {std::numeric_limits<double>::infinity(),
                      std::numeric_limits<double>::infinity()};
  for (const Vec3& p : owned) {
    const double x = axis_coordinate(p, slabs.axis());
    extent[0] = std::min(extent[0], x);
    extent[1] = std::min(extent[1], -x);
  }
  MPI_Allreduce(MPI_IN_PLACE, extent, 2, MPI_DOUBLE, MPI_MIN, comm_);
  const double lo = extent[0], hi = -extent[1];
  if (!(lo <= hi) || !std::isfinite(lo) || !std::isfinite(hi))
    return; // no particles anywhere
  AxisHistogram histogram(
      lo, hi, std::max<std::size_t>(1, bins_per_rank) * static_cast<std::size_t>(size_));
  std::exception_ptr failure;
  try {
    histogram.add(owned, slabs.axis(), weights);
  } catch (...) {
    failure = std::current_exception();
  }
  agree(comm_, rank_, size_, failure, "balance");
  std::vector<double> total(rank_ == 0 ? histogram.weight.size() : 0);
  MPI_Reduce(histogram.weight.data(), total.data(), static_cast<int>(histogram.weight.size()),
             MPI_DOUBLE, MPI_SUM, 0, comm_);
  std::vector<double> cuts(slabs.cuts().begin(), slabs.cuts().end());
  if (rank_ == 0) {
    try {
      histogram.weight = std::move(total);
      slabs.balance(histogram);
      cuts.assign(slabs.cuts().begin(), slabs.cuts().end());
    } catch (...) {
      failure = std::current_exception();
    }
  }
  agree(comm_, rank_, size_, failure, "balance");
  MPI_Bcast(cuts.data(), static_cast<int>(cuts.size()), MPI_DOUBLE, 0, comm_);
  if (rank_ != 0)
    slabs.set_cuts(std::move(cuts)); // rank 0's cuts, already checked there
}

RebalanceReport SlabExchange::rebalance_if_needed(SlabDecomposition& slabs, LocalDomain& domain) {
  RebalanceReport report;
  report.imbalance_before = imbalance(domain);
  report.imbalance_after = report.imbalance_before;
  if (!slabs.needs_rebalance(counts_))
    return report;
  balance(slabs, domain);
  migrate(domain, slabs);
  report.imbalance_after = imbalance(domain);
  report.rebalanced = true;
  return report;
}

} // namespace granudrum
