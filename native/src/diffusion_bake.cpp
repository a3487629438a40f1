#include "lucent/diffusion_bake.h"
#include "lucent/plan.h"

#include <chrono>

#include "lucent/diffusion_stage.h"
#include "lucent/radiance.h"

namespace lucent {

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
  // The previous frame's fluence is a guess for this one only on the same voxels and channels.
  const bool warm = state && state->channels == Ci && state->spec.dims == spec.dims &&
                    state->spec.origin == spec.origin && state->spec.voxel_size == spec.voxel_size &&
                    phi.size() == count * Ci;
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
