#include "lucent/diffusion_stage.h"

#include <chrono>

#include "lucent/diffusion_media.h"
#include "lucent/errors.h"
#include "lucent/model.h"
#include "lucent/rsm.h"
#include "lucent/rsm_batch.h"

namespace lucent {
namespace {
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// n elements of v, its contents unspecified where it already had them; a buffer over four times
// the size is given back first, so a smaller grid does not keep a big one's memory.
void reuse(std::vector<float>& v, std::size_t n) {
  if (v.capacity() > 4 * n) std::vector<float>().swap(v);
  v.resize(n);
}
}  // namespace

void bake_stage_settings(const BakeParams& params, DiffusionStageInput& in, DiffusionParams& dp) {
  in.absorption_floor = fitted_calibrated_params().absorption_floor;
  in.index_matched = true;
  in.rsm_factor = params.rsm_factor;
  dp.threads = params.threads;
  dp.tolerance = 1e-3;
}

const float* stage_entry_eta(const DiffusionStageInput& in) { return in.index_matched ? nullptr : in.triangle_eta; }

StageMedium stage_medium(const DiffusionStageInput& in) {
  StageMedium s;
  stage_medium(in, s);
  return s;  // moved: the vectors keep their buffers, so the view stays valid
}

void stage_medium(const DiffusionStageInput& in, StageMedium& s) {
  if (!in.mesh || !in.lights || !in.media || !in.mask) throw InvalidArgument("diffusion_stage: missing input");
  const std::size_t count = in.spec.count();
  const int C = in.channels;
  s.medium = DiffusionMedium();
  reuse(s.sigma_a, count * C);  // diffusion_coefficients writes every element
  reuse(s.sigma_s, count * C);
  if (!in.index_matched)
    reuse(s.eta, count);
  else
    s.eta.clear();
  diffusion_coefficients(*in.media, in.voxel_media, in.density, in.spec, in.mask, C, in.absorption_floor,
                         s.sigma_a.data(), s.sigma_s.data(), in.index_matched ? nullptr : s.eta.data());
  DiffusionMedium& m = s.medium;
  m.spec = in.spec;
  m.channels = C;
  m.mask = in.mask;
  m.sigma_a = s.sigma_a.data();
  m.sigma_s = s.sigma_s.data();
  m.eta = in.voxel_media && !in.index_matched ? s.eta.data() : nullptr;  // one medium: one IOR
  m.eta_uniform = in.index_matched ? 1.0 : (*in.media)[0].ior;
  // Sources at Cycles' cosine-entry depth in media entered through a subsurface BSDF, at one mean
  // free path in volumes (Medium::diffuse_entry); the analytic tests' boundary keeps 1.
  auto depth_of = [&](const Medium& md) { return in.index_matched && md.diffuse_entry ? kCosineEntryDepth : 1.0; };
  const std::vector<Medium>& media = *in.media;
  bool uniform = true;
  for (const Medium& md : media) uniform = uniform && depth_of(md) == depth_of(media[0]);
  m.entry_depth_uniform = depth_of(media[0]);
  s.entry_depth.clear();
  if (!uniform && in.voxel_media) {
    s.entry_depth.assign(count, 1.f);
    for (std::size_t v = 0; v < count; ++v) {
      const std::int32_t id = in.voxel_media[v] >= 0 ? in.voxel_media[v] : 0;  // build_sigma's rule for -1
      if (in.mask[v] && std::size_t(id) < media.size()) s.entry_depth[v] = float(depth_of(media[id]));
    }
    m.entry_depth = s.entry_depth.data();
  }
}

DiffusionStats diffusion_stage(const DiffusionStageInput& in, const DiffusionParams& params, DiffusionSolver* solver,
                               float* phi, bool warm_start, float* radiance, Interrupter* interrupter,
                               DiffusionStageTimes* times, DiffusionStageScratch* scratch) {
  if (!phi || !radiance) throw InvalidArgument("diffusion_stage: missing input");
  const std::size_t count = in.spec.count();
  const int C = in.channels;
  DiffusionStageTimes t_local;
  DiffusionStageTimes& T = times ? *times : t_local;
  auto t = Clock::now();
  DiffusionStageScratch own;
  DiffusionStageScratch& kept = scratch ? *scratch : own;
  stage_medium(in, kept.medium);
  const DiffusionMedium& m = kept.medium.medium;
  T.medium_ms += ms_since(t);
  std::vector<float>& q = kept.sources;
  q.assign(count * C, 0.f);  // the sources add into it
  RsmParams rp;
  rp.factor = in.rsm_factor;
  rp.threads = params.threads;
  // Every light's map in one batch (rsm_batch.h: the texels render_rsm gives, light by light, in order),
  // its sources added as each light's texels arrive.
  t = Clock::now();
  double sources_ms = 0.0;
  const float* entry_eta = stage_entry_eta(in);
  const std::size_t num_eta = entry_eta ? std::size_t(in.mesh->num_triangles) : 0;
  render_rsm_batch(
      *in.mesh, *in.lights, in.spec, rp,
      [&](std::size_t, std::vector<RsmTexel>& texels) {
        const auto ts = Clock::now();
        diffusion_sources(texels, m, entry_eta, num_eta, q.data());
        sources_ms += ms_since(ts);
      },
      interrupter);
  T.rsm_ms += ms_since(t) - sources_ms;
  T.sources_ms += sources_ms;
  t = Clock::now();
  DiffusionSolver local;
  const DiffusionStats stats = (solver ? *solver : local).solve(m, q.data(), phi, warm_start, params, interrupter);
  T.solve_ms += ms_since(t);
  t = Clock::now();
  diffusion_radiance(m, phi, radiance);
  T.radiance_ms += ms_since(t);
  return stats;
}

}  // namespace lucent
