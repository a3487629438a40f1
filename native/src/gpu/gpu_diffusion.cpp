// gpu::solve_diffusion: the multigrid V-cycles of multigrid.cpp as compute dispatches on the GL
// thread, channel after channel. The level coefficients come from the host (diffusion_operator,
// mg::build_hierarchy), so both backends solve exactly the same discrete system.
#include "lucent/gpu_diffusion.h"
#include "lucent/plan.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "gl_worker.h"
#include "lucent/diffusion_media.h"
#include "lucent/gpu.h"
#include "lucent/medium.h"
#include "lucent/medium_source.h"
#include "lucent/rsm.h"
#include "lucent/rsm_views.h"

namespace lucent::gpu {
namespace {

using detail::Buffer;
using shared::DiffusionLevelParams;

// One level's buffers on the GPU.
struct GpuLevel {
  glm::ivec3 n;
  std::size_t count;
  Buffer diag, inv, cx, cy, cz, x, b, r;
  explicit GpuLevel(const mg::Level& L)
      : n(L.n),
        count(L.count()),
        diag(count * 4, L.diag.data()),
        inv(count * 4, L.inv.data()),
        cx(count * 4, L.cx.data()),
        cy(count * 4, L.cy.data()),
        cz(count * 4, L.cz.data()),
        x(count * 4),
        b(count * 4),
        r(count * 4) {}
};

void clear(const Buffer& buf) {
  const float zero = 0.f;
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, buf.id);
  glClearBufferData(GL_SHADER_STORAGE_BUFFER, GL_R32F, GL_RED, GL_FLOAT, &zero);
}

class Runner {
 public:
  Runner(detail::GlContext& gl, std::vector<GpuLevel>& levels)
      : gl_(gl),
        levels_(levels),
        smooth_(gl.program("diffusion_smooth.comp")),
        residual_(gl.program("diffusion_residual.comp")),
        restrict_(gl.program("diffusion_restrict.comp")),
        prolong_(gl.program("diffusion_prolong.comp")),
        norm_(gl.program("diffusion_norm.comp")) {}

