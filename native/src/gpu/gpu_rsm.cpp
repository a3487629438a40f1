// Stages 2-3 on the GPU: each light's RSM views rasterized by shaders/rsm_raster.comp and injected
// by shaders/rsm_inject.comp into a fixed-point irradiance P, then Eq. 2 (shaders/seeds.comp).
//
// The views themselves (which cube faces, their bounds and texel size, the texel budget) are a
// handful of numbers per light, set up on the host by lucent::rsm_views, the same function
// render_rsm uses, so the GPU rasterizes exactly the texel lattice the CPU does.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

#include "gl_worker.h"
#include "lucent/fresnel.h"
#include "lucent/gpu.h"
#include "lucent/radiance.h"

namespace lucent::gpu {
namespace detail {
namespace {

constexpr std::uint32_t kBatch = std::uint32_t(1) << 20;

}  // namespace

double contribution_bound(const std::vector<RsmView>& views, const GridSpec& grid, int factor) {
  // Eq. 3 contribution of a texel: Ft (<= 1) * flux / (pitch^2 N^2); a perspective texel's solid
  // angle is at most its area on the plane at depth 1, dx dy. Every texel in one voxel bounds a sum.
  const double pitch = grid.voxel_size / factor;
  const double scale = 1.0 / (pitch * pitch) / (double(factor) * factor);
  double b = 0;
  for (const RsmView& v : views) {
    double f = std::max({v.flux.x, v.flux.y, v.flux.z}) * (v.ortho ? 1.0 : v.dx * v.dy);
    b += double(v.w) * v.h * f * scale;
  }
  return b;
}

void inject_views_gl(GlContext& gl, JobState& state, const MeshBuffers& mesh, const VoxelBits& bits,
                     const GridSpec& spec, const std::vector<RsmView>& views, int factor, double eta,
                     const Buffer* tri_eta, int channels, double S, const Accum& accum, InjectTimes* times,
                     const Buffer* diffusion_sigma, bool voxel_eta) {
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); };
  const double pitch = spec.voxel_size / factor;
  Buffer ubo, dummy(4);
  const GLuint raster = gl.program("rsm_raster.comp");
  const GLuint inject = gl.program(diffusion_sigma ? "diffusion_inject.comp" : "rsm_inject.comp");
  for (const RsmView& v : views) {
    state.check();
    const std::size_t texels = std::size_t(v.w) * v.h;
    if (texels * 4 > static_cast<std::size_t>(gl.limits().max_ssbo_block_bytes))
      throw BudgetExceeded("gpu: an RSM view of " + std::to_string(texels) +
                           " texels exceeds GL_MAX_SHADER_STORAGE_BLOCK_SIZE");
    const double dp[31] = {v.o.x,
                           v.o.y,
                           v.o.z,
                           v.e1.x,
                           v.e1.y,
                           v.e1.z,
                           v.e2.x,
                           v.e2.y,
                           v.e2.z,
                           v.d.x,
                           v.d.y,
                           v.d.z,
                           v.x0,
                           v.y0,
                           v.dx,
                           v.dy,
                           v.flux.x,
                           v.flux.y,
                           v.flux.z,
                           v.axis.x,
                           v.axis.y,
                           v.axis.z,
                           v.cos_half,
                           v.smooth,
                           spec.origin.x,
                           spec.origin.y,
                           spec.origin.z,
                           spec.voxel_size,
                           1.0 / (pitch * pitch) / (double(factor) * factor),
                           S,
                           eta};
    Buffer doubles(sizeof dp, dp), depth(texels * 4), winner(texels * 4);
    depth.clear_uint(0xffffffffu);
    winner.clear_uint(0xffffffffu);
    shared::RsmViewParams p{};
    p.w = v.w;
    p.h = v.h;
    p.ortho = v.ortho ? 1 : 0;
    p.num_triangles = mesh.num_triangles;
    p.light_type = v.light_type;
    p.channels = channels;
    p.per_triangle_eta = tri_eta ? 1 : (diffusion_sigma && voxel_eta ? 2 : 0);
    p.nx = spec.dims.x;
    p.ny = spec.dims.y;
    p.nz = spec.dims.z;
    p.wz = bits.wz;
    glUseProgram(raster);
    mesh.verts.bind_storage(LUCENT_BIND_VERTS);
    mesh.tris.bind_storage(LUCENT_BIND_TRIS);
    doubles.bind_storage(LUCENT_BIND_DOUBLES);
    depth.bind_storage(LUCENT_BIND_DEPTH);
    winner.bind_storage(LUCENT_BIND_WINNER);
    auto t0 = Clock::now();
    for (int pass = 0; pass < 2; ++pass) {  // 0: nearest depth, 1: lowest triangle at that depth
      p.pass = pass;
      for (std::uint32_t first = 0; first < mesh.num_triangles; first += kBatch) {
        p.first = first;
        set_params(ubo, p);
        glMemoryBarrier(GL_ALL_BARRIER_BITS);
        const std::uint32_t n = std::min(kBatch, mesh.num_triangles - first);
        glDispatchCompute((n + LUCENT_TRIANGLE_GROUP - 1) / LUCENT_TRIANGLE_GROUP, 1, 1);
      }
      glMemoryBarrier(GL_ALL_BARRIER_BITS);
    }
    gl.check_gl("rsm_raster");
    if (times) {
      glFinish();
      times->raster_ms += since(t0);
      t0 = Clock::now();
    }
    glUseProgram(inject);
    p.first = 0;
    set_params(ubo, p);
    mesh.verts.bind_storage(LUCENT_BIND_VERTS);
    mesh.tris.bind_storage(LUCENT_BIND_TRIS);
    doubles.bind_storage(LUCENT_BIND_DOUBLES);
    depth.bind_storage(LUCENT_BIND_DEPTH);
    winner.bind_storage(LUCENT_BIND_WINNER);
    bits.solid.bind_storage(LUCENT_BIND_SOLID);
    bits.surface.bind_storage(LUCENT_BIND_SURFACE);
    accum.lo.bind_storage(LUCENT_BIND_ACCUM);
    accum.hi.bind_storage(LUCENT_BIND_ACCUM_HI);
    (tri_eta ? *tri_eta : dummy).bind_storage(LUCENT_BIND_TRI_ETA);
    if (diffusion_sigma) diffusion_sigma->bind_storage(LUCENT_BIND_DF_SIGMA_T);
    glMemoryBarrier(GL_ALL_BARRIER_BITS);
    glDispatchCompute((v.w + 15) / 16, (v.h + 15) / 16, 1);
    glMemoryBarrier(GL_ALL_BARRIER_BITS);
    gl.check_gl("rsm_inject");
    if (times) {
      glFinish();
      times->inject_ms += since(t0);
    }
  }
}

