#include "lucent/diffusion_bake.h"
#include "lucent/plan.h"

#include <chrono>

#include "lucent/diffusion_stage.h"
#include "lucent/radiance.h"

namespace lucent {
namespace {

// field (channels per voxel on grid `from`) at the centres of grid `to`, from the nearest voxel of
// `from`; 0 where a centre falls outside it.
std::vector<float> resample_nearest(const GridSpec& from, const std::vector<float>& field, const GridSpec& to, int C) {
  std::vector<float> out(to.count() * C, 0.f);
  for (int i = 0; i < to.dims.x; ++i)
    for (int j = 0; j < to.dims.y; ++j)
      for (int k = 0; k < to.dims.z; ++k) {
        const glm::dvec3 g = glm::floor((to.centre(i, j, k) - from.origin) / from.voxel_size);
        if (!(g.x >= 0 && g.y >= 0 && g.z >= 0 && g.x < from.dims.x && g.y < from.dims.y && g.z < from.dims.z))
          continue;
        const std::size_t a = from.index(int(g.x), int(g.y), int(g.z)), b = to.index(i, j, k);
        for (int c = 0; c < C; ++c) out[b * C + c] = field[a * C + c];
      }
  return out;
}

}  // namespace

void finish_diffusion_bake(const BakePlan& plan, const std::vector<Light>& lights, const std::int32_t* triangle_media,
                           const std::uint8_t* mask, const std::vector<std::int32_t>& voxel_media,
                           const DensityField* density, const float* points, std::size_t num_points,
                           const BakeParams& params, Interrupter* interrupter, BakeResult& r, DiffusionState* state) {
  using Clock = std::chrono::steady_clock;
  const GridSpec& spec = r.grid.spec;
  const std::size_t count = spec.count();
  const int C = plan.channels, Ci = plan.solve_channels;
  std::vector<float> triangle_eta;
  if (plan.several) {
    triangle_eta.resize(plan.mesh.num_triangles);
    for (std::int64_t f = 0; f < plan.mesh.num_triangles; ++f) triangle_eta[f] = plan.media[triangle_media[f]].ior;
  }
  const std::vector<Medium> one = {plan.media[plan.uniform_medium]};
  DiffusionStageInput in;
  in.mesh = &plan.mesh;
  in.lights = &lights;
  in.media = plan.several ? &plan.media : &one;
  in.voxel_media = plan.several ? voxel_media.data() : nullptr;
  in.triangle_eta = plan.several ? triangle_eta.data() : nullptr;
  in.density = density;
  in.spec = spec;
  in.mask = mask;
  in.channels = Ci;
  DiffusionParams dp;
  bake_stage_settings(params, in, dp);
  DiffusionStageTimes dt;
  std::vector<float> local_phi, volume(count * Ci);
  std::vector<float>& phi = state ? state->phi : local_phi;
  // The previous frame's fluence starts this frame's solve: as it is on the same grid, and taken at
  // each voxel centre from the nearest previous voxel when the grid moved or was resized (a
  // deforming mesh refits its grid every frame). It is only the initial guess: the solve still
  // converges to its tolerance.
  const bool warm = state && state->channels == Ci && state->spec.count() > 0 && phi.size() == state->spec.count() * Ci;
  const bool same_grid = state && state->spec.dims == spec.dims && state->spec.origin == spec.origin &&
                         state->spec.voxel_size == spec.voxel_size;
  if (warm && !same_grid) phi = resample_nearest(state->spec, phi, spec, Ci);
  if (!warm) phi.assign(count * Ci, 0.f);
  if (state) state->channels = 0;  // until this solve is complete (a cancel leaves a partial iterate)
  const DiffusionStats stats = diffusion_stage(in, dp, state ? &state->solver : nullptr, phi.data(), warm,
                                               volume.data(), interrupter, &dt, state ? &state->stage : nullptr);
  if (state) {
    state->spec = spec;
    state->channels = Ci;
    state->warm = warm;
    state->stats = stats;
    ++state->frames;
  }
  r.times.medium_ms += dt.medium_ms;
  r.times.rsm_ms = dt.rsm_ms;
  r.times.inject_ms = dt.sources_ms;
  r.times.solve_ms = dt.solve_ms;
  r.times.radiance_ms = dt.radiance_ms;
  check_interrupt(interrupter, 0.9);

  // Sampling, as the other models do: medium voxels only; a grey scene's one channel copied to three.
  const auto t = Clock::now();
  r.point_radiance.resize(num_points * C);
  if (Ci == C) {
    sample_points(spec, C, volume.data(), mask, points, num_points, r.point_radiance.data());
  } else {
    std::vector<float> single(num_points);
    sample_points(spec, 1, volume.data(), mask, points, num_points, single.data());
    for (std::size_t q = 0; q < num_points; ++q)
      for (int c = 0; c < C; ++c) r.point_radiance[q * C + c] = single[q];
  }
  r.times.sample_ms = std::chrono::duration<double, std::milli>(Clock::now() - t).count();
  check_interrupt(interrupter, 1.0);
  if (params.return_volume) {
    r.volume = widen_channels(std::move(volume), count, Ci, C);
    r.paths = widen_channels(state ? std::vector<float>(phi) : std::move(phi), count, Ci, C);
  }
}

}  // namespace lucent
