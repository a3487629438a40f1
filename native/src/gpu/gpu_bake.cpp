// gpu::bake, gpu::emit_radiance, gpu::sample_points.
//
// Every stage in one GL job: voxelization (gpu_voxelize.cpp), the RSMs and seed injection
// (gpu_rsm.cpp), the edge costs (gpu_medium.cpp), the solve (gpu_paths.cpp), Eq. 1 and sampling.
// The voxel bits, the irradiance, the medium, the path field and the radiance volume stay on the
// GPU between stages, and the sampler reads the voxel bits there. What comes back: the point values
// (and the volumes, if asked), then the solid and surface flags for the result's SolidGrid. What
// still runs on the CPU: the per-light view set-up (a few numbers), assign_media and
// evaluate_density for a bake with several media or a medium source (on the GPU's mask, read back
// for them before injection; their results go up once), the vote's few winding-number tie-breaks,
// and voxelization when WindingNumber is asked for (docs/gpu.md).
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>

#include "gl_worker.h"
#include "lucent/errors.h"
#include "lucent/fresnel.h"
#include "lucent/gpu.h"
#include "lucent/gpu_diffusion.h"
#include "lucent/medium.h"
#include "lucent/medium_source.h"
#include "lucent/mesh_topology.h"
#include "lucent/model.h"
#include "lucent/plan.h"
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
  detail::dispatch_linear(count);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl.check_gl("radiance");
}

// Sampling (GL thread): field (count*channels floats) at points into out (num_points*channels).
// The valid mask: count host bytes (valid), or else the solid | surface bits already on the GPU.
void sample_gl(detail::GlContext& gl, detail::Buffer& ubo, const GridSpec& spec, int channels,
               const detail::Buffer& field, const std::uint8_t* valid, const detail::VoxelBits* bits,
               const float* points, std::size_t num_points, float* out) {
  if (num_points == 0) return;
  const std::size_t count = spec.count();
  check_fits(gl, num_points * 3 * 4, "point list");
  check_fits(gl, num_points * channels * 4, "point output");
  detail::Buffer valid_buf;
  if (valid) {
    std::vector<std::uint8_t> packed((count + 3) / 4 * 4, 0);
    std::memcpy(packed.data(), valid, count);
    for (std::size_t v = 0; v < count; ++v) packed[v] = packed[v] ? 1 : 0;
    valid_buf = detail::Buffer(packed.size(), packed.data());
  }
  detail::Buffer pts(num_points * 12, points), res(num_points * channels * 4);
  shared::SampleParams p{};
  p.nx = spec.dims.x;
  p.ny = spec.dims.y;
  p.nz = spec.dims.z;
  p.channels = channels;
  p.num_points = static_cast<std::uint32_t>(num_points);
  // hi + lo float pairs carry the doubles (lucent_shared.h).
  auto split = [](double x, float& hi, float& lo) {
    hi = static_cast<float>(x);
    lo = static_cast<float>(x - static_cast<double>(hi));
  };
  split(spec.origin.x, p.origin_x, p.origin_lo_x);
  split(spec.origin.y, p.origin_y, p.origin_lo_y);
  split(spec.origin.z, p.origin_z, p.origin_lo_z);
  split(spec.voxel_size, p.voxel_size, p.voxel_size_lo);
  p.valid_bits = valid ? 0 : 1;
  p.wz = bits ? bits->wz : 0;
  glUseProgram(gl.program("sample.comp"));
  set_params(ubo, p);
  field.bind_storage(LUCENT_BIND_FIELD);
  // Every binding gets a buffer; the shader reads the bytes or the bits.
  (valid ? valid_buf : field).bind_storage(LUCENT_BIND_VALID);
  (valid ? valid_buf : bits->solid).bind_storage(LUCENT_BIND_SOLID);
  (valid ? valid_buf : bits->surface).bind_storage(LUCENT_BIND_SURFACE);
  pts.bind_storage(LUCENT_BIND_POINTS);
  res.bind_storage(LUCENT_BIND_OUT);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  detail::dispatch_linear(num_points);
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
        sample_gl(gl, ubo, spec, channels, f, valid, nullptr, points, num_points, out);
      },
      nullptr);
}