void seeds_gl(GlContext& gl, const Accum& accum, std::size_t count, int channels, int channel, double S, float cutoff,
              const Buffer& dist, double norm, const Buffer* norm_voxel) {
  shared::SeedParams p{};
  p.count = static_cast<std::uint32_t>(count);
  p.channels = channels;
  p.channel = channel;
  p.cutoff = cutoff;
  p.norm_per_voxel = norm_voxel ? 1 : 0;
  const double dp[2] = {1.0 / S, norm};
  Buffer ubo, doubles(sizeof dp, dp), dummy(4);
  glUseProgram(gl.program("seeds.comp"));
  set_params(ubo, p);
  accum.lo.bind_storage(LUCENT_BIND_ACCUM);
  accum.hi.bind_storage(LUCENT_BIND_ACCUM_HI);
  doubles.bind_storage(LUCENT_BIND_DOUBLES);
  dist.bind_storage(LUCENT_BIND_DIST);
  (norm_voxel ? *norm_voxel : dummy).bind_storage(LUCENT_BIND_NORM);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  dispatch_linear(count);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl.check_gl("seeds");
}

// The fixed-point scale for a set of lights: 2^62 over the bound on any voxel's sum.
double fixed_point_scale(const std::vector<std::vector<RsmView>>& views, const GridSpec& spec, int factor) {
  double bound = 0;
  for (auto& v : views) bound += contribution_bound(v, spec, factor);
  return bound > 0 ? std::ldexp(1.0, 62) / bound : 1.0;
}

}  // namespace detail

void inject_seeds(const MeshView& mesh, const std::vector<Light>& lights, const GridSpec& spec,
                  const std::uint8_t* mask, int rsm_factor, double eta, const float* triangle_eta, int channels,
                  float* seeds, Interrupter* interrupter) {
  validate_mesh(mesh);
  for (const Light& l : lights) validate_light(l);
  if (rsm_factor < 1 || rsm_factor > 16) throw InvalidArgument("rsm factor N must be in [1, 16]");
  if (channels != 1 && channels != 3) throw InvalidArgument("inject_seeds: channels must be 1 or 3");
  if (!std::isfinite(eta) || eta < 1.0) throw InvalidArgument("inject_seeds: eta must be finite and >= 1");
  if (!mask || !seeds) throw InvalidArgument("inject_seeds: null array");
  if (!(spec.voxel_size > 0) || spec.dims.x < 1 || spec.dims.y < 1 || spec.dims.z < 1 ||
      double(spec.dims.x) * spec.dims.y * spec.dims.z * channels >= 2147483647.0 / 2)
    throw InvalidArgument("inject_seeds: bad grid for the gpu backend");
  const std::size_t count = spec.count();
  std::vector<std::vector<detail::RsmView>> views;
  for (const Light& l : lights) views.push_back(rsm_views(l, spec, rsm_factor, RsmParams().max_texels));
  const double S = detail::fixed_point_scale(views, spec, rsm_factor);
  detail::GlWorker::instance().run(
      [&](detail::GlContext& gl, detail::JobState& state) {
        if (count * channels * 4 > static_cast<std::size_t>(gl.limits().max_ssbo_block_bytes))
          throw BudgetExceeded("gpu: the irradiance accumulator exceeds GL_MAX_SHADER_STORAGE_BLOCK_SIZE");
        detail::MeshBuffers m = detail::upload_mesh(mesh);
        detail::VoxelBits bits;
        detail::upload_bits(mask, spec, bits);
        std::unique_ptr<detail::Buffer> te;
        if (triangle_eta) te = std::make_unique<detail::Buffer>(std::size_t(mesh.num_triangles) * 4, triangle_eta);
        detail::Accum accum(count * channels);
        detail::Buffer dist(count * 4);
        for (auto& v : views)
          detail::inject_views_gl(gl, state, m, bits, spec, v, rsm_factor, eta, te.get(), channels, S, accum);
        std::vector<float> d(count);
        for (int c = 0; c < channels; ++c) {
          detail::seeds_gl(gl, accum, count, channels, c, S, std::numeric_limits<float>::infinity(), dist);
          dist.download(d.data(), count * 4);
          for (std::size_t v = 0; v < count; ++v) seeds[v * channels + c] = d[v];
        }
        gl.check_gl("inject_seeds readback");
      },
      interrupter);
}

}  // namespace lucent::gpu