  void smooth(std::size_t l, int colour) {
    GpuLevel& L = levels_[l];
    glUseProgram(smooth_);
    params(l, colour);
    L.x.bind_storage(LUCENT_BIND_DF_X);
    L.b.bind_storage(LUCENT_BIND_DF_B);
    L.inv.bind_storage(LUCENT_BIND_DF_INV);
    L.cx.bind_storage(LUCENT_BIND_DF_CX);
    L.cy.bind_storage(LUCENT_BIND_DF_CY);
    L.cz.bind_storage(LUCENT_BIND_DF_CZ);
    detail::dispatch_linear(L.count);
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  }
  void residual(std::size_t l) {
    GpuLevel& L = levels_[l];
    glUseProgram(residual_);
    params(l, 0);
    L.x.bind_storage(LUCENT_BIND_DF_X);
    L.b.bind_storage(LUCENT_BIND_DF_B);
    L.diag.bind_storage(LUCENT_BIND_DF_DIAG);
    L.cx.bind_storage(LUCENT_BIND_DF_CX);
    L.cy.bind_storage(LUCENT_BIND_DF_CY);
    L.cz.bind_storage(LUCENT_BIND_DF_CZ);
    L.r.bind_storage(LUCENT_BIND_DF_R);
    detail::dispatch_linear(L.count);
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  }
  void restrict_to(std::size_t l) {  // residual of l -> rhs of l + 1
    glUseProgram(restrict_);
    params(l, 0);
    levels_[l].r.bind_storage(LUCENT_BIND_DF_R);
    levels_[l + 1].inv.bind_storage(LUCENT_BIND_DF_INV);
    levels_[l + 1].b.bind_storage(LUCENT_BIND_DF_COARSE);
    detail::dispatch_linear(levels_[l + 1].count);
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  }
  void prolong_from(std::size_t l) {  // x of l += P x of l + 1
    glUseProgram(prolong_);
    params(l, 0);
    levels_[l].x.bind_storage(LUCENT_BIND_DF_X);
    levels_[l].inv.bind_storage(LUCENT_BIND_DF_INV);
    levels_[l + 1].x.bind_storage(LUCENT_BIND_DF_COARSE);
    detail::dispatch_linear(levels_[l].count);
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  }
  // ||v||_2 of level 0's buffer v (bound as the residual), partial sums added on the host.
  double norm(const Buffer& v) {
    const std::size_t count = levels_[0].count;
    const std::size_t groups = (count + LUCENT_LINEAR_GROUP - 1) / LUCENT_LINEAR_GROUP;
    if (partial_.bytes < groups * 4) partial_ = Buffer(groups * 4);
    glUseProgram(norm_);
    params(0, 0);
    v.bind_storage(LUCENT_BIND_DF_R);
    partial_.bind_storage(LUCENT_BIND_DF_PARTIAL);
    detail::dispatch_linear(count);
    glMemoryBarrier(GL_ALL_BARRIER_BITS);
    std::vector<float> host(groups);
    partial_.download(host.data(), groups * 4);
    double s = 0;
    for (float x : host) s += x;
    return std::sqrt(s);
  }
  // One V-cycle on (b, x) of level 0 from its current x: the same sequence as mg::v_cycle applied
  // to the error equation (identical in exact arithmetic).
  void v_cycle(int sweeps, int coarse_sweeps) {
    const std::size_t nl = levels_.size();
    for (std::size_t l = 0; l < nl; ++l) {
      if (l > 0) clear(levels_[l].x);
      if (l + 1 == nl) {
        for (int s = 0; s < coarse_sweeps; ++s) smooth(l, 0), smooth(l, 1);
        for (int s = 0; s < coarse_sweeps; ++s) smooth(l, 1), smooth(l, 0);
        break;
      }
      for (int s = 0; s < sweeps; ++s) smooth(l, 0), smooth(l, 1);
      residual(l);
      restrict_to(l);
    }
    for (std::size_t l = nl - 1; l-- > 0;) {
      prolong_from(l);
      for (int s = 0; s < sweeps; ++s) smooth(l, 1), smooth(l, 0);
    }
  }

 private:
  void params(std::size_t l, int colour) {
    DiffusionLevelParams p{};
    const GpuLevel& L = levels_[l];
    p.nx = L.n.x;
    p.ny = L.n.y;
    p.nz = L.n.z;
    p.colour = colour;
    p.count = static_cast<std::uint32_t>(L.count);
    if (l + 1 < levels_.size()) {
      const GpuLevel& c = levels_[l + 1];
      p.cnx = c.n.x;
      p.cny = c.n.y;
      p.cnz = c.n.z;
      p.coarse_count = static_cast<std::uint32_t>(c.count);
    }
    detail::set_params(ubo_, p);
  }

  detail::GlContext& gl_;
  std::vector<GpuLevel>& levels_;
  GLuint smooth_, residual_, restrict_, prolong_, norm_;
  Buffer ubo_, partial_;
};

}  // namespace

