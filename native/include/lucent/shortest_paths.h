// Multi-source shortest optical paths on the implicit voxel graph (step 3 of Ozawa et al. 2016).
//
// n(v) = min over sources s of seeds(s) + (optical length of the cheapest path s -> v), where a step
// between neighbours a and b costs |offset| * voxel_size * (sigma_a + sigma_b) / 2 with
// |offset| in {1, sqrt2, sqrt3}. Solved exactly per channel, with no explicit graph.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "lucent/grid.h"
#include "lucent/interrupt.h"

namespace lucent {

struct PathParams {
  int connectivity = 26;  // 6, 18 or 26 neighbours
  // Propagation stops past this path value: voxels beyond it stay +inf. exp(-cutoff) is the
  // smallest transmittance anyone can see; +inf disables it.
  float cutoff = std::numeric_limits<float>::infinity();
  int threads = 0;  // 0: OpenMP default; more than the hardware has are clamped to it. Results never depend on it.
  // Bytes the solver's scratch may take (0: the machine's available memory; never more than that).
  std::size_t memory_budget = 0;
};

// Throws InvalidArgument unless connectivity is 6, 18 or 26: the one check of it, for the solver's
// inputs and the bake plan.
void validate_connectivity(int connectivity);

// The contract checks of shortest_paths, shared by every backend (each adds its own size limit):
// dims and channels >= 1, connectivity 6/18/26, finite voxel_size > 0, no NaN cutoff, sigma finite
// and >= 0, seeds finite or +inf. Throws InvalidArgument naming the first bad element.
void validate_path_inputs(const glm::ivec3& dims, int channels, const float* sigma, const float* seeds,
                          double voxel_size, const PathParams& params);

// dims: nx,ny,nz. channels: C >= 1. Arrays are C order [x][y][z][c] (see grid.h):
//   sigma  count*C extinction, 1/m, finite and >= 0
//   seeds  count*C initial values, finite or +inf (no source); may be negative
//   mask   count flags or nullptr (all voxels); voxels outside it are never entered and get +inf
//   out    count*C results; +inf where unreachable (or beyond the cutoff)
// Throws InvalidArgument for bad settings or values (validate_path_inputs), BudgetExceeded when the
// scratch is over memory_budget (checked before anything is allocated) or past 2^31 padded voxels,
// Cancelled if interrupted. Re-entrant: the interrupter may call shortest_paths again on the same
// thread.
void shortest_paths(const glm::ivec3& dims, int channels, const float* sigma, const float* seeds,
                    const std::uint8_t* mask, double voxel_size, const PathParams& params, float* out,
                    Interrupter* interrupter = nullptr);

// The solver's scratch memory for one channel solved at a time (padded costs, distances and queue
// tags, 12 bytes a padded voxel), kept by a caller between solves (the bake workspace,
// workspace.h) so that repeated solves of one size reuse pages that are already mapped.
class PathScratch {
 public:
  PathScratch();
  ~PathScratch();
  PathScratch(PathScratch&&) noexcept;
  PathScratch& operator=(PathScratch&&) noexcept;
  std::size_t bytes() const;  // held now
  struct Impl;                // shortest_paths.cpp
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

// shortest_paths without validate_path_inputs, for the bake: its plan checked the settings and it
// built sigma (finite, >= 0) and the seeds (finite or +inf) itself. The size limit still applies.
// scratch: the caller's kept scratch, grown to one per channel solved at once; nullptr: each thread's
// own, kept up to 32 MiB.
void solve_shortest_paths(const glm::ivec3& dims, int channels, const float* sigma, const float* seeds,
                          const std::uint8_t* mask, double voxel_size, const PathParams& params, float* out,
                          Interrupter* interrupter = nullptr, std::vector<PathScratch>* scratch = nullptr);

}  // namespace lucent
