// Typed errors of the Lucent core. The bindings map each one to a Python exception one to one:
//   InvalidArgument -> ValueError, BudgetExceeded -> MemoryError, IoError -> OSError,
//   Cancelled -> lucent_native.Cancelled, BackendUnavailable -> RuntimeError.
// The core never aborts: every failure is one of these (or std::bad_alloc) thrown on the calling thread.
#pragma once

#include <stdexcept>
#include <string>

namespace lucent {

struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Bad input: shapes, NaN/Inf, out-of-range indices or settings.
struct InvalidArgument : Error {
  using Error::Error;
};

// A request whose memory estimate is over the budget; nothing was allocated.
struct BudgetExceeded : Error {
  using Error::Error;
};

// A file could not be read or written.
struct IoError : Error {
  using Error::Error;
};

// The caller's Interrupter asked to stop; partial results were discarded.
struct Cancelled : Error {
  Cancelled() : Error("cancelled") {}
};

// The requested compute backend (GPU context, GL 4.3 compute) is not available here.
struct BackendUnavailable : Error {
  using Error::Error;
};

}  // namespace lucent