DiffusionStats solve_diffusion(const DiffusionMedium& m, const float* q, float* phi, bool warm_start,
                               const DiffusionParams& params, Interrupter* interrupter) {
  validate_diffusion_medium(m);
  if (!q || !phi) throw InvalidArgument("diffusion: q and phi are required");
  if (!(params.tolerance > 0) || params.max_iterations < 0 || params.sweeps < 1 || params.coarse_sweeps < 1)
    throw InvalidArgument("diffusion: bad solver parameters");
  const GridSpec& s = m.spec;
  const int C = m.channels;
  const std::size_t n = s.count();
  if (double(s.dims.x + 2) * (s.dims.y + 2) * (s.dims.z + 2) >= 2147483647.0)
    throw BudgetExceeded("grid too large for the gpu backend: over 2^31 voxels");
  for (std::size_t i = 0; i < n * C; ++i) {
    if (!std::isfinite(q[i])) throw InvalidArgument("diffusion: q[" + std::to_string(i) + "] is NaN or infinite");
    if (warm_start && !std::isfinite(phi[i]))
      throw InvalidArgument("diffusion: warm-start phi[" + std::to_string(i) + "] is NaN or infinite");
  }
  const double h2 = s.voxel_size * s.voxel_size;
  DiffusionStats stats;
  std::vector<mg::Level> levels(1);
  for (int c = 0; c < C; ++c) {
    diffusion_operator(m, c, levels[0]);
    mg::build_hierarchy(levels);
    const mg::Level& L0 = levels[0];
    // Right-hand side and start, padded as the level (the CPU's pack).
    std::vector<float> b(L0.count(), 0.f), x(L0.count(), 0.f);
    for (int i = 0; i < s.dims.x; ++i)
      for (int j = 0; j < s.dims.y; ++j)
        for (int k = 0; k < s.dims.z; ++k) {
          const std::size_t u = L0.index(i, j, k), v = s.index(i, j, k) * C + c;
          if (!(L0.diag[u] > 0.f)) continue;
          b[u] = static_cast<float>(q[v] * h2);
          if (warm_start) x[u] = phi[v];
        }
    int iterations = 0;
    double rel = 0;
    bool done = false;
    detail::GlWorker::instance().run(
        [&](detail::GlContext& gl, detail::JobState& state) {
          if (L0.count() * 4 > static_cast<std::size_t>(gl.limits().max_ssbo_block_bytes))
            throw BudgetExceeded("gpu: a diffusion level exceeds GL_MAX_SHADER_STORAGE_BLOCK_SIZE");
          std::vector<GpuLevel> gl_levels;
          gl_levels.reserve(levels.size());
          for (const mg::Level& L : levels) gl_levels.emplace_back(L);
          gl_levels[0].b.upload(b.data(), b.size() * 4);
          gl_levels[0].x.upload(x.data(), x.size() * 4);
          Runner run(gl, gl_levels);
          const double bnorm = run.norm(gl_levels[0].b);
          run.residual(0);
          double rnorm = run.norm(gl_levels[0].r);
          done = rnorm <= params.tolerance * bnorm;
          while (!done && iterations < params.max_iterations) {
            state.check();
            run.v_cycle(params.sweeps, params.coarse_sweeps);
            ++iterations;
            run.residual(0);
            rnorm = run.norm(gl_levels[0].r);
            done = rnorm <= params.tolerance * bnorm;
            state.progress.store((c + double(iterations) / std::max(1, params.max_iterations)) / C,
                                 std::memory_order_relaxed);
          }
          rel = bnorm > 0 ? rnorm / bnorm : 0.0;
          gl_levels[0].x.download(x.data(), x.size() * 4);
          gl.check_gl("diffusion");
        },
        interrupter);
    for (int i = 0; i < s.dims.x; ++i)
      for (int j = 0; j < s.dims.y; ++j)
        for (int k = 0; k < s.dims.z; ++k) {
          const std::size_t u = L0.index(i, j, k);
          phi[s.index(i, j, k) * C + c] = L0.diag[u] > 0.f ? x[u] : 0.f;
        }
    stats.iterations = std::max(stats.iterations, iterations);
    stats.residual = std::max(stats.residual, rel);
    stats.converged = stats.converged && done;
  }
  return stats;
}

