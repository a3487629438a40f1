// The CPU backend: one frame of the pipeline of Ozawa et al. 2016 on the shared plan (plan.h):
// voxelize, medium, RSM per light, seed (Eqs. 2-3), shortest optical paths, emit (Eq. 1), sample at
// the points. Every stage is timed.
#include "lucent/bake.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "lucent/diffusion_bake.h"
#include "lucent/errors.h"
#include "lucent/fresnel.h"
#include "lucent/medium.h"
#include "lucent/medium_source.h"
#include "lucent/model.h"
#include "lucent/plan.h"
#include "lucent/radiance.h"
#include "lucent/resources.h"
#include "lucent/rsm.h"
#include "lucent/rsm_batch.h"
#include "lucent/shortest_paths.h"
#include "lucent/workspace.h"

namespace lucent {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// Sets the OpenMP thread count of the calling thread for the call and restores it on the way out,
// exceptions included (so params.threads never leaks into the caller's later parallel work).
class ThreadScope {
 public:
  // Clamped to the hardware: 40,000 made libgomp fail to create threads and exit the process.
  explicit ThreadScope(int threads) : previous_(omp_get_max_threads()) {
    threads = clamp_threads(threads);
    if (threads > 0) omp_set_num_threads(threads);
  }
  ~ThreadScope() { omp_set_num_threads(previous_); }
  ThreadScope(const ThreadScope&) = delete;
  ThreadScope& operator=(const ThreadScope&) = delete;

 private:
  int previous_;
};

// plan_bake, with the workspace given back first when the plan is over the budget while it holds
// memory (held pages are no longer in the machine's available memory): they never fail a bake.
BakePlan plan_in(BakeWorkspace& ws, const MeshView& mesh, const std::vector<Light>& lights,
                 const std::vector<Medium>& media, const std::int32_t* triangle_media, const MediumSource* medium,
                 const float* points, std::size_t num_points, const BakeParams& params) {
  try {
    return plan_bake(mesh, lights, media, triangle_media, medium, points, num_points, params);
  } catch (const BudgetExceeded&) {
    if (ws.bytes() == 0) throw;
  }
  ws.release();
  return plan_bake(mesh, lights, media, triangle_media, medium, points, num_points, params);
}

}  // namespace

