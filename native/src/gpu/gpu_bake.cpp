// gpu::bake, gpu::emit_radiance, gpu::sample_points.
//
// Stages 1-3 (voxelize, medium, RSM + injection) call the same CPU core functions as lucent::bake,
// in the same order, so the seeds and sigma the GPU receives are bitwise the CPU's. Stages 4-6
// (solve, Eq. 1, sampling) run in one GL job: the path field and the radiance volume stay on the
// GPU between them and only the point values (and the volumes, if asked) come back.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "gl_worker.h"
#include "lucent/errors.h"
#include "lucent/fresnel.h"
#include "lucent/gpu.h"
#include "lucent/medium.h"
#include "lucent/radiance.h"
#include "lucent/rsm.h"

namespace lucent::gpu {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

void check_fits(detail::GlContext& gl, std::size_t bytes, const char* what) {
  if (bytes > static_cast<std::size_t>(gl.limits().max_ssbo_block_bytes))
    throw BudgetExceeded(std::string("gpu: the ") + what + " (" + std::to_string(bytes >> 20) +
                         " MiB) exceeds GL_MAX_SHADER_STORAGE_BLOCK_SIZE (" +
                         std::to_string(gl.limits().max_ssbo_block_bytes >> 20) + " MiB)");
}

GLuint groups(std::size_t n) { return static_cast<GLuint>((n + LUCENT_LINEAR_GROUP - 1) / LUCENT_LINEAR_GROUP); }

// Eq. 1 for one channel: dist -> channel `channel` of field (GL thread).
void emit_gl(detail::GlContext& gl, detail::Buffer& ubo, const detail::Buffer& dist, const detail::Buffer* ft_voxel,
             double ft, std::size_t count, int channels, int channel, const detail::Buffer& field) {
  shared::RadianceParams p{};
  p.count = static_cast<std::uint32_t>(count);
  p.channels = channels;
  p.channel = channel;
  p.ft_per_voxel = ft_voxel ? 1 : 0;
  p.ft = static_cast<float>(ft);
  glUseProgram(gl.program("radiance.comp"));
  set_params(ubo, p);
  dist.bind_storage(LUCENT_BIND_DIST);
  (ft_voxel ? *ft_voxel : dist).bind_storage(LUCENT_BIND_FT);  // bound either way; read only if per voxel
  field.bind_storage(LUCENT_BIND_FIELD);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  if (count) glDispatchCompute(groups(count), 1, 1);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl.check_gl("radiance");
}

// Sampling (GL thread): field (count*channels floats) at points into out (num_points*channels).
void sample_gl(detail::GlContext& gl, detail::Buffer& ubo, const GridSpec& spec, int channels,
               const detail::Buffer& field, const std::uint8_t* valid, const float* points, std::size_t num_points,
               float* out) {
  if (num_points == 0) return;
  const std::size_t count = spec.count();
  check_fits(gl, num_points * 3 * 4, "point list");
  check_fits(gl, num_points * channels * 4, "point output");
  std::vector<std::uint8_t> packed((count + 3) / 4 * 4, 0);
  std::memcpy(packed.data(), valid, count);
  for (std::size_t v = 0; v < count; ++v) packed[v] = packed[v] ? 1 : 0;
  detail::Buffer valid_buf(packed.size(), packed.data()), pts(num_points * 12, points),
      res(num_points * channels * 4);
  shared::SampleParams p{};
  p.nx = spec.dims.x;
  p.ny = spec.dims.y;
  p.nz = spec.dims.z;
  p.channels = channels;
  p.num_points = static_cast<std::uint32_t>(num_points);
  p.origin_x = static_cast<float>(spec.origin.x);
  p.origin_y = static_cast<float>(spec.origin.y);
  p.origin_z = static_cast<float>(spec.origin.z);
  p.voxel_size = static_cast<float>(spec.voxel_size);
  glUseProgram(gl.program("sample.comp"));
  set_params(ubo, p);
  field.bind_storage(LUCENT_BIND_FIELD);
  valid_buf.bind_storage(LUCENT_BIND_VALID);
  pts.bind_storage(LUCENT_BIND_POINTS);
  res.bind_storage(LUCENT_BIND_OUT);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  glDispatchCompute(groups(num_points), 1, 1);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  res.download(out, num_points * channels * 4);
  gl.check_gl("sample");
}

void check_spec(const GridSpec& spec, const char* where) {
  if (spec.dims.x < 1 || spec.dims.y < 1 || spec.dims.z < 1 || !(spec.voxel_size > 0) ||
      !std::isfinite(spec.voxel_size) || !std::isfinite(spec.origin.x) || !std::isfinite(spec.origin.y) ||
      !std::isfinite(spec.origin.z))
    throw InvalidArgument(std::string(where) + ": bad grid spec");
  if (double(spec.dims.x) * spec.dims.y * spec.dims.z >= 2147483647.0)
    throw BudgetExceeded(std::string(where) + ": grid too large for the gpu backend: over 2^31 voxels");
}

}  // namespace

