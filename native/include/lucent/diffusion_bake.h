// Stages 3-6 of a bake under Model::Diffusion on the CPU (issue 11): after the shared plan, the
// voxelization and the medium (mask, per-voxel media, density), the diffusion stage
// (diffusion_stage.h) and the sampling at the points, into the BakeResult.
#pragma once

#include <cstdint>
#include <vector>

#include "lucent/bake.h"
#include "lucent/diffusion.h"
#include "lucent/diffusion_stage.h"
#include "lucent/plan.h"

namespace lucent {

// What a live preview keeps per object between frames under Model::Diffusion (issue 11): the solver
// (its multigrid hierarchy and scratch, reused while the medium is unchanged), the stage's medium
// and source arrays (reused on the same grid, issue 16) and the last fluence, which starts the next
// frame's solve when the solved channels are the same: as it is on the same grid (dims, origin,
// voxel size), from the nearest previous voxel on a grid that moved or was resized (a deforming
// mesh refits its grid every frame). Otherwise the solve starts from zero. One state per object,
// one bake at a time. A cancelled bake leaves it usable (phi then holds a finite iterate, or it is
// reset).
struct DiffusionState {
  DiffusionSolver solver;
  DiffusionStageScratch stage;
  std::vector<float> phi;  // spec.count() * channels, W/m^2, of the last bake
  GridSpec spec;
  int channels = 0;
  int frames = 0;        // bakes that used this state
  bool warm = false;     // the last bake started from the previous fluence
  DiffusionStats stats;  // of the last solve
};

// mask: r.grid.spec.count() medium flags; voxel_media: per-voxel medium ids when plan.several,
// else empty; density: the evaluated medium source on the grid or nullptr. Fills r.point_radiance,
// the stage times, and with params.return_volume r.volume (the radiance L = J / pi) and r.paths
// (the fluence phi, W/m^2, which this model has in place of the optical path).
// state: the object's DiffusionState for a warm start, or nullptr for a one-off solve.
void finish_diffusion_bake(const BakePlan& plan, const std::vector<Light>& lights, const std::int32_t* triangle_media,
                           const std::uint8_t* mask, const std::vector<std::int32_t>& voxel_media,
                           const DensityField* density, const float* points, std::size_t num_points,
                           const BakeParams& params, Interrupter* interrupter, BakeResult& r,
                           DiffusionState* state = nullptr);

}  // namespace lucent
