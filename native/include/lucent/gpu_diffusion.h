// The diffusion solver (diffusion.h) on the GPU backend: the multigrid hierarchy of multigrid.h is
// built on the host (the same code as the CPU's) and iterated in the backend's own EGL context as
// plain V-cycles (shaders/diffusion_smooth.comp, diffusion_residual.comp, diffusion_restrict.comp,
// diffusion_prolong.comp, diffusion_norm.comp); the sources come from the GPU's own RSMs
// (shaders/diffusion_inject.comp). Float32 on the GPU: tolerances below about 1e-5
// may not be reached (stats.converged then says so).
#pragma once

#include "lucent/bake.h"
#include "lucent/diffusion.h"
#include "lucent/diffusion_stage.h"
#include "lucent/lights.h"
#include "lucent/mesh.h"
#include "lucent/plan.h"

namespace lucent::gpu {

// Same contract as lucent::solve_diffusion, with params.krylov ignored (V-cycles) and
// params.threads used only for the host-side set-up. Throws BackendUnavailable without a context.
DiffusionStats solve_diffusion(const DiffusionMedium& m, const float* q, float* phi, bool warm_start,
                               const DiffusionParams& params = {}, Interrupter* interrupter = nullptr);

// The sources of every light, as render_rsm (factor rsm_factor) + lucent::diffusion_sources over
// the lights in order, with the RSMs rasterized and injected on the GPU
// (shaders/rsm_raster.comp, diffusion_inject.comp; 64-bit fixed-point sums, deterministic). Adds
// to q (m.spec.count()*m.channels, W/m^3). triangle_eta: num_triangles IORs or nullptr for the
// medium's (m.eta or m.eta_uniform). channels 1 or 3.
void diffusion_sources(const MeshView& mesh, const std::vector<Light>& lights, const DiffusionMedium& m, int rsm_factor,
                       const float* triangle_eta, float* q, Interrupter* interrupter = nullptr);

// lucent::diffusion_stage with the RSMs, the sources and the solve on the GPU (the coefficients and
// the exitance, two cheap per-voxel passes, on the host). Same contract, no reusable solver.
DiffusionStats diffusion_stage(const DiffusionStageInput& in, const DiffusionParams& params, float* phi,
                               bool warm_start, float* radiance, Interrupter* interrupter = nullptr,
                               DiffusionStageTimes* times = nullptr);

// gpu::bake under Model::Diffusion, on its plan: voxelization (gpu::voxelize_on), the medium on the
// host (assign_media, evaluate_density on the GPU's mask, as gpu::bake does), gpu::diffusion_stage
// and gpu::sample_points, each its own GL job. Same result contract as lucent::cpu::bake under
// Diffusion (r.paths holds the fluence).
BakeResult bake_diffusion(const BakePlan& plan, const std::vector<Light>& lights, const std::int32_t* triangle_media,
                          const MediumSource* medium, const float* points, std::size_t num_points,
                          const BakeParams& params, Interrupter* interrupter = nullptr);

}  // namespace lucent::gpu