void emit_radiance(const float* paths, std::size_t n, double ft, float* radiance) {
  if (!std::isfinite(ft) || ft < 0.0) throw InvalidArgument("emit_radiance: ft must be finite and >= 0");
  if (n >= (std::size_t(1) << 31)) throw BudgetExceeded("emit_radiance: over 2^31 values for the gpu backend");
  detail::GlWorker::instance().run(
      [&](detail::GlContext& gl, detail::JobState&) {
        check_fits(gl, n * 4, "path field");
        detail::Buffer ubo, dist(n * 4, paths), field(n * 4);
        emit_gl(gl, ubo, dist, nullptr, ft, n, 1, 0, field);
        if (n) field.download(radiance, n * 4);
        gl.check_gl("emit_radiance readback");
      },
      nullptr);
}

void sample_points(const GridSpec& spec, int channels, const float* field, const std::uint8_t* valid,
                   const float* points, std::size_t num_points, float* out) {
  check_spec(spec, "sample_points");
  if (channels < 1) throw InvalidArgument("sample_points: channels must be >= 1");
  if (!field || !valid || (num_points && (!points || !out))) throw InvalidArgument("sample_points: null array");
  detail::GlWorker::instance().run(
      [&](detail::GlContext& gl, detail::JobState&) {
        check_fits(gl, spec.count() * channels * 4, "field");
        detail::Buffer ubo, f(spec.count() * channels * 4, field);
        sample_gl(gl, ubo, spec, channels, f, valid, points, num_points, out);
      },
      nullptr);
}

