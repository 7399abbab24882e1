// Error types: every failure a user can cause is reported as granudrum::Error with a message
// that names what is wrong and how to fix it.
#pragma once

#include <stdexcept>
#include <string>

namespace granudrum {

/// A user-facing error: bad input, an impossible parameter, an unstable set-up.
class Error : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// The simulation left its valid state (non-finite values, runaway overlaps, lost particles).
class SimulationError : public Error {
public:
  using Error::Error;
};

/// Another process of a distributed run stopped (that process reports why): this one stops too,
/// without a message of its own.
class PeerStopped : public Error {
public:
  using Error::Error;
};

} // namespace granudrum
