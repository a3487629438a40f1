// The GLSL compute backend: the same stages as the CPU path, run in a headless EGL context that the
// module creates on a thread of its own (never Blender's context). Results match the CPU within the
// tolerances in docs/gpu.md.
#pragma once

#include <cstdint>
#include <string>

#include "lucent/bake.h"
#include "lucent/medium.h"
#include "lucent/shortest_paths.h"
#include "lucent/voxelize.h"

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

// Same contracts as lucent::voxelize and lucent::voxelize_on, run as shaders/voxelize_columns.comp
// and shaders/voxelize_prefix.comp (parity: Auto on closed or even-edge meshes) plus
// shaders/voxelize_vote.comp (the three-axis vote: Auto on odd-edge meshes; its ties take the
// winding number on the host, as the CPU does): voxel for voxel the CPU's result. WindingNumber
// everywhere, and vertices over 4096 voxels from the grid, run on the CPU voxelizer (docs/gpu.md).
SolidGrid voxelize(const MeshView& mesh, const VoxelizeParams& params, Interrupter* interrupter = nullptr);
SolidGrid voxelize_on(const MeshView& mesh, const GridSpec& spec, InsideTest inside,
                      Interrupter* interrupter = nullptr);

// Stages 2-3 on the GPU (shaders/rsm_raster.comp, rsm_inject.comp, seeds.comp): every light's
// RSM rasterized on the given grid and injected into the medium mask (spec.count() flags), then
// n0 = -ln P; the same result as render_rsm + collect_irradiance over the lights in order +
// reduce_irradiance + seeds_from_irradiance, within the tolerances of docs/gpu.md.
// triangle_eta: num_triangles IORs or nullptr for eta. seeds: spec.count()*channels, +inf unlit.
void inject_seeds(const MeshView& mesh, const std::vector<Light>& lights, const GridSpec& spec,
                  const std::uint8_t* mask, int rsm_factor, double eta, const float* triangle_eta, int channels,
                  float* seeds, Interrupter* interrupter = nullptr);

// Same contract as lucent::build_sigma (medium.h), run as shaders/medium.comp: bit for bit the CPU's
// values (float denormals aside, which a GPU may flush). What gpu::bake runs per channel.
void build_sigma(const std::vector<Medium>& media, const std::int32_t* voxel_media, const DensityField* density,
                 const GridSpec& spec, const std::uint8_t* mask, int channels, float* sigma);

// What gpu::bake may leave out of its result to save a read-back.
struct GpuBakeOptions {
  // false: r.grid gets its spec, closed, used and ambiguous, and solid and surface only where the
  // host had them anyway (several media or a medium source, whose CPU stages need the mask; the CPU
  // voxelizer) or return_volume asks for the volume (whose users read the mask with it); else they
  // stay empty and the bake reads no voxel flags back. The Python binding keeps true: its result
  // exposes the grid's flags.
  bool grid_flags = true;
};

// Same contract as lucent::cpu::bake (both models, the same plan: plan.h), every stage on the GPU in
// one job: voxelization, the RSMs and injection, the edge costs, the solve, radiance and sampling.
// With several media or a medium source, assign_media and evaluate_density run on the CPU on the
// GPU's mask (read back for them) and go up once; the edge costs of every channel are then built
// on the GPU (medium.comp). The vote's tie-breaks are decided on the host too (docs/gpu.md). With
// one medium and no source the voxel flags are read back only for r.grid, after the point values.
BakeResult bake(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                const std::int32_t* triangle_media, const MediumSource* medium, const float* points,
                std::size_t num_points, const BakeParams& params, Interrupter* interrupter = nullptr,
                const GpuBakeOptions& options = {});

// Read-backs from the GPU since the process started, by what they carried (tests and traces:
// each one drains the GPU's queue, issue 16). downloads counts every buffer read-back;
// flag_downloads the voxel-flag read-backs (solid and surface together count once);
// counter_downloads the relaxation's changed-tile counter checks.
struct ReadbackCounts {
  std::uint64_t downloads = 0, flag_downloads = 0, counter_downloads = 0;
};
ReadbackCounts readback_counts();

}  // namespace lucent::gpu
