// The settings of one bake and their one set of defaults and ranges (issue 9): the bound
// lucent_native.BakeParams, the add-on's contract.BakeSettings, its UI properties and the CLI all
// take theirs from here (BakeParams::limits() in Python; tests compare them). The defaults are the
// add-on's Preview preset.
#pragma once

#include <cstddef>
#include <limits>

#include "lucent/voxelize.h"

namespace lucent {

enum class Model {
  Paper,       // Eqs. 1-3 verbatim: edge cost = length * sigma_t
  Calibrated,  // edge cost and normalization fitted to Cycles (docs/model.md)
  Diffusion,   // the diffusion equation on the grid with a Robin boundary (issue 11, diffusion.h)
};

enum class Backend { Cpu, Gpu };

// The ranges the bake plan checks (plan.cpp), in one place. ln.voxelize alone keeps its own
// resolution range (VoxelizeParams::max_resolution).
struct BakeLimits {
  static constexpr int kMinResolution = 4;
  static constexpr int kMaxResolution = 1024;
  static constexpr int kMinRsmFactor = 1;
  static constexpr int kMaxRsmFactor = 16;
  static constexpr int kConnectivities[3] = {6, 18, 26};
  static constexpr int kChannels[2] = {1, 3};
  static constexpr std::size_t kMaxMedia = 65536;
};

struct BakeParams {
  // resolution (64: voxels on the longest axis), voxel_size (0: use resolution), margin (1 voxel),
  // memory_budget (4 GiB), inside (Auto). max_resolution is set from BakeLimits by the plan.
  VoxelizeParams voxelize;
  int rsm_factor = 2;                                     // N, RSM texels per voxel along each axis
  int connectivity = 18;                                  // 6, 18 or 26
  float cutoff = std::numeric_limits<float>::infinity();  // optical-path cutoff tau_max (>= 0, +inf: none)
  int channels = 3;                                       // 1 (luminance) or 3 (RGB)
  Model model = Model::Diffusion;  // the presets' model (addon/contract.py PRESETS, docs/fidelity.md)
  Backend backend = Backend::Cpu;
  bool return_volume = false;  // keep the radiance volume and the path field in the result
  int threads = 0;             // 0: OpenMP default; results never depend on it
};

}  // namespace lucent