void diffusion_sources(const MeshView& mesh, const std::vector<Light>& lights, const DiffusionMedium& m, int rsm_factor,
                       const float* triangle_eta, float* q, Interrupter* interrupter) {
  validate_mesh(mesh);
  for (const Light& l : lights) validate_light(l);
  validate_diffusion_medium(m);
  if (rsm_factor < 1 || rsm_factor > 16) throw InvalidArgument("rsm factor N must be in [1, 16]");
  if (m.channels != 1 && m.channels != 3) throw InvalidArgument("gpu diffusion_sources: channels must be 1 or 3");
  if (!q) throw InvalidArgument("gpu diffusion_sources: q is null");
  const GridSpec& spec = m.spec;
  const int C = m.channels;
  const std::size_t count = spec.count();
  if (double(count) * (C + 1) >= 2147483647.0 / 2) throw BudgetExceeded("grid too large for the gpu backend");
  std::vector<std::vector<detail::RsmView>> views;
  for (const Light& l : lights) views.push_back(rsm_views(l, spec, rsm_factor, RsmParams().max_texels));
  // rsm_inject's scale bounds the sum of the texels landing in one voxel; trilinear deposits spread
  // a texel over up to eight voxels, so one voxel can collect from several landing voxels' texels:
  // 2^6 of headroom (the sum of the weights any voxel can collect is at most 27).
  const double S = detail::fixed_point_scale(views, spec, rsm_factor) / 64.0;
  // sigma_t' floored as diffusion_coefficient does (diffusion.h) over the entry depth, so that the
  // shader's 1 / sigma is diffusion_sources' depth; then the IORs if per voxel.
  const double floor_st = 1e-3 / spec.voxel_size;
  std::vector<float> sigma(count * C + (m.eta ? count : 0), 0.f);
  for (std::size_t v = 0; v < count; ++v) {
    if (!m.mask[v]) continue;
    const double depth = m.entry_depth ? double(m.entry_depth[v]) : m.entry_depth_uniform;
    for (int c = 0; c < C; ++c)
      sigma[v * C + c] =
          static_cast<float>(std::max(double(m.sigma_a[v * C + c]) + m.sigma_s[v * C + c], floor_st) / depth);
    if (m.eta) sigma[count * C + v] = m.eta[v];
  }
  std::vector<std::uint32_t> lo(count * C), hi(count * C);
  detail::GlWorker::instance().run(
      [&](detail::GlContext& gl, detail::JobState& state) {
        if (sigma.size() * 4 > static_cast<std::size_t>(gl.limits().max_ssbo_block_bytes))
          throw BudgetExceeded("gpu: the diffusion sources exceed GL_MAX_SHADER_STORAGE_BLOCK_SIZE");
        detail::MeshBuffers mb = detail::upload_mesh(mesh);
        detail::VoxelBits bits;
        detail::upload_bits(m.mask, spec, bits);
        std::unique_ptr<detail::Buffer> te;
        if (triangle_eta) te = std::make_unique<detail::Buffer>(std::size_t(mesh.num_triangles) * 4, triangle_eta);
        detail::Buffer sig(sigma.size() * 4, sigma.data());
        detail::Accum accum(count * C);
        for (auto& v : views)
          detail::inject_views_gl(gl, state, mb, bits, spec, v, rsm_factor, m.eta_uniform, te.get(), C, S, accum,
                                  nullptr, &sig, m.eta != nullptr);
        accum.lo.download(lo.data(), lo.size() * 4);
        accum.hi.download(hi.data(), hi.size() * 4);
        gl.check_gl("diffusion_sources");
      },
      interrupter);
  // The accumulator holds power / voxel_size^2 times S: q = that * h^2 / h^3.
  const double to_q = 1.0 / (S * spec.voxel_size);
  for (std::size_t i = 0; i < count * C; ++i) {
    const double fixed = std::ldexp(double(hi[i]), 32) + double(lo[i]);
    if (fixed > 0) q[i] += static_cast<float>(fixed * to_q);
  }
}

DiffusionStats diffusion_stage(const DiffusionStageInput& in, const DiffusionParams& params, float* phi,
                               bool warm_start, float* radiance, Interrupter* interrupter, DiffusionStageTimes* times) {
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); };
  if (!phi || !radiance) throw InvalidArgument("diffusion_stage: missing input");
  const std::size_t count = in.spec.count();
  const int C = in.channels;
  DiffusionStageTimes t_local;
  DiffusionStageTimes& T = times ? *times : t_local;
  auto t = Clock::now();
  const StageMedium sm = lucent::stage_medium(in);
  const DiffusionMedium& m = sm.medium;
  T.medium_ms += since(t);
  t = Clock::now();
  std::vector<float> q(count * C, 0.f);
  gpu::diffusion_sources(*in.mesh, *in.lights, m, in.rsm_factor, lucent::stage_entry_eta(in), q.data(), interrupter);
  T.sources_ms += since(t);  // RSMs included
  t = Clock::now();
  const DiffusionStats stats = gpu::solve_diffusion(m, q.data(), phi, warm_start, params, interrupter);
  T.solve_ms += since(t);
  t = Clock::now();
  lucent::diffusion_radiance(m, phi, radiance);
  T.radiance_ms += since(t);
  return stats;
}

