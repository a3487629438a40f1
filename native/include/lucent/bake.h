// One frame of the whole pipeline: voxelize, render RSMs, seed, solve, emit, sample.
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

// points: num_points by 3 world-space sample positions (usually the mesh vertices).
// media: one or more media; triangle_media (num_triangles ids into media) or nullptr for media[0].
// Throws InvalidArgument, BudgetExceeded, BackendUnavailable or Cancelled; returns nothing partial.
// Checks every input of a bake (both backends) and returns the media the solver sees: media as given
// under Model::Paper, with sigma_t replaced by the calibrated edge extinction under Calibrated.
// Throws InvalidArgument naming the first bad input.
std::vector<Medium> prepare_bake(const MeshView& mesh, const std::vector<Light>& lights,
                                 const std::vector<Medium>& media, const std::int32_t* triangle_media,
                                 const MediumSource* medium, const float* points, std::size_t num_points,
                                 const BakeParams& params);

// True when grey lights, media (as prepare_bake returned them) and density make the three channels
// one problem, so a bake solves one channel and copies it ("compute only what the scene needs").
bool channels_are_one_problem(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                              const std::int32_t* triangle_media, const MediumSource* medium, const BakeParams& params);

namespace cpu {
// The CPU backend. Callers that let params.backend choose use engine::bake (engine.h).
BakeResult bake(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                const std::int32_t* triangle_media, const MediumSource* medium, const float* points,
                std::size_t num_points, const BakeParams& params, Interrupter* interrupter = nullptr);
}  // namespace cpu

}  // namespace lucent
