// Stages 2-3 on the GPU: each light's RSM views rasterized by shaders/rsm_raster.comp and injected
// by shaders/rsm_inject.comp into a fixed-point irradiance P, then Eq. 2 (shaders/seeds.comp).
//
// The views themselves (which cube faces, their bounds and texel size, the texel budget) are a
// handful of numbers per light and are set up here on the host, ported from rsm.cpp's anonymous
// helpers (basis, grid_corners, cube_views, perspective_dt) so the GPU rasterizes exactly the
// texel lattice render_rsm does. Keep the two in step.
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

void basis(const glm::dvec3& n, glm::dvec3& e1, glm::dvec3& e2) {  // rsm.cpp (Duff et al. 2017)
  double s = std::copysign(1.0, n.z);
  double a = -1.0 / (s + n.z);
  double b = n.x * n.y * a;
  e1 = {1.0 + s * n.x * n.x * a, s * b, -s * n.x};
  e2 = {b, s + n.y * n.y * a, -n.y};
}

std::array<glm::dvec3, 8> grid_corners(const GridSpec& g) {
  glm::dvec3 lo = g.origin, hi = g.origin + glm::dvec3(g.dims) * g.voxel_size;
  std::array<glm::dvec3, 8> c;
  for (int i = 0; i < 8; ++i) c[i] = {(i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z};
  return c;
}

template <class Keep>
std::vector<RsmView> cube_views(const glm::dvec3& eye, const glm::dvec3& n, const GridSpec& grid, double dt, Keep&& keep) {
  glm::dvec3 t1, t2;
  basis(n, t1, t2);
  const glm::dvec3 faces[6][3] = {{t1, t2, n}, {t2, t1, -n}, {t2, n, t1}, {n, t2, -t1}, {n, t1, t2}, {t1, n, -t2}};
  auto corners = grid_corners(grid);
  std::vector<RsmView> views;
  for (auto& f : faces) {
    RsmView v;
    v.ortho = false;
    v.o = eye;
    v.e1 = f[0];
    v.e2 = f[1];
    v.d = f[2];
    if (!keep(v.d)) continue;
    double bx0 = INFINITY, bx1 = -INFINITY, by0 = INFINITY, by1 = -INFINITY;
    double zs[8];
    double scale = 0;
    for (int i = 0; i < 8; ++i) {
      zs[i] = glm::dot(corners[i] - eye, v.d);
      scale = std::max(scale, glm::length(corners[i] - eye));
    }
    const double near_z = 1e-9 * scale;
    auto add = [&](const glm::dvec3& p, double z) {
      glm::dvec3 r = p - eye;
      double x = glm::dot(r, v.e1) / z, y = glm::dot(r, v.e2) / z;
      bx0 = std::min(bx0, x); bx1 = std::max(bx1, x);
      by0 = std::min(by0, y); by1 = std::max(by1, y);
    };
    for (int i = 0; i < 8; ++i) {
      if (zs[i] >= near_z) add(corners[i], zs[i]);
      for (int bit = 1; bit < 8; bit <<= 1) {
        int j = i | bit;
        if (j == i) continue;
        if ((zs[i] >= near_z) != (zs[j] >= near_z)) {
          double s = (near_z - zs[i]) / (zs[j] - zs[i]);
          add(corners[i] + (corners[j] - corners[i]) * s, near_z);
        }
      }
    }
    double lo_x = std::max(-1.0, bx0), hi_x = std::min(1.0, bx1);
    double lo_y = std::max(-1.0, by0), hi_y = std::min(1.0, by1);
    if (!(lo_x < hi_x) || !(lo_y < hi_y)) continue;
    double kx0 = std::floor((lo_x + 1) / dt), kx1 = std::ceil((hi_x + 1) / dt);
    double ky0 = std::floor((lo_y + 1) / dt), ky1 = std::ceil((hi_y + 1) / dt);
    double kmax = std::ceil(2.0 / dt);
    kx1 = std::min(kx1, kmax);
    ky1 = std::min(ky1, kmax);
    v.x0 = -1 + kx0 * dt;
    v.y0 = -1 + ky0 * dt;
    v.dx = v.dy = dt;
    v.w = static_cast<int>(kx1 - kx0);
    v.h = static_cast<int>(ky1 - ky0);
    if (v.w <= 0 || v.h <= 0) continue;
    views.push_back(v);
  }
  return views;
}

double perspective_dt(const glm::dvec3& eye, const GridSpec& grid, double pitch) {
  double r = 0;
  for (auto& c : grid_corners(grid)) r = std::max(r, glm::length(c - eye));
  return std::min(pitch / std::max(r, 1e-300), 0.5);
}

}  // namespace

