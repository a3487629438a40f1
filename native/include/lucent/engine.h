// The engine's entry points that pick a backend (issue 9): the bindings and any other caller ask
// here, with params.backend, and never choose between lucent::cpu and lucent::gpu themselves.
//
// Why a library of its own (lucent_engine, native/src/engine) rather than a registry: the core
// (lucent_core) must not depend on GL, and the GPU library depends on the core, so the one place
// that sees both is a small library above them. A registry filled by static initializers would do
// the same with less visible wiring, and static libraries drop unreferenced initializers.
#pragma once

#include "lucent/bake.h"
#include "lucent/shortest_paths.h"

namespace lucent::engine {

// lucent::cpu::bake or lucent::gpu::bake, by params.backend (same contract: bake.h). The workspace
// serves the CPU backend; the GPU backend keeps its memory on the device and does not use it.
// diffusion_state: the CPU's warm start between frames (diffusion_bake.h); the GPU backend
// solves from zero and leaves it untouched.
BakeResult bake(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                const std::int32_t* triangle_media, const MediumSource* medium, const float* points,
                std::size_t num_points, const BakeParams& params, Interrupter* interrupter = nullptr,
                BakeWorkspace* workspace = nullptr, DiffusionState* diffusion_state = nullptr);

// lucent::shortest_paths or lucent::gpu::shortest_paths, by backend (same contract: shortest_paths.h).
void shortest_paths(Backend backend, const glm::ivec3& dims, int channels, const float* sigma, const float* seeds,
                    const std::uint8_t* mask, double voxel_size, const PathParams& params, float* out,
                    Interrupter* interrupter = nullptr);

}  // namespace lucent::engine
