// One frame of the whole pipeline: voxelize, render RSMs, seed, solve, emit, sample.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "lucent/grid.h"
#include "lucent/interrupt.h"
#include "lucent/lights.h"
#include "lucent/mesh.h"
#include "lucent/voxelize.h"

namespace lucent {

enum class Model {
  Paper,       // Eqs. 1-3 verbatim: edge cost = length * sigma_t
  Calibrated,  // edge cost and normalization fitted to Cycles (docs/model.md)
};

enum class Backend { Cpu, Gpu };

// Optical properties of one medium, per channel.
struct Medium {
  std::array<float, 3> sigma_t{100.f, 100.f, 100.f};  // extinction, 1/m
  std::array<float, 3> albedo{0.f, 0.f, 0.f};         // single-scattering albedo in [0,1)
  float anisotropy = 0.f;                             // Henyey-Greenstein g
  float ior = 1.4f;                                   // relative index of refraction (eta)
};

// An optional per-voxel density multiplier on a grid of its own, sampled trilinearly at the bake
// grid's voxel centres (world space). data: spec.count()*channels, finite and >= 0.
struct DensityField {
  GridSpec spec;
  int channels = 1;
  const float* data = nullptr;
};

struct BakeParams {
  VoxelizeParams voxelize;
  int rsm_factor = 2;                                     // N, RSM texels per voxel along each axis (>= 1)
  int connectivity = 26;                                  // 6, 18 or 26
  float cutoff = std::numeric_limits<float>::infinity();  // optical-path cutoff tau_max
  int channels = 3;                                       // 1 (luminance) or 3 (RGB)
  Model model = Model::Paper;
  Backend backend = Backend::Cpu;
  bool return_volume = false;  // keep the radiance volume and the path field in the result
  int threads = 0;             // 0: OpenMP default; results never depend on it
};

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
                                 const DensityField* density, const float* points, std::size_t num_points,
                                 const BakeParams& params);

// True when grey lights, media (as prepare_bake returned them) and density make the three channels
// one problem, so a bake solves one channel and copies it ("compute only what the scene needs").
bool channels_are_one_problem(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                              const std::int32_t* triangle_media, const DensityField* density,
                              const BakeParams& params);

BakeResult bake(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                const std::int32_t* triangle_media, const DensityField* density, const float* points,
                std::size_t num_points, const BakeParams& params, Interrupter* interrupter = nullptr);

}  // namespace lucent