std::vector<RsmView> light_views(const Light& light, const GridSpec& grid, int factor, std::size_t max_texels) {
  const double pitch = grid.voxel_size / factor;
  const double budget = static_cast<double>(max_texels);
  const glm::dvec3 rgb = light.color * light.strength;
  std::vector<RsmView> out;
  if (!(rgb.x > 0 || rgb.y > 0 || rgb.z > 0)) return out;
  if (light.type == LightType::Sun) {
    RsmView v;
    v.d = glm::normalize(light.direction);
    basis(v.d, v.e1, v.e2);
    double u0 = INFINITY, u1 = -INFINITY, w0 = INFINITY, w1 = -INFINITY, s0 = INFINITY;
    for (auto& c : grid_corners(grid)) {
      u0 = std::min(u0, glm::dot(c, v.e1)); u1 = std::max(u1, glm::dot(c, v.e1));
      w0 = std::min(w0, glm::dot(c, v.e2)); w1 = std::max(w1, glm::dot(c, v.e2));
      s0 = std::min(s0, glm::dot(c, v.d));
    }
    v.o = (s0 - pitch) * v.d;
    v.x0 = u0;
    v.y0 = w0;
    v.dx = v.dy = pitch;
    double w = std::ceil((u1 - u0) / pitch), h = std::ceil((w1 - w0) / pitch);
    if (w * h > budget)
      throw BudgetExceeded("the sun's shadow map needs " + std::to_string(static_cast<long long>(w * h)) +
                           " texels, over the budget of " + std::to_string(max_texels) +
                           "; lower the resolution or the RSM factor");
    v.w = std::max(1, static_cast<int>(w));
    v.h = std::max(1, static_cast<int>(h));
    v.flux = rgb * (pitch * pitch);
    v.light_type = 0;
    out.push_back(v);
    return out;
  }
  std::vector<glm::dvec3> eyes;
  glm::dvec3 axis = glm::normalize(light.type == LightType::Point && !(glm::length(light.direction) > 0)
                                       ? glm::dvec3(0, 0, -1)
                                       : light.direction);
  double per_eye = 1.0;
  if (light.type == LightType::Area) {
    int s = light.area_samples;
    for (int j = 0; j < s; ++j)
      for (int i = 0; i < s; ++i)
        eyes.push_back(light.position + ((i + 0.5) / s * 2.0 - 1.0) * light.area_u +
                       ((j + 0.5) / s * 2.0 - 1.0) * light.area_v);
    per_eye = 1.0 / (double(s) * s);
  } else {
    eyes.push_back(light.position);
  }
  const double face_half = std::acos(1.0 / std::sqrt(3.0));
  auto keep = [&](const glm::dvec3& d) {
    double ang = std::acos(std::clamp(glm::dot(d, axis), -1.0, 1.0));
    if (light.type == LightType::Spot) return ang - face_half < 0.5 * light.spot_angle + 1e-9;
    if (light.type == LightType::Area) return ang < M_PI - 1e-6;
    return true;
  };
  double dt = INFINITY;
  for (auto& e : eyes) dt = std::min(dt, perspective_dt(e, grid, pitch));
  std::vector<std::vector<RsmView>> views(eyes.size());
  for (int tries = 0;; ++tries) {
    dt = 2.0 / std::ceil(2.0 / dt - 1e-9);
    double total = 0;
    for (std::size_t e = 0; e < eyes.size(); ++e) {
      views[e] = cube_views(eyes[e], axis, grid, dt, keep);
      for (auto& v : views[e]) total += double(v.w) * v.h;
    }
    if (total <= budget) break;
    if (tries > 60) throw BudgetExceeded("render_rsm: the light's cube map does not fit the texel budget");
    dt *= std::sqrt(2.0);
  }
  const double cos_half = std::cos(0.5 * light.spot_angle);
  for (auto& vs : views)
    for (RsmView v : vs) {
      // rgb * (I dOmega per eye): the shader multiplies by the texel's solid angle and the cone.
      v.flux = rgb * per_eye;
      v.light_type = static_cast<int>(light.type);
      v.axis = axis;
      v.cos_half = cos_half;
      v.smooth = (1.0 - cos_half) * light.spot_blend;
      out.push_back(v);
    }
  return out;
}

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
                     const Buffer* tri_eta, int channels, double S, const Accum& accum, InjectTimes* times) {
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); };
  const double pitch = spec.voxel_size / factor;
  Buffer ubo, dummy(4);
  const GLuint raster = gl.program("rsm_raster.comp");
  const GLuint inject = gl.program("rsm_inject.comp");
  for (const RsmView& v : views) {
    state.check();
    const std::size_t texels = std::size_t(v.w) * v.h;
    if (texels * 4 > static_cast<std::size_t>(gl.limits().max_ssbo_block_bytes))
      throw BudgetExceeded("gpu: an RSM view of " + std::to_string(texels) +
                           " texels exceeds GL_MAX_SHADER_STORAGE_BLOCK_SIZE");
    const double dp[31] = {v.o.x, v.o.y, v.o.z, v.e1.x, v.e1.y, v.e1.z, v.e2.x, v.e2.y, v.e2.z, v.d.x, v.d.y,
                           v.d.z, v.x0, v.y0, v.dx, v.dy, v.flux.x, v.flux.y, v.flux.z, v.axis.x, v.axis.y,
                           v.axis.z, v.cos_half, v.smooth, spec.origin.x, spec.origin.y, spec.origin.z,
                           spec.voxel_size, 1.0 / (pitch * pitch) / (double(factor) * factor), S, eta};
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
    p.per_triangle_eta = tri_eta ? 1 : 0;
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

void seeds_gl(GlContext& gl, const Accum& accum, std::size_t count, int channels, int channel, double S,
              float cutoff, const Buffer& dist, double norm, const Buffer* norm_voxel) {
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
  for (const Light& l : lights) views.push_back(detail::light_views(l, spec, rsm_factor, RsmParams().max_texels));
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
