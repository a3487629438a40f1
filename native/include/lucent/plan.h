// The plan of one bake, shared by the CPU and GPU backends (issue 9): every input checked once, the
// grid, the memory estimate, and the media as the solver sees them under the model. Each backend
// then runs its own stages on the plan (bake.cpp, gpu/gpu_bake.cpp).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "lucent/bake_params.h"
#include "lucent/grid.h"
#include "lucent/lights.h"
#include "lucent/medium.h"
#include "lucent/mesh.h"
#include "lucent/shortest_paths.h"

namespace lucent {

struct BakePlan {
  MeshView mesh;  // the caller's mesh, validated (MeshView::validated: no stage checks it again)
  GridSpec spec;  // the grid both backends voxelize on: fit_grid(mesh, params.voxelize)
  // The media as the solver sees them (solver_media) and the seed normalization N per medium and
  // channel (seed_normalization), both from the model.
  std::vector<Medium> media;
  std::vector<std::array<double, 3>> normalization;
  bool several = false;    // triangle_media name more than one medium: per-voxel medium ids
  int uniform_medium = 0;  // the one medium when !several
  int channels = 3;        // C: the result's channels
  int solve_channels = 3;  // Ci: 1 when the three channels are one problem (channels_are_one_problem)
  double bytes = 0;        // the memory estimate that was checked against the budget
  PathParams paths;        // connectivity, cutoff and threads for the solver

  // N of Eq. 2's seed for a voxel of `medium` and internal channel c: per channel when Ci = 3, the
  // Rec. 709 luminance when C = 1 (as build_sigma), channel 0 of a grey scene.
  double seed_factor(int medium, int c) const;
};

// The media the solver sees: this is the one place a model changes the edge costs
// (shortest_paths charges |offset| * voxel_size * (sigma_a + sigma_b) / 2 per step).
//   Paper: Eqs. 1-3 verbatim, sigma = the medium's sigma_t.
//   Calibrated: sigma_t replaced by the fitted per-channel edge extinction (calibrated_edge_media,
//   model.h; albedo, g and ior kept).
//   Diffusion: the media as given; the diffusion stage turns them into sigma_a and sigma_s'
//   (diffusion_media.h) and does not use edge costs.
std::vector<Medium> solver_media(Model model, const std::vector<Medium>& media);

// N per medium and channel that scales the seed irradiance P (L = N Ft P exp(-path)): 1 under
// Paper, calibrated_normalization under Calibrated.
std::vector<std::array<double, 3>> seed_normalization(Model model, const std::vector<Medium>& media);

// Checks every input of a bake once and plans it. params: ranges from BakeLimits; lights
// (validate_light); media (1 to kMaxMedia, validate_medium); triangle_media (num_triangles ids into
// media, or nullptr for media[0]); medium (validate_medium_source); points (num_points by 3,
// finite); the mesh (validate_mesh). Throws InvalidArgument naming the first bad input, and
// BudgetExceeded when the estimate is over params.voxelize.memory_budget (nothing allocated).
BakePlan plan_bake(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                   const std::int32_t* triangle_media, const MediumSource* medium, const float* points,
                   std::size_t num_points, const BakeParams& params);

// True when grey lights, media (as solver_media returned them) and density make the three
// channels one problem, so a bake solves one channel and copies it ("compute only what the scene
// needs"). Under Calibrated and Diffusion the albedo must be grey too (the normalization and
// sigma_a depend on it).
bool channels_are_one_problem(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                              const std::int32_t* triangle_media, const MediumSource* medium, const BakeParams& params);

// A field of `count` values computed on `computed` channels (1 where channels_are_one_problem) as
// `channels` channels: x itself when they agree, else each value repeated per channel.
std::vector<float> widen_channels(std::vector<float>&& x, std::size_t count, int computed, int channels);

}  // namespace lucent
