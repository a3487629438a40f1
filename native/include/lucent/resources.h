// Limits that turn resource accidents into typed errors: the one memory budget every allocating
// function checks before it allocates, the thread count clamped to the hardware, and the checks of
// a grid's placement and of float -> size conversions (issue 17).
#pragma once

#include <cstddef>
#include <string>

#include "lucent/grid.h"

namespace lucent {

// Bytes this process may still allocate: MemAvailable of /proc/meminfo, lowered to the room left
// under a cgroup v2 memory.max when one is set. Read afresh on every call (a few microseconds).
// Returns SIZE_MAX where neither can be read.
std::size_t available_memory();

// The budget a request is checked against: min(requested, available_memory()). requested 0 means
// "the machine's" (no lower limit of the caller's own).
std::size_t effective_budget(std::size_t requested = 0);

// Throws BudgetExceeded naming `what` when bytes (an estimate in double, so that a product of
// dimensions cannot wrap) is over effective_budget(budget), or is not finite. Nothing is allocated.
void check_budget(double bytes, std::size_t budget, const std::string& what);

// A byte count given as a double (a Python float such as 1e30): finite and > 0 required; values at or
// above 2^63 saturate to SIZE_MAX instead of wrapping. Throws InvalidArgument naming `name`.
std::size_t bytes_from_double(double bytes, const char* name);

// Threads to use for a request of `requested` (0: the OpenMP default). More than the hardware's
// threads are clamped to it (oversubscribing never helps, and libgomp aborts the process when thread
// creation fails). Negative: InvalidArgument. hardware_threads() is std::thread's, at least 1.
int hardware_threads();
int clamp_threads(int requested);

// A grid's placement as every function taking one needs it: finite origin, finite voxel_size > 0,
// dims >= 1, and every voxel centre representable (|origin| + dims * voxel_size < 1e300).
// Throws InvalidArgument naming `who`.
void validate_grid_spec(const GridSpec& spec, const char* who);

}  // namespace lucent
