// Memory budget, thread clamp and grid checks (see resources.h).
#include "lucent/resources.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <thread>

#include "lucent/errors.h"

namespace lucent {

namespace {
constexpr std::size_t kUnknown = std::numeric_limits<std::size_t>::max();

// One "key: N kB" line of /proc/meminfo, in bytes; kUnknown if absent.
std::size_t meminfo_bytes(const char* key) {
  std::FILE* f = std::fopen("/proc/meminfo", "r");
  if (!f) return kUnknown;
  char line[256];
  std::size_t out = kUnknown;
  const std::size_t n = std::strlen(key);
  while (std::fgets(line, sizeof line, f)) {
    if (std::strncmp(line, key, n) == 0 && line[n] == ':') {
      unsigned long long kb = 0;
      if (std::sscanf(line + n + 1, "%llu", &kb) == 1) out = static_cast<std::size_t>(kb) * 1024;
      break;
    }
  }
  std::fclose(f);
  return out;
}

// A single number in a cgroup file ("max" or absent: kUnknown).
std::size_t cgroup_value(const char* path) {
  std::FILE* f = std::fopen(path, "r");
  if (!f) return kUnknown;
  unsigned long long v = 0;
  bool ok = std::fscanf(f, "%llu", &v) == 1;
  std::fclose(f);
  return ok ? static_cast<std::size_t>(v) : kUnknown;
}
}  // namespace

std::size_t available_memory() {
  std::size_t avail = meminfo_bytes("MemAvailable");
  // cgroup v2 at the root of this process's namespace (containers, systemd scopes).
  std::size_t limit = cgroup_value("/sys/fs/cgroup/memory.max");
  std::size_t used = cgroup_value("/sys/fs/cgroup/memory.current");
  if (limit != kUnknown && used != kUnknown) avail = std::min(avail, limit > used ? limit - used : std::size_t(0));
  return avail;
}

std::size_t effective_budget(std::size_t requested) {
  std::size_t machine = available_memory();
  return requested == 0 ? machine : std::min(requested, machine);
}

void check_budget(double bytes, std::size_t budget, const std::string& what) {
  const std::size_t limit = effective_budget(budget);
  if (std::isfinite(bytes) && bytes >= 0 && bytes <= static_cast<double>(limit)) return;
  char msg[512];
  const bool machine = budget == 0 || limit < budget;
  std::snprintf(msg, sizeof msg, "%s needs %.3g bytes, over %s of %.3g bytes; nothing was allocated", what.c_str(),
                bytes, machine ? "this machine's available memory" : "the memory budget", double(limit));
  throw BudgetExceeded(msg);
}

std::size_t bytes_from_double(double bytes, const char* name) {
  if (!std::isfinite(bytes) || !(bytes > 0))
    throw InvalidArgument(std::string(name) + " must be a finite number of bytes > 0, got " + std::to_string(bytes));
  if (bytes >= 9.2e18) return kUnknown;  // 2^63 and up: more than any machine, not a wrapped value
  return std::max<std::size_t>(1, static_cast<std::size_t>(bytes));
}

int hardware_threads() { return std::max(1, static_cast<int>(std::thread::hardware_concurrency())); }

int clamp_threads(int requested) {
  if (requested < 0)
    throw InvalidArgument("threads must be >= 0 (0: OpenMP default), got " + std::to_string(requested));
  return std::min(requested, hardware_threads());
}

void validate_grid_spec(const GridSpec& spec, const char* who) {
  if (!(spec.voxel_size > 0) || !std::isfinite(spec.voxel_size))
    throw InvalidArgument(std::string(who) + ": voxel_size must be finite and > 0");
  if (spec.dims.x < 1 || spec.dims.y < 1 || spec.dims.z < 1)
    throw InvalidArgument(std::string(who) + ": grid dimensions must be >= 1");
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(spec.origin[a]))
      throw InvalidArgument(std::string(who) + ": the grid origin must be finite, got " +
                            std::to_string(spec.origin[a]) + " on axis " + std::to_string(a));
    // The far corner must be finite too, or voxel centres become inf and index maths NaN.
    if (!(std::fabs(spec.origin[a]) + double(spec.dims[a]) * spec.voxel_size < 1e300))
      throw InvalidArgument(std::string(who) + ": the grid's extent is not representable");
  }
}

}  // namespace lucent