BakeResult bake_diffusion(const BakePlan& plan, const std::vector<Light>& lights, const std::int32_t* triangle_media,
                          const MediumSource* medium, const float* points, std::size_t num_points,
                          const BakeParams& params, Interrupter* interrupter) {
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); };
  const auto t_total = Clock::now();
  gpu::device_info();  // fail fast (BackendUnavailable)
  const MeshView& mesh = plan.mesh;
  const int C = plan.channels, Ci = plan.solve_channels;
  BakeResult r;
  r.channels = C;
  auto t = Clock::now();
  r.grid = gpu::voxelize_on(mesh, plan.spec, params.voxelize.inside, interrupter);
  r.times.voxelize_ms = since(t);
  const GridSpec& spec = r.grid.spec;
  const std::size_t count = spec.count();
  t = Clock::now();
  std::vector<std::uint8_t> mask(count);
  for (std::size_t v = 0; v < count; ++v) mask[v] = (r.grid.solid[v] | r.grid.surface[v]) ? 1 : 0;
  std::vector<std::int32_t> voxel_media;
  if (plan.several)
    voxel_media = assign_media(mesh, triangle_media, int(plan.media.size()), spec, mask.data(), interrupter);
  std::vector<float> density;
  DensityField density_field;
  if (medium) {
    density = evaluate_density(mesh, *medium, spec, mask.data(), interrupter);
    density_field = {spec, density_channels(*medium), density.data()};
  }
  std::vector<float> triangle_eta;
  if (plan.several) {
    triangle_eta.resize(mesh.num_triangles);
    for (std::int64_t f = 0; f < mesh.num_triangles; ++f) triangle_eta[f] = plan.media[triangle_media[f]].ior;
  }
  r.times.medium_ms = since(t);
  const std::vector<Medium> one = {plan.media[plan.uniform_medium]};
  DiffusionStageInput in;
  in.mesh = &mesh;
  in.lights = &lights;
  in.media = plan.several ? &plan.media : &one;
  in.voxel_media = plan.several ? voxel_media.data() : nullptr;
  in.triangle_eta = plan.several ? triangle_eta.data() : nullptr;
  in.density = medium ? &density_field : nullptr;
  in.spec = spec;
  in.mask = mask.data();
  in.channels = Ci;
  DiffusionParams dp;
  bake_stage_settings(params, in, dp);
  DiffusionStageTimes dt;
  std::vector<float> phi(count * Ci, 0.f), volume(count * Ci);
  gpu::diffusion_stage(in, dp, phi.data(), false, volume.data(), interrupter, &dt);
  r.times.medium_ms += dt.medium_ms;
  r.times.inject_ms = dt.sources_ms;  // the GPU's RSMs are part of its sources job
  r.times.solve_ms = dt.solve_ms;
  r.times.radiance_ms = dt.radiance_ms;
  t = Clock::now();
  r.point_radiance.assign(num_points * C, 0.f);
  if (num_points) {
    if (Ci == C) {
      gpu::sample_points(spec, C, volume.data(), mask.data(), points, num_points, r.point_radiance.data());
    } else {
      std::vector<float> single(num_points);
      gpu::sample_points(spec, 1, volume.data(), mask.data(), points, num_points, single.data());
      for (std::size_t q = 0; q < num_points; ++q)
        for (int c = 0; c < C; ++c) r.point_radiance[q * C + c] = single[q];
    }
  }
  r.times.sample_ms = since(t);
  check_interrupt(interrupter, 1.0);
  if (params.return_volume) {
    r.volume = widen_channels(std::move(volume), count, Ci, C);
    r.paths = widen_channels(std::move(phi), count, Ci, C);
    r.density = std::move(density);
    r.density_channels = medium ? density_field.channels : 0;
  }
  r.times.total_ms = since(t_total);
  return r;
}

}  // namespace lucent::gpu