BakeResult bake(const MeshView& mesh_in, const std::vector<Light>& lights, const std::vector<Medium>& media_in,
                const std::int32_t* triangle_media, const MediumSource* medium, const float* points,
                std::size_t num_points, const BakeParams& params, Interrupter* interrupter,
                const GpuBakeOptions& options) {
  const auto t_total = Clock::now();
  const ReadbackCounts readbacks_before = readback_counts();
  // The same plan as lucent::cpu::bake (plan.h): checks, grid, memory estimate, the solver's media
  // under the model (the seed irradiance is scaled by plan.seed_factor below).
  const BakePlan plan = plan_bake(mesh_in, lights, media_in, triangle_media, medium, points, num_points, params);
  if (params.model == Model::Diffusion)  // its own sequence of GPU jobs (gpu_diffusion.h)
    return bake_diffusion(plan, lights, triangle_media, medium, points, num_points, params, interrupter);
  const MeshView& mesh = plan.mesh;
  const std::vector<Medium>& media = plan.media;
  gpu::device_info();  // fail fast (BackendUnavailable)
  const int C = plan.channels;
  const int Ci = plan.solve_channels;  // grey scenes solve one channel, as the CPU decides it

  BakeResult r;
  r.channels = C;
  const GridSpec spec = plan.spec;
  check_spec(spec, "gpu bake");
  const std::size_t count = spec.count();

  // Host-side set-up: the voxelizer's mode, the media, the RSM views and the fixed-point scale.
  // The edge count that decides the mode (count_edges, on the host) is part of the voxelize time.
  InsideTest mode;
  bool closed;
  auto t = Clock::now();
  const bool gpu_vox = detail::gpu_voxelizable(mesh, spec, params.voxelize.inside, mode, closed);
  // WindingNumber asked for, or a mesh far outside its grid: the CPU voxelizer.
  if (!gpu_vox) r.grid = lucent::voxelize_on(mesh, spec, params.voxelize.inside, interrupter);
  const double cpu_vox_ms = ms_since(t);
  const bool several = plan.several;
  const int uniform_medium = plan.uniform_medium;
  const double eta = media[uniform_medium].ior;
  // The medium varies per voxel: assign_media and evaluate_density (CPU code) need the host mask,
  // so the flags are read back right after voxelization. Otherwise they are read back at the end,
  // after the point values, and only for r.grid.
  const bool host_medium = several || medium;
  const bool flags_at_end = gpu_vox && !host_medium && (options.grid_flags || params.return_volume);
  std::vector<float> triangle_eta;
  if (several) {
    triangle_eta.resize(mesh.num_triangles);
    for (std::int64_t f = 0; f < mesh.num_triangles; ++f) triangle_eta[f] = media[triangle_media[f]].ior;
  }
  const bool calib = params.model == Model::Calibrated;
  auto norm_of = [&](int m, int c) { return plan.seed_factor(m, c); };
  float uniform_sigma[3] = {0, 0, 0};
  if (!host_medium) {  // build_sigma's own value for a one-voxel grid of this medium
    GridSpec one_spec;
    one_spec.dims = {1, 1, 1};
    const std::uint8_t one_mask = 1;
    std::vector<Medium> one{media[uniform_medium]};
    lucent::build_sigma(one, nullptr, nullptr, one_spec, &one_mask, Ci, uniform_sigma);
  }
  t = Clock::now();
  std::vector<std::vector<detail::RsmView>> views;
  for (const Light& l : lights) views.push_back(rsm_views(l, spec, params.rsm_factor, RsmParams().max_texels));
  const double S = detail::fixed_point_scale(views, spec, params.rsm_factor);
  const double views_ms = ms_since(t);
  check_interrupt(interrupter, 0.05);

  const double ft_uniform = diffuse_transmittance(eta);
  r.point_radiance.assign(num_points * C, 0.f);
  std::vector<float> paths, volume;
  if (params.return_volume) {
    paths.resize(count * C);
    volume.resize(count * C);
  }
  std::vector<std::uint8_t> mask;
  std::vector<float> density;
  detail::GlWorker::instance().run(
      [&](detail::GlContext& gl, detail::JobState& state) {
        check_fits(gl, count * C * 4, "radiance volume");
        check_fits(gl, count * Ci * 4, "irradiance accumulator");
        // 1. Voxelize.
        auto tg = Clock::now();
        detail::MeshBuffers m = detail::upload_mesh(mesh);
        detail::VoxelBits bits;
        if (gpu_vox) {
          detail::voxelize_gl(gl, state, m, mesh, spec, mode, bits, r.grid.ambiguous);
          r.grid.spec = spec;
          r.grid.closed = closed;
          r.grid.used = mode;
          if (host_medium) detail::download_bits(bits, spec, r.grid);
        }
        if (host_medium || !gpu_vox) {
          mask.resize(count);
          for (std::size_t v = 0; v < count; ++v) mask[v] = (r.grid.solid[v] | r.grid.surface[v]) ? 1 : 0;
        }
        if (!gpu_vox) detail::upload_bits(mask.data(), spec, bits);
        glFinish();
        r.times.voxelize_ms = cpu_vox_ms + ms_since(tg);
        state.progress.store(0.2, std::memory_order_relaxed);
        state.check();

        // 2. Where the medium varies per voxel: assign_media and evaluate_density on the CPU (no
        // interrupter here: this is the GL thread), uploaded once with a table of the media; the
        // edge costs of each channel are built from them on the GPU below (medium.comp), as are
        // the per-voxel Ft and calibrated N (media_table.comp, tables of the floats per medium).
        tg = Clock::now();
        detail::Buffer ubo;
        std::unique_ptr<detail::MediumBuffers> medium_buffers;
        std::unique_ptr<detail::Buffer> norm_voxel, ftb;
        if (host_medium) {
          DensityField density_field;
          if (medium) {
            density = evaluate_density(mesh, *medium, spec, mask.data(), nullptr);
            density_field = {spec, density_channels(*medium), density.data()};
          }
          std::vector<std::int32_t> voxel_media;
          if (several) voxel_media = assign_media(mesh, triangle_media, int(media.size()), spec, mask.data(), nullptr);
          const std::vector<Medium> one{media[uniform_medium]};
          medium_buffers = std::make_unique<detail::MediumBuffers>(
              detail::upload_medium(gl, several ? media : one, several ? voxel_media.data() : nullptr,
                                    medium ? &density_field : nullptr, count));
          if (several && calib) {  // N of each voxel's medium, uniform_medium where none (outside the mask)
            std::vector<float> table(media.size() * Ci);
            for (std::size_t k = 0; k < media.size(); ++k)
              for (int c = 0; c < Ci; ++c) table[k * Ci + c] = static_cast<float>(norm_of(int(k), c));
            norm_voxel = std::make_unique<detail::Buffer>(count * Ci * 4);
            detail::media_table_gl(gl, ubo, *medium_buffers, table, Ci, uniform_medium, count, *norm_voxel);
          }
          if (several) {  // Ft of each voxel's medium, medium 0 where none
            std::vector<float> table(media.size());
            for (std::size_t k = 0; k < media.size(); ++k)
              table[k] = static_cast<float>(diffuse_transmittance(media[k].ior));
            ftb = std::make_unique<detail::Buffer>(count * 4);
            detail::media_table_gl(gl, ubo, *medium_buffers, table, 1, 0, count, *ftb);
          }
        }
        r.times.medium_ms = ms_since(tg);
        state.check();

        // 3. RSMs and injection (Eqs. 2-3), lights in order, into the fixed-point P.
        std::unique_ptr<detail::Buffer> te;
        if (several) te = std::make_unique<detail::Buffer>(std::size_t(mesh.num_triangles) * 4, triangle_eta.data());
        detail::Accum accum(count * Ci);
        detail::InjectTimes it;
        for (std::size_t li = 0; li < views.size(); ++li) {
          detail::inject_views_gl(gl, state, m, bits, spec, views[li], params.rsm_factor, eta, te.get(), Ci, S, accum,
                                  &it);
          state.progress.store(0.2 + 0.3 * double(li + 1) / views.size(), std::memory_order_relaxed);
        }
        r.times.rsm_ms = views_ms + it.raster_ms;
        r.times.inject_ms = it.inject_ms;

        // 4-5. Per channel: seeds (Eq. 2), edge costs, relaxation, Eq. 1.
        detail::Buffer dist(count * 4), half_cost(count * 4), field(count * C * 4);
        std::vector<float> d;
        const float half_h = static_cast<float>(0.5 * spec.voxel_size);
        const int dm[3] = {spec.dims.x, spec.dims.y, spec.dims.z};
        double solve_ms = 0, radiance_ms = 0, seed_ms = 0, medium_gpu_ms = 0;
        for (int c = 0; c < Ci; ++c) {
          tg = Clock::now();
          detail::seeds_gl(gl, accum, count, Ci, c, S, plan.paths.cutoff, dist, norm_of(uniform_medium, c),
                           norm_voxel.get());
          glFinish();
          seed_ms += ms_since(tg);
          tg = Clock::now();
          // half_h * sigma in the mask (the CPU's float product), -1 outside (paths_relax.comp).
          detail::medium_gl(gl, ubo, bits, medium_buffers.get(), uniform_sigma[c], spec, Ci, c, half_h, -1.f,
                            half_cost);
          glFinish();
          medium_gpu_ms += ms_since(tg);
          tg = Clock::now();
          detail::relax_paths(gl, state, dm, plan.paths.connectivity, plan.paths.cutoff, dist, half_cost,
                              0.5 + 0.4 * c / Ci, 0.5 + 0.4 * (c + 1) / Ci);
          glFinish();
          solve_ms += ms_since(tg);
          tg = Clock::now();
          // Grey: one solve feeds all three channels (as lucent::cpu::bake does).
          const int e0 = Ci == C ? c : 0, e1 = Ci == C ? c : C - 1;
          for (int e = e0; e <= e1; ++e) emit_gl(gl, ubo, dist, ftb.get(), ft_uniform, count, C, e, field);
          glFinish();
          radiance_ms += ms_since(tg);
          if (params.return_volume) {
            d.resize(count);
            dist.download(d.data(), count * 4);
            for (int e = e0; e <= e1; ++e)
              for (std::size_t v = 0; v < count; ++v) paths[v * C + e] = d[v];
          }
          state.check();
        }
        r.times.medium_ms += medium_gpu_ms;
        r.times.inject_ms += seed_ms;
        r.times.solve_ms = solve_ms;
        r.times.radiance_ms = radiance_ms;
        // 6. Sampling.
        tg = Clock::now();
        sample_gl(gl, ubo, spec, C, field, nullptr, &bits, points, num_points, r.point_radiance.data());
        r.times.sample_ms = ms_since(tg);
        if (params.return_volume) field.download(volume.data(), count * C * 4);
        // The flags no stage on the host needed: read back last, once the queue has drained anyway
        // (counted in the voxelize time, which included this read-back when it came first).
        if (flags_at_end) {
          tg = Clock::now();
          detail::download_bits(bits, spec, r.grid);
          r.times.voxelize_ms += ms_since(tg);
        }
        gl.check_gl("gpu bake");
      },
      interrupter);
  check_interrupt(interrupter, 1.0);
  if (params.return_volume) {
    r.volume = std::move(volume);
    r.paths = std::move(paths);
    r.density = std::move(density);
    r.density_channels = medium ? density_channels(*medium) : 0;
  }
  r.times.total_ms = ms_since(t_total);
  if (std::getenv("LUCENT_GPU_TRACE")) {
    const ReadbackCounts n = readback_counts();
    std::fprintf(stderr, "lucent gpu: bake %dx%dx%d: %llu read-backs (%llu of the voxel flags, %llu counter checks)\n",
                 spec.dims.x, spec.dims.y, spec.dims.z, (unsigned long long)(n.downloads - readbacks_before.downloads),
                 (unsigned long long)(n.flag_downloads - readbacks_before.flag_downloads),
                 (unsigned long long)(n.counter_downloads - readbacks_before.counter_downloads));
  }
  return r;
}

}  // namespace lucent::gpu
