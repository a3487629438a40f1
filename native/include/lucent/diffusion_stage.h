// The diffusion model as one stage of a bake (issue 11): from the bake's grid, medium mask and
// media to the emission radiance volume the rest of the pipeline samples, on either backend. The
// bake plan calls this where the other models run the shortest-path solve and Eq. 1.
#pragma once

#include <cstdint>
#include <vector>

#include "lucent/bake_params.h"
#include "lucent/diffusion.h"
#include "lucent/lights.h"
#include "lucent/medium.h"
#include "lucent/mesh.h"

namespace lucent {

struct DiffusionStageInput {
  const MeshView* mesh = nullptr;              // the baked mesh (its RSMs give the sources)
  const std::vector<Light>* lights = nullptr;  // in light order
  const std::vector<Medium>* media = nullptr;  // as given (not the calibrated edge media)
  const std::int32_t* voxel_media = nullptr;   // spec.count() ids, or nullptr for media[0]
  const float* triangle_eta = nullptr;         // num_triangles IORs, or nullptr for the voxel's medium
  const DensityField* density = nullptr;       // optional density multiplier
  GridSpec spec;                               // the bake grid
  const std::uint8_t* mask = nullptr;          // spec.count() medium flags (solid | surface)
  int channels = 3;                            // 1 (luminance) or 3
  int rsm_factor = 2;                          // N, RSM texels per voxel along each axis
  double absorption_floor = 0.0;               // b of diffusion_coefficients
  // true: the boundary of Cycles' random walk, which enters through a cosine lobe and ends at its
  // first surface hit with no internal reflection: Robin A = 1 and entry Ft = 1 whatever the IOR.
  // false: the media's IORs set A and Ft (the analytic tests' boundary).
  bool index_matched = false;
};

// The bake's settings of the stage, one place for both backends (issue 11, docs/fidelity.md):
//  * absorption floor b = the calibrated model's fitted b (model.h, ~1/224): Cycles ends every
//    random walk after 256 scattering events (BSSRDF_MAX_BOUNCES), which acts as ~1/256 extra
//    absorption per event (docs/model.md); at the albedos of skin and wax (1 - alpha ~ 1e-3) it is
//    what makes light die in thick parts, and the harness measures the model with and without it.
//  * index-matched boundary: Cycles 3.4's subsurface_random_walk samples its entry direction from
//    a cosine lobe and stops at the first surface hit (no Fresnel inside), so its walks see eta 1;
//    it also makes the exitance independent of the surface's tilt to the grid (diffusion.h).
//  * solver tolerance 1e-3 (relative residual): bench_diffusion measures the radiance within
//    2e-4 (rel. L1) of a 1e-7 solve, a tenth of an 8-bit display step, for one CG iteration less.
void bake_stage_settings(const BakeParams& params, DiffusionStageInput& in, DiffusionParams& dp);

// A stage's per-voxel coefficients (diffusion_coefficients of its media and density) and the
// DiffusionMedium that views them; both backends' stages start from it. Move it, never copy it:
// the view points into the vectors. Throws InvalidArgument for a missing input.
struct StageMedium {
  std::vector<float> sigma_a, sigma_s, eta, entry_depth;
  DiffusionMedium medium;
};
StageMedium stage_medium(const DiffusionStageInput& in);
// The same into s, reusing its vectors: on the same grid the next frame overwrites the pages it
// has instead of faulting in fresh ones (a vector over four times the size needed is given back).
void stage_medium(const DiffusionStageInput& in, StageMedium& s);

// What the CPU stage keeps between frames when the caller has one (DiffusionState does): the
// medium's arrays and the sources. Measured on the bunny @64, three channels, warm: the medium
// stage 2.4x and the bake 1.17x faster than with fresh arrays each frame (issue 16).
struct DiffusionStageScratch {
  StageMedium medium;
  std::vector<float> sources;  // q, spec.count() * channels
};

// The per-triangle IORs the sources' entry Fresnel uses: in.triangle_eta, or nullptr (the medium's
// eta, 1 when index-matched) under the index-matched boundary.
const float* stage_entry_eta(const DiffusionStageInput& in);

struct DiffusionStageTimes {
  double medium_ms = 0, rsm_ms = 0, sources_ms = 0, solve_ms = 0, radiance_ms = 0;
};

// radiance: spec.count()*channels, L = J / pi (diffusion.h). solver: kept by the caller between
// frames for the warm start and the operator reuse, or nullptr for a one-off solver; phi:
// spec.count()*channels, the previous frame's fluence when warm_start, receives this frame's.
// scratch: kept by the caller between frames, or nullptr for arrays of this call's own.
// CPU: render_rsm + diffusion_sources + DiffusionSolver. Throws as its parts do (InvalidArgument,
// BudgetExceeded, Cancelled).
DiffusionStats diffusion_stage(const DiffusionStageInput& in, const DiffusionParams& params, DiffusionSolver* solver,
                               float* phi, bool warm_start, float* radiance, Interrupter* interrupter = nullptr,
                               DiffusionStageTimes* times = nullptr, DiffusionStageScratch* scratch = nullptr);

}  // namespace lucent
