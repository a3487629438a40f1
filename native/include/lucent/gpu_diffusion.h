// The diffusion solver (diffusion.h) on the GPU backend: the multigrid hierarchy of multigrid.h is
// built on the host (the same code as the CPU's) and iterated in the backend's own EGL context as
// plain V-cycles (shaders/diffusion_smooth.comp, diffusion_residual.comp, diffusion_restrict.comp,
// diffusion_prolong.comp, diffusion_norm.comp). Float32 on the GPU: tolerances below about 1e-5
// may not be reached (stats.converged then says so).
#pragma once

#include "lucent/diffusion.h"

namespace lucent::gpu {

// Same contract as lucent::solve_diffusion, with params.krylov ignored (V-cycles) and
// params.threads used only for the host-side set-up. Throws BackendUnavailable without a context.
DiffusionStats solve_diffusion(const DiffusionMedium& m, const float* q, float* phi, bool warm_start,
                               const DiffusionParams& params = {}, Interrupter* interrupter = nullptr);

}  // namespace lucent::gpu
