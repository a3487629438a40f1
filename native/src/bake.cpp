// One frame of the pipeline of Ozawa et al. 2016: voxelize, medium, RSM per light, seed (Eqs. 2-3),
// shortest optical paths, emit (Eq. 1), sample at the points. Every stage is timed.
#include "lucent/bake.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "lucent/errors.h"
#include "lucent/fresnel.h"
#include "lucent/medium.h"
#include "lucent/medium_source.h"
#include "lucent/model.h"
#include "lucent/radiance.h"
#include "lucent/rsm.h"
#include "lucent/shortest_paths.h"

namespace lucent {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// Sets the OpenMP thread count of the calling thread for the call and restores it on the way out,
// exceptions included (so params.threads never leaks into the caller's later parallel work).
class ThreadScope {
 public:
  explicit ThreadScope(int threads) : previous_(omp_get_max_threads()) {
    if (threads > 0) omp_set_num_threads(threads);
  }
  ~ThreadScope() { omp_set_num_threads(previous_); }
  ThreadScope(const ThreadScope&) = delete;
  ThreadScope& operator=(const ThreadScope&) = delete;

 private:
  int previous_;
};

// The graph the solver sees under a model: the per-voxel extinction that weights each edge
// (shortest_paths charges |offset| * voxel_size * (sigma_a + sigma_b) / 2 per step) and the exit
// transmittance of Eq. 1. This is the one place a model changes the edge costs.
//   Paper: Eqs. 1-3 verbatim, sigma = the medium's sigma_t.
//   Calibrated: sigma was built from calibrated_edge_media (model.h), the fitted per-channel edge
//   extinction; its normalization scales the seed irradiance P below.
void edge_sigma_for_model(Model model, std::vector<float>& sigma) {
  switch (model) {
    case Model::Paper:
    case Model::Calibrated:
      (void)sigma;  // edge cost = length * sigma, unchanged here
      return;
  }
  throw InvalidArgument("unknown model");
}

}  // namespace

std::vector<Medium> prepare_bake(const MeshView& mesh, const std::vector<Light>& lights,
                                 const std::vector<Medium>& media_in, const std::int32_t* triangle_media,
                                 const MediumSource* medium, const float* points, std::size_t num_points,
                                 const BakeParams& params) {
  const BakeParams& p = params;
  if (p.rsm_factor < 1 || p.rsm_factor > 16) throw InvalidArgument("rsm_factor must be in [1, 16]");
  if (p.connectivity != 6 && p.connectivity != 18 && p.connectivity != 26)
    throw InvalidArgument("connectivity must be 6, 18 or 26");
  if (std::isnan(p.cutoff) || p.cutoff < 0) throw InvalidArgument("cutoff must be >= 0 (inf disables it)");
  if (p.channels != 1 && p.channels != 3) throw InvalidArgument("channels must be 1 or 3");
  if (p.threads < 0) throw InvalidArgument("threads must be >= 0 (0: OpenMP default)");
  // Model::Calibrated (model.h): the solver sees each medium with sigma_t replaced by the fitted
  // per-channel edge extinction (albedo, g, ior kept); everything below is model-agnostic.
  for (std::size_t i = 0; i < media_in.size(); ++i) validate_medium(media_in[i], i);
  const CalibratedParams calibrated = fitted_calibrated_params();
  const std::vector<Medium> media =
      params.model == Model::Calibrated ? calibrated_edge_media(media_in, calibrated) : media_in;
  for (const Light& l : lights) validate_light(l);
  if (media.empty()) throw InvalidArgument("bake needs at least one medium");
  if (media.size() > 65536) throw InvalidArgument("bake takes at most 65536 media");
  for (std::size_t i = 0; i < media.size(); ++i) validate_medium(media[i], i);
  if (medium) validate_medium_source(mesh, *medium);
  if (num_points && !points) throw InvalidArgument("points is null");
  for (std::size_t i = 0; i < 3 * num_points; ++i)
    if (!std::isfinite(points[i])) throw InvalidArgument("point " + std::to_string(i / 3) + " is NaN or infinite");
  validate_mesh(mesh);
  if (triangle_media)
    for (std::int64_t f = 0; f < mesh.num_triangles; ++f)
      if (triangle_media[f] < 0 || triangle_media[f] >= static_cast<std::int32_t>(media.size()))
        throw InvalidArgument("triangle_media[" + std::to_string(f) + "] is outside the media list");

  return media;
}