BakeResult bake(const MeshView& mesh, const std::vector<Light>& lights, const std::vector<Medium>& media,
                const std::int32_t* triangle_media, const DensityField* density, const float* points,
                std::size_t num_points, const BakeParams& params, Interrupter* interrupter) {
  const auto t_total = Clock::now();
  // Validation as lucent::bake (bake.cpp); the checks it shares with the core run there again.
  if (params.rsm_factor < 1 || params.rsm_factor > 16) throw InvalidArgument("rsm_factor must be in [1, 16]");
  if (params.connectivity != 6 && params.connectivity != 18 && params.connectivity != 26)
    throw InvalidArgument("connectivity must be 6, 18 or 26");
  if (std::isnan(params.cutoff) || params.cutoff < 0) throw InvalidArgument("cutoff must be >= 0 (inf disables it)");
  if (params.channels != 1 && params.channels != 3) throw InvalidArgument("channels must be 1 or 3");
  if (params.threads < 0) throw InvalidArgument("threads must be >= 0 (0: OpenMP default)");
  if (params.model != Model::Paper)
    throw InvalidArgument("the gpu backend implements the paper model only; use backend='cpu' for 'calibrated'");
  for (const Light& l : lights) validate_light(l);
  if (media.empty()) throw InvalidArgument("bake needs at least one medium");
  if (media.size() > 65536) throw InvalidArgument("bake takes at most 65536 media");
  for (std::size_t i = 0; i < media.size(); ++i) validate_medium(media[i], i);
  if (density) validate_density(*density);
  if (num_points && !points) throw InvalidArgument("points is null");
  for (std::size_t i = 0; i < 3 * num_points; ++i)
    if (!std::isfinite(points[i])) throw InvalidArgument("point " + std::to_string(i / 3) + " is NaN or infinite");
  validate_mesh(mesh);
  if (triangle_media)
    for (std::int64_t f = 0; f < mesh.num_triangles; ++f)
      if (triangle_media[f] < 0 || triangle_media[f] >= static_cast<std::int32_t>(media.size()))
        throw InvalidArgument("triangle_media[" + std::to_string(f) + "] is outside the media list");
  gpu::device_info();  // fail fast (BackendUnavailable) before the CPU stages

  const int C = params.channels;
  BakeResult r;
  r.channels = C;
  {
    GridSpec spec = fit_grid(mesh, params.voxelize);
    double bytes = double(spec.count()) * (2 + 4 + C * (4.0 * 4 + 8));
    if (bytes > double(params.voxelize.memory_budget))
      throw BudgetExceeded("the bake needs about " + std::to_string(static_cast<long long>(bytes / (1 << 20))) +
                           " MiB for a " + std::to_string(spec.dims.x) + "x" + std::to_string(spec.dims.y) + "x" +
                           std::to_string(spec.dims.z) + " grid, over the memory budget; lower the resolution");
    check_spec(spec, "gpu bake");
  }

  // 1-3 on the CPU core, exactly as lucent::bake.
  auto t = Clock::now();
  r.grid = voxelize(mesh, params.voxelize, interrupter);
  r.times.voxelize_ms = ms_since(t);
  const GridSpec& spec = r.grid.spec;
  const std::size_t count = spec.count();
  check_interrupt(interrupter, 0.2);

  t = Clock::now();
  std::vector<std::uint8_t> mask(count);
  for (std::size_t v = 0; v < count; ++v) mask[v] = (r.grid.solid[v] | r.grid.surface[v]) ? 1 : 0;
  bool several = false;
  if (triangle_media)
    for (std::int64_t f = 1; f < mesh.num_triangles && !several; ++f) several = triangle_media[f] != triangle_media[0];
  std::vector<std::int32_t> voxel_media;
  const int uniform_medium = triangle_media ? triangle_media[0] : 0;
  if (several) voxel_media = assign_media(mesh, triangle_media, int(media.size()), spec, mask.data(), interrupter);
  std::vector<float> sigma(count * C);
  if (several) {
    build_sigma(media, voxel_media.data(), density, spec, mask.data(), C, sigma.data());
  } else {
    std::vector<Medium> one{media[uniform_medium]};
    build_sigma(one, nullptr, density, spec, mask.data(), C, sigma.data());
  }
  r.times.medium_ms = ms_since(t);
  check_interrupt(interrupter, 0.3);

  std::vector<float> triangle_eta;
  if (several) {
    triangle_eta.resize(mesh.num_triangles);
    for (std::int64_t f = 0; f < mesh.num_triangles; ++f) triangle_eta[f] = media[triangle_media[f]].ior;
  }
  const double eta = media[uniform_medium].ior;
  std::vector<double> P(count * C, 0.0);
  RsmParams rp;
  rp.factor = params.rsm_factor;
  rp.threads = params.threads;
  for (std::size_t li = 0; li < lights.size(); ++li) {
    t = Clock::now();
    std::vector<RsmTexel> texels = render_rsm(mesh, lights[li], spec, rp, interrupter);
    r.times.rsm_ms += ms_since(t);
    t = Clock::now();
    accumulate_irradiance(texels, spec, mask.data(), params.rsm_factor, eta,
                          several ? triangle_eta.data() : nullptr, triangle_eta.size(), C, P.data());
    r.times.inject_ms += ms_since(t);
    check_interrupt(interrupter, 0.3 + 0.2 * double(li + 1) / std::max<std::size_t>(lights.size(), 1));
  }
  t = Clock::now();
  std::vector<float> seeds(count * C);
  seeds_from_irradiance(P.data(), P.size(), seeds.data());
  std::vector<double>().swap(P);
  r.times.inject_ms += ms_since(t);

  // Exit transmittance per voxel when there are several media (Eq. 1 with Ft of the voxel's medium).
  std::vector<float> ft_voxel;
  if (several) {
    std::vector<double> ft(media.size());
    for (std::size_t m = 0; m < media.size(); ++m) ft[m] = diffuse_transmittance(media[m].ior);
    ft_voxel.resize(count);
    for (std::size_t v = 0; v < count; ++v) ft_voxel[v] = static_cast<float>(ft[voxel_media[v] >= 0 ? voxel_media[v] : 0]);
  }
  const double ft_uniform = diffuse_transmittance(eta);

  // 4-6 on the GPU in one job.
  bool grey = C == 3;
  for (std::size_t v = 0; v < count && grey; ++v)
    grey = sigma[3 * v] == sigma[3 * v + 1] && sigma[3 * v] == sigma[3 * v + 2] && seeds[3 * v] == seeds[3 * v + 1] &&
           seeds[3 * v] == seeds[3 * v + 2];
  r.point_radiance.assign(num_points * C, 0.f);
  std::vector<float> paths, volume;
  if (params.return_volume) {
    paths.resize(count * C);
    volume.resize(count * C);
  }
  const float inf = std::numeric_limits<float>::infinity();
  detail::GlWorker::instance().run(
      [&](detail::GlContext& gl, detail::JobState& state) {
        check_fits(gl, count * C * 4, "radiance volume");
        auto tg = Clock::now();
        detail::Buffer ubo, dist(count * 4), half_cost(count * 4), field(count * C * 4);
        std::unique_ptr<detail::Buffer> ftb;
        if (several) ftb = std::make_unique<detail::Buffer>(count * 4, ft_voxel.data());
        std::vector<float> d(count), h(count);
        const float half_h = static_cast<float>(0.5 * spec.voxel_size);
        const int dm[3] = {spec.dims.x, spec.dims.y, spec.dims.z};
        const int solves = grey ? 1 : C;
        double solve_ms = 0, radiance_ms = 0;
        for (int c = 0; c < solves; ++c) {
          for (std::size_t v = 0; v < count; ++v) {
            const float q = seeds[v * C + c];
            d[v] = mask[v] && q <= params.cutoff ? q : inf;
            h[v] = mask[v] ? half_h * sigma[v * C + c] : -1.f;
          }
          dist.upload(d.data(), count * 4);
          half_cost.upload(h.data(), count * 4);
          detail::relax_paths(gl, state, dm, params.connectivity, params.cutoff, dist, half_cost,
                              0.5 + 0.4 * c / solves, 0.5 + 0.4 * (c + 1) / solves);
          glFinish();
          solve_ms += ms_since(tg);
          tg = Clock::now();
          // Grey: one solve feeds all three channels (as lucent::bake does).
          for (int e = grey ? 0 : c; e <= (grey ? C - 1 : c); ++e)
            emit_gl(gl, ubo, dist, ftb.get(), ft_uniform, count, C, e, field);
          glFinish();
          radiance_ms += ms_since(tg);
          if (params.return_volume) {
            dist.download(d.data(), count * 4);
            for (int e = grey ? 0 : c; e <= (grey ? C - 1 : c); ++e)
              for (std::size_t v = 0; v < count; ++v) paths[v * C + e] = d[v];
          }
          tg = Clock::now();
          state.check();
        }
        r.times.solve_ms = solve_ms;
        r.times.radiance_ms = radiance_ms;
        tg = Clock::now();
        sample_gl(gl, ubo, spec, C, field, mask.data(), points, num_points, r.point_radiance.data());
        r.times.sample_ms = ms_since(tg);
        if (params.return_volume) field.download(volume.data(), count * C * 4);
        gl.check_gl("gpu bake");
      },
      interrupter);
  check_interrupt(interrupter, 1.0);
  if (params.return_volume) {
    r.volume = std::move(volume);
    r.paths = std::move(paths);
  }
  r.times.total_ms = ms_since(t_total);
  return r;
}

}  // namespace lucent::gpu
