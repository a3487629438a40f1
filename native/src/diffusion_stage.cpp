#include "lucent/diffusion_stage.h"

#include <chrono>

#include "lucent/diffusion_media.h"
#include "lucent/errors.h"
#include "lucent/rsm.h"

namespace lucent {
namespace {
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }
}  // namespace

DiffusionStats diffusion_stage(const DiffusionStageInput& in, const DiffusionParams& params, DiffusionSolver* solver,
                               float* phi, bool warm_start, float* radiance, Interrupter* interrupter,
                               DiffusionStageTimes* times) {
  if (!in.mesh || !in.lights || !in.media || !in.mask || !phi || !radiance)
    throw InvalidArgument("diffusion_stage: missing input");
  const std::size_t count = in.spec.count();
  const int C = in.channels;
  DiffusionStageTimes t_local;
  DiffusionStageTimes& T = times ? *times : t_local;
  auto t = Clock::now();
  std::vector<float> sigma_a(count * C), sigma_s(count * C), eta(count);
  diffusion_coefficients(*in.media, in.voxel_media, in.density, in.spec, in.mask, C, in.absorption_floor,
                         sigma_a.data(), sigma_s.data(), eta.data());
  DiffusionMedium m;
  m.spec = in.spec;
  m.channels = C;
  m.mask = in.mask;
  m.sigma_a = sigma_a.data();
  m.sigma_s = sigma_s.data();
  m.eta = in.voxel_media ? eta.data() : nullptr;  // one medium: one IOR
  m.eta_uniform = (*in.media)[0].ior;
  T.medium_ms += ms_since(t);
  std::vector<float> q(count * C, 0.f);
  RsmParams rp;
  rp.factor = in.rsm_factor;
  rp.threads = params.threads;
  for (const Light& light : *in.lights) {
    t = Clock::now();
    const std::vector<RsmTexel> texels = render_rsm(*in.mesh, light, in.spec, rp, interrupter);
    T.rsm_ms += ms_since(t);
    t = Clock::now();
    diffusion_sources(texels, m, in.triangle_eta, in.triangle_eta ? std::size_t(in.mesh->num_triangles) : 0, q.data());
    T.sources_ms += ms_since(t);
  }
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