namespace cpu {

BakeResult bake(const MeshView& mesh_in, const std::vector<Light>& lights, const std::vector<Medium>& media_in,
                const std::int32_t* triangle_media, const MediumSource* medium, const float* points,
                std::size_t num_points, const BakeParams& params, Interrupter* interrupter, BakeWorkspace* workspace,
                DiffusionState* diffusion_state) {
  const auto t_total = Clock::now();
  // The thread setting applies from here, so the plan's scans of the mesh run on it too.
  ThreadScope threads(params.threads);
  BakeWorkspace own(0);
  BakeWorkspace& ws = workspace ? *workspace : own;
  const BakePlan plan = plan_in(ws, mesh_in, lights, media_in, triangle_media, medium, points, num_points, params);
  ws.begin(params.voxelize.voxel_size > 0 ? -params.voxelize.voxel_size : double(params.voxelize.resolution));
  const MeshView& mesh = plan.mesh;
  const std::vector<Medium>& media = plan.media;
  const int C = plan.channels;
  const int Ci = plan.solve_channels;  // channels computed internally (1 for a grey scene, copied at the end)
  const bool several = plan.several;
  const int uniform_medium = plan.uniform_medium;
  BakeResult r;
  r.channels = C;

  // 1. Voxelize.
  auto t = Clock::now();
  r.grid = voxelize_on(mesh, plan.spec, params.voxelize.inside, interrupter, 0, &ws.edge_counts());
  r.times.voxelize_ms = ms_since(t);
  const GridSpec& spec = r.grid.spec;
  const std::size_t count = spec.count();
  check_interrupt(interrupter, 0.2);

  // 2. Medium: the bake's medium is solid | surface (a voxel the surface passes through is part of
  //    the object even when its centre is just outside), with sigma per voxel and channel.
  t = Clock::now();
  std::uint8_t* mask = ws.take<std::uint8_t>(WorkspaceSlot::Mask, count);
  for (std::size_t v = 0; v < count; ++v) mask[v] = (r.grid.solid[v] | r.grid.surface[v]) ? 1 : 0;
  std::vector<std::int32_t> voxel_media;
  if (several) voxel_media = assign_media(mesh, triangle_media, int(media.size()), spec, mask, interrupter);
  DensityField density_field;
  std::vector<float> density;
  if (medium) {
    density = evaluate_density(mesh, *medium, spec, mask, interrupter);
    density_field = {spec, density_channels(*medium), density.data()};
  }
  const DensityField* density_ptr = medium ? &density_field : nullptr;
  if (params.model == Model::Diffusion) {  // stages 3-6 of the diffusion model (diffusion_bake.h)
    r.times.medium_ms = ms_since(t);
    finish_diffusion_bake(plan, lights, triangle_media, mask, voxel_media, density_ptr, points, num_points, params,
                          interrupter, r, diffusion_state);
    if (params.return_volume) r.density = std::move(density), r.density_channels = medium ? density_field.channels : 0;
    ws.end(params.voxelize.memory_budget);
    r.times.total_ms = ms_since(t_total);
    return r;
  }
  // sigma, seeds and paths: workspace buffers that build_sigma, seeds_from_irradiance and the
  // solver each overwrite whole (no zero-fill).
  float* sigma = ws.take<float>(WorkspaceSlot::Sigma, count * Ci);
  if (several) {
    build_sigma(media, voxel_media.data(), density_ptr, spec, mask, Ci, sigma);
  } else {
    std::vector<Medium> one{media[uniform_medium]};
    build_sigma(one, nullptr, density_ptr, spec, mask, Ci, sigma);
  }
  r.times.medium_ms = ms_since(t);
  check_interrupt(interrupter, 0.3);

  // 3. RSM per light and injection (Eqs. 2-3), summed over lights in light order.
  std::vector<float> triangle_eta;
  if (several) {
    triangle_eta.resize(mesh.num_triangles);
    for (std::int64_t f = 0; f < mesh.num_triangles; ++f) triangle_eta[f] = media[triangle_media[f]].ior;
  }
  const double eta = media[uniform_medium].ior;
  // P in sparse form (radiance.h): entries only where texels land, summed in light and texel order.
  std::vector<IrradianceEntry> P;
  RsmParams rp;
  rp.factor = params.rsm_factor;
  rp.threads = params.threads;
  // Every light's map in one batch (rsm_batch.h: render_rsm's texels, light by light, in order).
  t = Clock::now();
  double inject_ms = 0.0;
  render_rsm_batch(
      mesh, lights, spec, rp,
      [&](std::size_t li, std::vector<RsmTexel>& texels) {
        const auto ti = Clock::now();
        collect_irradiance(texels, spec, mask, params.rsm_factor, eta, several ? triangle_eta.data() : nullptr,
                           triangle_eta.size(), Ci, P);
        inject_ms += ms_since(ti);
        check_interrupt(interrupter, 0.3 + 0.2 * double(li + 1) / lights.size());
      },
      interrupter);
  r.times.rsm_ms += ms_since(t) - inject_ms;
  r.times.inject_ms += inject_ms;
  t = Clock::now();
  reduce_irradiance(P);
  if (params.model == Model::Calibrated) {
    // The calibrated radiometric normalization N (plan.h) of each voxel's medium scales its seed
    // irradiance: L = Ft exp(-(n0 + path)) = N Ft P exp(-path) for n0 = -ln(N P).
    for (IrradianceEntry& e : P) {
      const std::size_t v = e.index / Ci;
      e.value *= plan.seed_factor(several && voxel_media[v] >= 0 ? voxel_media[v] : uniform_medium, int(e.index % Ci));
    }
  }
  float* seeds = ws.take<float>(WorkspaceSlot::Seeds, count * Ci);
  seeds_from_irradiance(P, count * Ci, seeds);
  std::vector<IrradianceEntry>().swap(P);
  r.times.inject_ms += ms_since(t);

  // 4. Shortest optical paths, per channel.
  t = Clock::now();
  float* paths = ws.take<float>(WorkspaceSlot::Paths, count * Ci);
  solve_shortest_paths(spec.dims, Ci, sigma, seeds, mask, spec.voxel_size, plan.paths, paths, interrupter,
                       &ws.path_scratch());
  r.times.solve_ms = ms_since(t);
  check_interrupt(interrupter, 0.9);

  // 5. Radiance (Eq. 1): L = Ft exp(-n), with Ft the exit transmittance. Light leaves through the
  //    surface in every direction, so Ft is the hemispherical average 1 - F_dr(eta) of the voxel's
  //    medium (docs/model.md).
  t = Clock::now();
  float* volume = sigma;  // same size, no longer needed: no fresh pages
  if (!several) {
    emit_radiance(paths, count * Ci, diffuse_transmittance(eta), volume);
  } else {
    emit_radiance(paths, count * Ci, 1.0, volume);
    std::vector<double> ft(media.size());
    for (std::size_t m = 0; m < media.size(); ++m) ft[m] = diffuse_transmittance(media[m].ior);
    for (std::size_t v = 0; v < count; ++v) {
      double f = ft[voxel_media[v] >= 0 ? voxel_media[v] : 0];
      for (int c = 0; c < Ci; ++c) {
        float L = static_cast<float>(volume[v * Ci + c] * f);
        volume[v * Ci + c] = L < 1.17549435e-38f ? 0.f : L;  // never a denormal
      }
    }
  }
  r.times.radiance_ms = ms_since(t);

  // 6. Sample at the points, drawing only on medium voxels.
  t = Clock::now();
  r.point_radiance.resize(num_points * C);
  if (Ci == C) {
    sample_points(spec, C, volume, mask, points, num_points, r.point_radiance.data());
  } else {
    std::vector<float> one(num_points);
    sample_points(spec, 1, volume, mask, points, num_points, one.data());
    for (std::size_t q = 0; q < num_points; ++q)
      for (int c = 0; c < C; ++c) r.point_radiance[q * C + c] = one[q];
  }
  r.times.sample_ms = ms_since(t);
  check_interrupt(interrupter, 1.0);

  if (params.return_volume) {
    // Copied out: the workspace keeps its buffers for the next frame.
    r.volume = widen_channels(std::vector<float>(volume, volume + count * Ci), count, Ci, C);
    r.paths = widen_channels(std::vector<float>(paths, paths + count * Ci), count, Ci, C);
    r.density = std::move(density);
    r.density_channels = medium ? density_field.channels : 0;
  }
  ws.end(params.voxelize.memory_budget);
  r.times.total_ms = ms_since(t_total);
  return r;
}

}  // namespace cpu

}  // namespace lucent