bool channels_are_one_problem(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                              const std::int32_t* triangle_media, const MediumSource* medium,
                              const BakeParams& params) {
  bool grey = !medium || density_channels(*medium) == 1;
  for (const Light& l : lights) grey = grey && l.color.x == l.color.y && l.color.x == l.color.z;
  // (the calibrated normalization depends on the albedo, so there the albedo must be grey too)
  auto grey_medium = [&](const Medium& m) {
    return m.sigma_t[0] == m.sigma_t[1] && m.sigma_t[0] == m.sigma_t[2] &&
           (params.model != Model::Calibrated || (m.albedo[0] == m.albedo[1] && m.albedo[0] == m.albedo[2]));
  };
  if (triangle_media) {
    for (std::int64_t f = 0; f < mesh.num_triangles && grey; ++f) grey = grey_medium(media[triangle_media[f]]);
  } else {
    grey = grey && grey_medium(media[0]);
  }
  return grey;
}

namespace cpu {

BakeResult bake(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media_in,
                const std::int32_t* triangle_media, const MediumSource* medium, const float* points,
                std::size_t num_points, const BakeParams& params, Interrupter* interrupter) {
  const auto t_total = Clock::now();
  const std::vector<Medium> media =
      prepare_bake(mesh, lights, media_in, triangle_media, medium, points, num_points, params);
  ThreadScope threads(params.threads);
  const int C = params.channels;
  BakeResult r;
  r.channels = C;

  // Compute only what the scene needs: when every medium in use, the density and every light are
  // grey, the three channels are one problem. The whole pipeline then runs on one channel (a third
  // of the memory traffic and one solve) and the result is copied to three at the end.
  const bool grey = C == 3 && channels_are_one_problem(mesh, lights, media, triangle_media, medium, params);
  const int Ci = grey ? 1 : C;  // channels computed internally

  // Memory check before anything big: per voxel the two flags and the mask, a medium id, sigma,
  // seeds, paths and radiance (float, per channel) and the irradiance sum (double, per channel).
  {
    GridSpec spec = fit_grid(mesh, params.voxelize);
    double bytes = double(spec.count()) * (3 + 4 + Ci * (4.0 * 4 + 8) + (params.return_volume ? 8.0 * C : 0.0));
    if (bytes > double(params.voxelize.memory_budget))
      throw BudgetExceeded("the bake needs about " + std::to_string(static_cast<long long>(bytes / (1 << 20))) +
                           " MiB for a " + std::to_string(spec.dims.x) + "x" + std::to_string(spec.dims.y) + "x" +
                           std::to_string(spec.dims.z) + " grid, over the memory budget; lower the resolution");
  }

  // 1. Voxelize.
  auto t = Clock::now();
  r.grid = voxelize(mesh, params.voxelize, interrupter);
  r.times.voxelize_ms = ms_since(t);
  const GridSpec& spec = r.grid.spec;
  const std::size_t count = spec.count();
  check_interrupt(interrupter, 0.2);

  // 2. Medium: the bake's medium is solid | surface (a voxel the surface passes through is part of
  //    the object even when its centre is just outside), with sigma per voxel and channel.
  t = Clock::now();
  std::vector<std::uint8_t> mask(count);
  for (std::size_t v = 0; v < count; ++v) mask[v] = (r.grid.solid[v] | r.grid.surface[v]) ? 1 : 0;
  bool several = false;
  if (triangle_media)
    for (std::int64_t f = 1; f < mesh.num_triangles && !several; ++f) several = triangle_media[f] != triangle_media[0];
  std::vector<std::int32_t> voxel_media;
  int uniform_medium = triangle_media ? triangle_media[0] : 0;
  if (several) voxel_media = assign_media(mesh, triangle_media, int(media.size()), spec, mask.data(), interrupter);
  DensityField density_field;
  std::vector<float> density;
  if (medium) {
    density = evaluate_density(mesh, *medium, spec, mask.data(), interrupter);
    density_field = {spec, density_channels(*medium), density.data()};
  }
  const DensityField* density_ptr = medium ? &density_field : nullptr;
  std::vector<float> sigma(count * Ci);
  if (several) {
    build_sigma(media, voxel_media.data(), density_ptr, spec, mask.data(), Ci, sigma.data());
  } else {
    std::vector<Medium> one{media[uniform_medium]};
    build_sigma(one, nullptr, density_ptr, spec, mask.data(), Ci, sigma.data());
  }
  edge_sigma_for_model(params.model, sigma);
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
  for (std::size_t li = 0; li < lights.size(); ++li) {
    t = Clock::now();
    std::vector<RsmTexel> texels = render_rsm(mesh, lights[li], spec, rp, interrupter);
    r.times.rsm_ms += ms_since(t);
    t = Clock::now();
    collect_irradiance(texels, spec, mask.data(), params.rsm_factor, eta, several ? triangle_eta.data() : nullptr,
                       triangle_eta.size(), Ci, P);
    r.times.inject_ms += ms_since(t);
    check_interrupt(interrupter, 0.3 + 0.2 * double(li + 1) / lights.size());
  }
  t = Clock::now();
  reduce_irradiance(P);
  if (params.model == Model::Calibrated) {
    // The calibrated radiometric normalization N (model.h) of each voxel's medium scales its seed
    // irradiance: L = Ft exp(-(n0 + path)) = N Ft P exp(-path) for n0 = -ln(N P).
    std::vector<std::array<double, 3>> norm(media.size());
    const CalibratedParams calibrated = fitted_calibrated_params();
    for (std::size_t m = 0; m < media.size(); ++m) norm[m] = calibrated_normalization(media[m], calibrated);
    for (IrradianceEntry& e : P) {
      const std::size_t v = e.index / Ci;
      const auto& n = norm[several && voxel_media[v] >= 0 ? voxel_media[v] : uniform_medium];
      if (Ci == 3) {
        e.value *= n[e.index % 3];
      } else {  // grey (equal channels) or luminance: Rec. 709 weights, as build_sigma
        e.value *= C == 1 ? 0.2126 * n[0] + 0.7152 * n[1] + 0.0722 * n[2] : n[0];
      }
    }
  }
  std::vector<float> seeds(count * Ci);
  seeds_from_irradiance(P, seeds.size(), seeds.data());
  std::vector<IrradianceEntry>().swap(P);
  r.times.inject_ms += ms_since(t);

  // 4. Shortest optical paths, per channel.
  t = Clock::now();
  PathParams pp;
  pp.connectivity = params.connectivity;
  pp.cutoff = params.cutoff;
  pp.threads = params.threads;
  std::vector<float> paths(count * Ci);
  shortest_paths(spec.dims, Ci, sigma.data(), seeds.data(), mask.data(), spec.voxel_size, pp, paths.data(),
                 interrupter);
  r.times.solve_ms = ms_since(t);
  check_interrupt(interrupter, 0.9);

  // 5. Radiance (Eq. 1): L = Ft exp(-n), with Ft the exit transmittance. Light leaves through the
  //    surface in every direction, so Ft is the hemispherical average 1 - F_dr(eta) of the voxel's
  //    medium (docs/model.md).
  t = Clock::now();
  std::vector<float> volume = std::move(sigma);  // same size, no longer needed: no fresh pages
  volume.resize(count * Ci);
  if (!several) {
    emit_radiance(paths.data(), paths.size(), diffuse_transmittance(eta), volume.data());
  } else {
    emit_radiance(paths.data(), paths.size(), 1.0, volume.data());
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
    sample_points(spec, C, volume.data(), mask.data(), points, num_points, r.point_radiance.data());
  } else {
    std::vector<float> one(num_points);
    sample_points(spec, 1, volume.data(), mask.data(), points, num_points, one.data());
    for (std::size_t q = 0; q < num_points; ++q)
      for (int c = 0; c < C; ++c) r.point_radiance[q * C + c] = one[q];
  }
  r.times.sample_ms = ms_since(t);
  check_interrupt(interrupter, 1.0);

  if (params.return_volume) {
    auto widen = [&](std::vector<float>& x) {
      if (Ci == C) return std::move(x);
      std::vector<float> w(count * C);
      for (std::size_t v = 0; v < count; ++v)
        for (int c = 0; c < C; ++c) w[v * C + c] = x[v];
      return w;
    };
    r.volume = widen(volume);
    r.paths = widen(paths);
    r.density = std::move(density);
    r.density_channels = medium ? density_field.channels : 0;
  }
  r.times.total_ms = ms_since(t_total);
  return r;
}

}  // namespace cpu

}  // namespace lucent
