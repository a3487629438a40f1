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

// Same contracts as lucent::emit_radiance and lucent::sample_points (radiance.h), run as
// shaders/radiance.comp and shaders/sample.comp; float32 on the GPU where the CPU uses double
// (tolerances in docs/gpu.md).
void emit_radiance(const float* paths, std::size_t n, double ft, float* radiance);
void sample_points(const GridSpec& spec, int channels, const float* field, const std::uint8_t* valid,
                   const float* points, std::size_t num_points, float* out);

// Same contract as lucent::bake. Today voxelization, the medium, the RSMs and seed injection run
// on the CPU core (the same functions lucent::bake calls); the solve, radiance and sampling run
// on the GPU with the volume resident there (docs/gpu.md says what is left).
BakeResult bake(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                const std::int32_t* triangle_media, const DensityField* density, const float* points,
                std::size_t num_points, const BakeParams& params, Interrupter* interrupter = nullptr);

}  // namespace lucent::gpu
