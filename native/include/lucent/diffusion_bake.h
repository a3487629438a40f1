// Stages 3-6 of a bake under Model::Diffusion on the CPU (issue 11): after the shared plan, the
// voxelization and the medium (mask, per-voxel media, density), the diffusion stage
// (diffusion_stage.h) and the sampling at the points, into the BakeResult.
#pragma once

#include <cstdint>
#include <vector>

#include "lucent/bake.h"
#include "lucent/plan.h"

namespace lucent {

// mask: r.grid.spec.count() medium flags; voxel_media: per-voxel medium ids when plan.several,
// else empty; density: the evaluated medium source on the grid or nullptr. Fills r.point_radiance,
// the stage times, and with params.return_volume r.volume (the radiance L = J / pi) and r.paths
// (the fluence phi, W/m^2, which this model has in place of the optical path).
void finish_diffusion_bake(const BakePlan& plan, const std::vector<Light>& lights, const std::int32_t* triangle_media,
                           const std::uint8_t* mask, const std::vector<std::int32_t>& voxel_media,
                           const DensityField* density, const float* points, std::size_t num_points,
                           const BakeParams& params, Interrupter* interrupter, BakeResult& r);

}  // namespace lucent
