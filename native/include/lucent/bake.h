// One frame of the whole pipeline: voxelize, evaluate the medium, render RSMs, seed, solve, emit,
// sample. Its settings are in bake_params.h, its plan (shared by both backends) in plan.h, and
// engine::bake (engine.h) picks the backend.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "lucent/bake_params.h"
#include "lucent/grid.h"
#include "lucent/interrupt.h"
#include "lucent/lights.h"
#include "lucent/medium.h"
#include "lucent/mesh.h"
#include "lucent/voxelize.h"
#include "lucent/workspace.h"

namespace lucent {

struct StageTimes {
  double voxelize_ms = 0, medium_ms = 0, rsm_ms = 0, inject_ms = 0, solve_ms = 0, radiance_ms = 0, sample_ms = 0,
         total_ms = 0;
};

struct BakeResult {
  SolidGrid grid;
  int channels = 3;
  std::vector<float> point_radiance;  // num_points*channels, emission-shader units
  std::vector<float> volume;          // grid.spec.count()*channels radiance (if return_volume)
  std::vector<float> paths;           // grid.spec.count()*channels n(v) (if return_volume)
  std::vector<float> density;         // grid.spec.count()*density_channels (if return_volume and a medium source)
  int density_channels = 0;
  StageTimes times;
};

// One bake on the CPU. mesh: world metres (MeshView). lights: in the engine's units (lights.h).
// media: one or more media; triangle_media: num_triangles ids into media, or nullptr for media[0].
// medium: the heterogeneous source (medium.h), evaluated on the bake grid, or nullptr.
// points: num_points by 3 world-space sample positions (usually the mesh vertices).
// The inputs are checked once by plan_bake (plan.h). Throws InvalidArgument, BudgetExceeded or
// Cancelled (gpu::bake also BackendUnavailable); returns nothing partial.
// workspace: memory kept between bakes of one object (workspace.h), or nullptr for a one-off bake.
// Results are bit-identical with and without one.
struct DiffusionState;  // diffusion_bake.h: a live preview's per-object warm start (Model::Diffusion only)

namespace cpu {
// The CPU backend. Callers that let params.backend choose use engine::bake (engine.h).
BakeResult bake(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                const std::int32_t* triangle_media, const MediumSource* medium, const float* points,
                std::size_t num_points, const BakeParams& params, Interrupter* interrupter = nullptr,
                BakeWorkspace* workspace = nullptr, DiffusionState* diffusion_state = nullptr);
}  // namespace cpu

}  // namespace lucent
