// The GLSL compute backend: the same stages as the CPU path, run in a headless EGL context that the
// module creates on a thread of its own (never Blender's context). Results match the CPU within the
// tolerances in docs/gpu.md.
#pragma once

#include <string>

#include "lucent/bake.h"
#include "lucent/shortest_paths.h"

namespace lucent::gpu {

// Describes the context ("llvmpipe (LLVM 15...), 4.5 Core") or throws BackendUnavailable with why.
std::string device_info();

// Same contract as lucent::shortest_paths.
void shortest_paths(const glm::ivec3& dims, int channels, const float* sigma, const float* seeds,
                    const std::uint8_t* mask, double voxel_size, const PathParams& params, float* out,
                    Interrupter* interrupter = nullptr);

// Same contract as lucent::bake, every stage on the GPU.
BakeResult bake(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                const std::int32_t* triangle_media, const DensityField* density, const float* points,
                std::size_t num_points, const BakeParams& params, Interrupter* interrupter = nullptr);

}  // namespace lucent::gpu
