// Reflective shadow maps of many lights in one pass (rsm_batch.h; issue 14, K suns of a world), and
// the rasterizer of every map: render_rsm (rsm.cpp) is a batch of one light.
//
// The texel lattice of every view is rsm_views' (the one the GPU uses too). The depth test is an
// atomic minimum of (float bits of t) << 32 | triangle, a total order, so each texel's winner does
// not depend on which thread or work item offered it: a light's texels are the same bits whether it
// is batched with others or alone, whatever the thread count. rsm.cpp gathers the winners
// (detail::gather_rsm_view).
#include "lucent/rsm_batch.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "lucent/errors.h"
#include "lucent/resources.h"
#include "rsm_gather.h"

namespace lucent {

namespace {

constexpr std::int64_t kParallelMin = 1 << 16;  // work (texel tests, vertices) below which one thread runs it
constexpr std::int64_t kVertexBlock = 4096;
constexpr std::int64_t kTriangleBlock = 1024;

inline void atomic_min(std::uint64_t* slot, std::uint64_t key) {
  std::uint64_t cur = __atomic_load_n(slot, __ATOMIC_RELAXED);
  while (key < cur && !__atomic_compare_exchange_n(slot, &cur, key, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
}

// The per-triangle set-up every view shares: the unnormalized plane normal (v1 - v0) x (v2 - v0).
std::vector<glm::dvec3> triangle_normals(const MeshView& mesh, int threads) {
  std::vector<glm::dvec3> n(static_cast<std::size_t>(mesh.num_triangles));
#pragma omp parallel for schedule(static) num_threads(threads) if (mesh.num_triangles > kParallelMin)
  for (std::int64_t f = 0; f < mesh.num_triangles; ++f) {
    const std::int32_t* tri = mesh.triangles + 3 * f;
    glm::dvec3 v0 = mesh.vertex(tri[0]);
    n[f] = glm::cross(mesh.vertex(tri[1]) - v0, mesh.vertex(tri[2]) - v0);
  }
  return n;
}

// One view's vertex projection: texel x, texel y (texel centres at integers), depth.
inline glm::dvec3 project(const RsmView& view, const glm::dvec3& p) {
  glm::dvec3 r = p - view.o;
  double x = glm::dot(r, view.e1), y = glm::dot(r, view.e2), z = glm::dot(r, view.d);
  if (!view.ortho) {
    x /= z;
    y /= z;
  }
  return {(x - view.x0) / view.dx - 0.5, (y - view.y0) / view.dy - 0.5, z};
}

// Offers triangle f to the texel centres of view it covers:
// 2D edge functions inclusive within 1e-7 texel, depth from the exact ray-plane hit, a perspective
// triangle reaching behind the eye clipped to just in front of it first.
void raster_triangle(const MeshView& mesh, const RsmView& view, const glm::dvec3* pv, const glm::dvec3& n,
                     std::int64_t f, std::uint64_t* keys) {
  const std::int32_t* tri = mesh.triangles + 3 * f;
  const glm::dvec3 &p0 = pv[tri[0]], &p1 = pv[tri[1]], &p2 = pv[tri[2]];
  const double near_z = 1e-9;
  auto texel = [&](int a, int b, double t) {
    float tf = static_cast<float>(t);
    std::uint32_t bits;
    std::memcpy(&bits, &tf, sizeof bits);
    atomic_min(&keys[static_cast<std::size_t>(b) * view.w + a], (std::uint64_t(bits) << 32) | std::uint64_t(f));
  };
  const bool clipped = !view.ortho && (p0.z < near_z || p1.z < near_z || p2.z < near_z);
  if (!clipped) {
    double lo_x = std::min({p0.x, p1.x, p2.x}), hi_x = std::max({p0.x, p1.x, p2.x});
    double lo_y = std::min({p0.y, p1.y, p2.y}), hi_y = std::max({p0.y, p1.y, p2.y});
    double fa0 = std::max(0.0, std::ceil(lo_x - 1e-7)), fb0 = std::max(0.0, std::ceil(lo_y - 1e-7));
    double fa1 = std::min(double(view.w - 1), std::floor(hi_x + 1e-7));
    double fb1 = std::min(double(view.h - 1), std::floor(hi_y + 1e-7));
    if (!(fa0 <= fa1) || !(fb0 <= fb1)) return;  // no texel centre (doubles first: no int overflow)
    int a0 = int(fa0), b0 = int(fb0), a1 = int(fa1), b1 = int(fb1);
    double area = (p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x);
    if (!(area != 0.0)) return;  // edge-on: it carries no flux
    const glm::dvec2 q[3] = {{p0.x, p0.y},
                             area > 0 ? glm::dvec2(p1.x, p1.y) : glm::dvec2(p2.x, p2.y),
                             area > 0 ? glm::dvec2(p2.x, p2.y) : glm::dvec2(p1.x, p1.y)};
    double tol[3];
    for (int e = 0; e < 3; ++e) tol[e] = -1e-7 * glm::length(q[(e + 1) % 3] - q[e]);
    const glm::dvec3 v0 = mesh.vertex(tri[0]);
    for (int b = b0; b <= b1; ++b)
      for (int a = a0; a <= a1; ++a) {
        bool in = true;
        for (int e = 0; e < 3 && in; ++e) {
          const glm::dvec2 &u = q[e], &w = q[(e + 1) % 3];
          in = (w.x - u.x) * (b - u.y) - (w.y - u.y) * (a - u.x) >= tol[e];
        }
        if (!in) continue;
        glm::dvec3 ro = view.ray_origin(a, b), rd = view.ray_dir(a, b);
        double dn = glm::dot(n, rd);
        if (dn == 0.0) continue;
        double t = glm::dot(n, v0 - ro) / dn;
        if (t > 0.0 && std::isfinite(t)) texel(a, b, t);
      }
    return;
  }
  const glm::dvec3 v[3] = {mesh.vertex(tri[0]), mesh.vertex(tri[1]), mesh.vertex(tri[2])};
  if (!(glm::length(n) > 0.0)) return;  // degenerate: skipped
  // Clipped to depth >= near_z (Sutherland-Hodgman against one plane): 3 or 4 vertices.
  glm::dvec2 poly[4];
  int m = 0;
  auto add = [&](const glm::dvec3& p) {
    glm::dvec3 r = p - view.o;
    double z = glm::dot(r, view.d);
    poly[m++] = {(glm::dot(r, view.e1) / z - view.x0) / view.dx - 0.5,
                 (glm::dot(r, view.e2) / z - view.y0) / view.dy - 0.5};
  };
  const double z[3] = {p0.z, p1.z, p2.z};
  if (z[0] < near_z && z[1] < near_z && z[2] < near_z) return;
  for (int i = 0; i < 3; ++i) {
    int j = (i + 1) % 3;
    if (z[i] >= near_z) add(v[i]);
    if ((z[i] >= near_z) != (z[j] >= near_z)) add(v[i] + (v[j] - v[i]) * ((near_z - z[i]) / (z[j] - z[i])));
  }
  double lo_x = INFINITY, lo_y = INFINITY, hi_x = -INFINITY, hi_y = -INFINITY, area = 0;
  for (int i = 0; i < m; ++i) {
    const glm::dvec2 &u = poly[i], &w = poly[(i + 1) % m];
    lo_x = std::min(lo_x, u.x);
    hi_x = std::max(hi_x, u.x);
    lo_y = std::min(lo_y, u.y);
    hi_y = std::max(hi_y, u.y);
    area += u.x * w.y - u.y * w.x;
  }
  if (!std::isfinite(area) || area == 0.0) return;
  double fa0 = std::max(std::ceil(lo_x - 1e-7), 0.0), fa1 = std::min(std::floor(hi_x + 1e-7), double(view.w - 1));
  double fb0 = std::max(std::ceil(lo_y - 1e-7), 0.0), fb1 = std::min(std::floor(hi_y + 1e-7), double(view.h - 1));
  if (!(fa0 <= fa1) || !(fb0 <= fb1)) return;
  const double sign = area > 0 ? 1.0 : -1.0;
  double tol[4];
  for (int e = 0; e < m; ++e) tol[e] = -1e-7 * glm::length(poly[(e + 1) % m] - poly[e]);
  for (int b = int(fb0); b <= int(fb1); ++b)
    for (int a = int(fa0); a <= int(fa1); ++a) {
      bool in = true;
      for (int e = 0; e < m && in; ++e) {
        const glm::dvec2 &u = poly[e], &w = poly[(e + 1) % m];
        in = sign * ((w.x - u.x) * (b - u.y) - (w.y - u.y) * (a - u.x)) >= tol[e];
      }
      if (!in) continue;
      glm::dvec3 ro = view.ray_origin(a, b), rd = view.ray_dir(a, b);
      double dn = glm::dot(n, rd);
      if (dn == 0.0) continue;
      double t = glm::dot(n, v[0] - ro) / dn;
      if (t > 0.0 && std::isfinite(t)) texel(a, b, t);
    }
}

struct Batch {
  std::size_t first_light = 0, end_light = 0;
  std::vector<std::size_t> view_light;  // light index of each view, in light then view order
  std::vector<const RsmView*> views;
};

// One view from start to end on the calling thread: its projection and key buffers are the caller's
// (reused from view to view, no allocation once they are large enough), then its gather.
void one_view(const MeshView& mesh, const Light& light, const RsmView& view, const std::vector<glm::dvec3>& normals,
              std::vector<glm::dvec3>& pv, detail::RsmKeyBuffer& keys, std::vector<RsmTexel>& out) {
  keys.assign(static_cast<std::size_t>(view.w) * view.h, detail::kNoHit);
  pv.resize(static_cast<std::size_t>(mesh.num_vertices));
  for (std::int64_t k = 0; k < mesh.num_vertices; ++k) pv[k] = project(view, mesh.vertex(k));
  for (std::int64_t f = 0; f < mesh.num_triangles; ++f)
    raster_triangle(mesh, view, pv.data(), normals[f], f, keys.data());
  detail::gather_rsm_view(mesh, light, view, keys, 1, out);
}

// The views of one batch; parts[i] gets view i's texels. Enough views for every thread: one parallel
// region in which each thread takes whole views (dynamic order; each view's own work is serial and
// ordered, so the texels do not depend on which thread took it). Fewer views (a lamp or two on a
// large mesh): view after view, each spread over the threads by blocks of vertices and triangles
// (the atomic minimum keeps the winners).
void run_batch(const MeshView& mesh, const std::vector<Light>& lights, const Batch& batch,
               const std::vector<glm::dvec3>& normals, int threads, Interrupter* interrupter,
               std::vector<std::vector<RsmTexel>>& parts) {
  const std::int64_t nv = mesh.num_vertices, nt = mesh.num_triangles;
  const std::int64_t views = std::int64_t(batch.views.size());
  parts.assign(static_cast<std::size_t>(views), {});
  std::int64_t work = views * (nv + nt);
  for (const RsmView* v : batch.views) work += std::int64_t(v->w) * v->h;
  RegionGuard guard(interrupter);
  if (views >= 2 * threads && work > kParallelMin) {
#pragma omp parallel num_threads(threads)
    {
      std::vector<glm::dvec3> pv;
      detail::RsmKeyBuffer keys;
#pragma omp for schedule(dynamic, 1)
      for (std::int64_t i = 0; i < views; ++i) {
        if (omp_get_thread_num() == 0) guard.poll(double(i) / double(views));  // the caller's thread
        guard.run([&] { one_view(mesh, lights[batch.view_light[i]], *batch.views[i], normals, pv, keys, parts[i]); });
      }
    }
    guard.rethrow();
    return;
  }
  std::vector<glm::dvec3> pv(static_cast<std::size_t>(nv));
  detail::RsmKeyBuffer keys;
  const std::int64_t vblocks = (nv + kVertexBlock - 1) / kVertexBlock;
  const std::int64_t tblocks = (nt + kTriangleBlock - 1) / kTriangleBlock;
  for (std::int64_t i = 0; i < views; ++i) {
    check_interrupt(interrupter, double(i) / double(views));
    const RsmView& view = *batch.views[i];
    keys.assign(static_cast<std::size_t>(view.w) * view.h, detail::kNoHit);
#pragma omp parallel num_threads(threads) if (nv + nt > kParallelMin)
    {
#pragma omp for schedule(static)
      for (std::int64_t b = 0; b < vblocks; ++b)
        for (std::int64_t k = b * kVertexBlock; k < std::min(nv, (b + 1) * kVertexBlock); ++k)
          pv[k] = project(view, mesh.vertex(k));
#pragma omp for schedule(dynamic, 4)
      for (std::int64_t b = 0; b < tblocks; ++b)
        guard.run([&] {
          for (std::int64_t f = b * kTriangleBlock; f < std::min(nt, (b + 1) * kTriangleBlock); ++f)
            raster_triangle(mesh, view, pv.data(), normals[f], f, keys.data());
        });
    }
    guard.rethrow();
    detail::gather_rsm_view(mesh, lights[batch.view_light[i]], view, keys, threads, parts[i]);
  }
}

}  // namespace

void render_rsm_batch(const MeshView& mesh, const std::vector<Light>& lights, const GridSpec& grid,
                      const RsmParams& params, const RsmSink& sink, Interrupter* interrupter,
                      const RsmBatchParams& batch_params) {
  // The checks of render_rsm (rsm.h), before any work.
  if (params.factor < 1 || params.factor > 16) throw InvalidArgument("rsm factor N must be in [1, 16]");
  if (!(grid.voxel_size > 0) || !std::isfinite(grid.voxel_size) || grid.dims.x < 1 || grid.dims.y < 1 ||
      grid.dims.z < 1)
    throw InvalidArgument("render_rsm: the grid needs voxel_size > 0 and dims >= 1");
  if (params.threads < 0) throw InvalidArgument("threads must be >= 0");
  if (mesh.num_triangles > std::int64_t(std::numeric_limits<std::int32_t>::max()))
    throw InvalidArgument("render_rsm: too many triangles");
  if (!sink) throw InvalidArgument("render_rsm_batch: no sink");
  const int threads = [&] {
    int t = clamp_threads(params.threads);
    return t > 0 ? t : omp_get_max_threads();
  }();
  std::vector<std::vector<RsmView>> views;
  views.reserve(lights.size());
  for (const Light& l : lights) views.push_back(rsm_views(l, grid, params.factor, params.max_texels));
  const std::vector<glm::dvec3> normals = triangle_normals(mesh, threads);
  std::size_t li = 0;
  while (li < lights.size()) {
    check_interrupt(interrupter, double(li) / double(lights.size()));
    Batch b;
    b.first_light = li;
    std::size_t bytes = 0;
    // Lights in order while their texels fit (at least one light): what a batch holds until its
    // lights go to the sink is their texels (44 bytes each, at most one per texel of a view; counted
    // at 40 per view texel, since a view is never all lit).
    while (li < lights.size()) {
      std::size_t need = 0;
      for (const RsmView& v : views[li]) need += 40 * std::size_t(v.w) * std::size_t(v.h);
      if (li > b.first_light && bytes + need > batch_params.max_bytes) break;
      bytes += need;
      for (const RsmView& v : views[li]) {
        b.views.push_back(&v);
        b.view_light.push_back(li);
      }
      ++li;
    }
    b.end_light = li;
    std::vector<std::vector<RsmTexel>> parts;
    run_batch(mesh, lights, b, normals, threads, interrupter, parts);
    std::size_t p = 0;
    for (std::size_t l = b.first_light; l < b.end_light; ++l) {
      std::size_t total = 0, q = p;
      for (; q < parts.size() && b.view_light[q] == l; ++q) total += parts[q].size();
      if (q == p + 1) {  // one view (a sun): its texels as they are, no copy
        sink(l, parts[p]);
        std::vector<RsmTexel>().swap(parts[p++]);
        continue;
      }
      std::vector<RsmTexel> out;
      out.reserve(total);
      for (; p < q; ++p) {
        out.insert(out.end(), parts[p].begin(), parts[p].end());
        std::vector<RsmTexel>().swap(parts[p]);
      }
      sink(l, out);
    }
  }
}

std::vector<std::vector<RsmTexel>> render_rsm_batch(const MeshView& mesh, const std::vector<Light>& lights,
                                                    const GridSpec& grid, const RsmParams& params,
                                                    Interrupter* interrupter) {
  std::vector<std::vector<RsmTexel>> out(lights.size());
  render_rsm_batch(
      mesh, lights, grid, params, [&](std::size_t l, std::vector<RsmTexel>& t) { out[l] = std::move(t); }, interrupter);
  return out;
}

}  // namespace lucent
