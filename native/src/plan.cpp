// The shared bake plan (see plan.h).
#include "lucent/plan.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "lucent/errors.h"
#include "lucent/medium_source.h"
#include "lucent/model.h"
#include "lucent/resources.h"
#include "lucent/voxelize.h"

namespace lucent {

namespace {

void check_params(const BakeParams& p) {
  using L = BakeLimits;
  if (p.voxelize.voxel_size == 0 &&
      (p.voxelize.resolution < L::kMinResolution || p.voxelize.resolution > L::kMaxResolution))
    throw InvalidArgument("resolution must be in [" + std::to_string(L::kMinResolution) + ", " +
                          std::to_string(L::kMaxResolution) + "], got " + std::to_string(p.voxelize.resolution));
  if (p.rsm_factor < L::kMinRsmFactor || p.rsm_factor > L::kMaxRsmFactor)
    throw InvalidArgument("rsm_factor must be in [1, 16], got " + std::to_string(p.rsm_factor));
  validate_connectivity(p.connectivity);
  if (std::isnan(p.cutoff) || p.cutoff < 0) throw InvalidArgument("cutoff must be >= 0 (inf disables it)");
  if (p.channels != L::kChannels[0] && p.channels != L::kChannels[1])
    throw InvalidArgument("channels must be 1 or 3, got " + std::to_string(p.channels));
  if (p.threads < 0) throw InvalidArgument("threads must be >= 0 (0: OpenMP default)");
}

}  // namespace

double BakePlan::seed_factor(int medium, int c) const {
  const std::array<double, 3>& n = normalization[medium];
  if (solve_channels == 3) return n[c];
  return channels == 1 ? 0.2126 * n[0] + 0.7152 * n[1] + 0.0722 * n[2] : n[0];
}

std::vector<Medium> solver_media(Model model, const std::vector<Medium>& media) {
  switch (model) {
    case Model::Paper: return media;
    case Model::Diffusion: return media;  // sigma_a and sigma_s' come from the media as given (diffusion_media.h)
    case Model::Calibrated: return calibrated_edge_media(media, fitted_calibrated_params());
  }
  throw InvalidArgument("unknown model");
}

std::vector<std::array<double, 3>> seed_normalization(Model model, const std::vector<Medium>& media) {
  std::vector<std::array<double, 3>> n(media.size(), std::array<double, 3>{1.0, 1.0, 1.0});
  if (model == Model::Calibrated) {
    const CalibratedParams calibrated = fitted_calibrated_params();
    for (std::size_t m = 0; m < media.size(); ++m) n[m] = calibrated_normalization(media[m], calibrated);
  }
  return n;
}

BakePlan plan_bake(const MeshView& mesh_in, const std::vector<Light>& lights, const std::vector<Medium>& media_in,
                   const std::int32_t* triangle_media, const MediumSource* medium, const float* points,
                   std::size_t num_points, const BakeParams& params) {
  check_params(params);
  for (const Light& l : lights) validate_light(l);
  if (media_in.empty()) throw InvalidArgument("bake needs at least one medium");
  if (media_in.size() > BakeLimits::kMaxMedia) throw InvalidArgument("bake takes at most 65536 media");
  for (std::size_t i = 0; i < media_in.size(); ++i) validate_medium(media_in[i], i);
  if (num_points && !points) throw InvalidArgument("points is null");
  for (std::size_t i = 0; i < 3 * num_points; ++i)
    if (!std::isfinite(points[i])) throw InvalidArgument("point " + std::to_string(i / 3) + " is NaN or infinite");
  // The mesh and its triangle indices: checked here, once; every stage after this trusts them.
  validate_mesh(mesh_in);
  BakePlan plan;
  plan.mesh = mesh_in;
  plan.mesh.validated = true;
  if (triangle_media)
    for (std::int64_t f = 0; f < plan.mesh.num_triangles; ++f)
      if (triangle_media[f] < 0 || triangle_media[f] >= static_cast<std::int32_t>(media_in.size()))
        throw InvalidArgument("triangle_media[" + std::to_string(f) + "] is outside the media list");
  if (medium) validate_medium_source(plan.mesh, *medium);

  plan.media = solver_media(params.model, media_in);
  for (std::size_t i = 0; i < plan.media.size(); ++i) validate_medium(plan.media[i], i);
  plan.normalization = seed_normalization(params.model, plan.media);
  if (triangle_media)
    for (std::int64_t f = 1; f < plan.mesh.num_triangles && !plan.several; ++f)
      plan.several = triangle_media[f] != triangle_media[0];
  plan.uniform_medium = triangle_media ? triangle_media[0] : 0;
  plan.channels = params.channels;
  const bool grey =
      params.channels == 3 && channels_are_one_problem(plan.mesh, lights, plan.media, triangle_media, medium, params);
  plan.solve_channels = grey ? 1 : params.channels;
  plan.paths.connectivity = params.connectivity;
  plan.paths.cutoff = params.cutoff;
  plan.paths.threads = params.threads;

  // The grid, and the memory check before anything big: per voxel the two flags and the mask, a
  // medium id, sigma, seeds, paths and radiance (float, per channel) and the irradiance sum
  // (double, per channel), plus the returned volumes.
  VoxelizeParams vp = params.voxelize;
  vp.max_resolution = BakeLimits::kMaxResolution;
  plan.spec = fit_grid(plan.mesh, vp);
  const int Ci = plan.solve_channels, C = plan.channels;
  const double density = medium ? 4.0 * density_channels(*medium) : 0.0;
  plan.bytes =
      double(plan.spec.count()) * (3 + 4 + Ci * (4.0 * 4 + 8) + density + (params.return_volume ? 8.0 * C : 0.0));
  // Diffusion (diffusion_stage.h) also keeps, per voxel: sigma_a, sigma_s', q and phi per channel
  // and one IOR (4 (4 Ci + 1)), a multigrid hierarchy per channel (five floats on the padded fine
  // grid, 8/7 of it with the coarse levels: about 23 Ci) and the solver's scratch (7 floats and 3
  // doubles: 52) for each channel solved at once (one per thread, up to Ci: DiffusionSolver).
  const int threads = params.threads > 0 ? clamp_threads(params.threads) : hardware_threads();
  const int at_once = std::max(1, std::min(Ci, threads));
  if (params.model == Model::Diffusion)
    plan.bytes += double(plan.spec.count()) * (4.0 * (4 * Ci + 1) + 23.0 * Ci + 52.0 * at_once);
  // The budget is never more than the machine has free (resources.h: one budget for everything).
  const std::size_t budget = effective_budget(params.voxelize.memory_budget);
  if (plan.bytes > double(budget))
    throw BudgetExceeded("the bake needs about " + std::to_string(static_cast<long long>(plan.bytes / (1 << 20))) +
                         " MiB for a " + std::to_string(plan.spec.dims.x) + "x" + std::to_string(plan.spec.dims.y) +
                         "x" + std::to_string(plan.spec.dims.z) + " grid, over the memory budget of " +
                         std::to_string(budget >> 20) +
                         " MiB (the smaller of the one asked for and the machine's available memory); lower the "
                         "resolution");
  return plan;
}

bool channels_are_one_problem(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                              const std::int32_t* triangle_media, const MediumSource* medium,
                              const BakeParams& params) {
  bool grey = !medium || density_channels(*medium) == 1;
  for (const Light& l : lights) grey = grey && l.color.x == l.color.y && l.color.x == l.color.z;
  auto grey_medium = [&](const Medium& m) {
    return m.sigma_t[0] == m.sigma_t[1] && m.sigma_t[0] == m.sigma_t[2] &&
           (params.model == Model::Paper || (m.albedo[0] == m.albedo[1] && m.albedo[0] == m.albedo[2]));
  };
  if (triangle_media) {
    for (std::int64_t f = 0; f < mesh.num_triangles && grey; ++f) grey = grey_medium(media[triangle_media[f]]);
  } else {
    grey = grey && grey_medium(media[0]);
  }
  return grey;
}

std::vector<float> widen_channels(std::vector<float>&& x, std::size_t count, int computed, int channels) {
  if (computed == channels) return std::move(x);
  std::vector<float> w(count * channels);
  for (std::size_t v = 0; v < count; ++v)
    for (int c = 0; c < channels; ++c) w[v * channels + c] = x[v];
  return w;
}

}  // namespace lucent
