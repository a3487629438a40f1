// Reflective shadow maps rasterized from the mesh in each light's view (step 2 of Ozawa et al.
// 2016; the RSM itself is Dachsbacher & Stamminger 2005).
//
// Every view is a grid of texels, each one ray: parallel rays for the sun, rays from the light's
// position for the faces of a cube map (point, spot, area samples). Triangles are scattered over
// the texels their projection covers and each covered texel keeps the nearest hit. The depth test
// is an atomic minimum of the key (float bits of t) << 32 | triangle, a total order, so the winner
// of every texel is the same whatever order the threads visit the triangles in: the map is
// deterministic for any thread count.
#include "lucent/rsm.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "lucent/errors.h"
#include "lucent/resources.h"
#include "lucent/rsm_views.h"
#include "populated_allocator.h"
#include "rsm_gather.h"

namespace lucent {

namespace {

constexpr std::uint64_t kEmpty = ~std::uint64_t(0);
// The depth keys of one view: up to max_texels (2^25) of them, 256 MiB. Mapped in huge pages up
// front (populated_allocator.h): faulted in 4 KiB pages they were a third of a full map's time.
using KeyBuffer = std::vector<std::uint64_t, PopulatedAllocator<std::uint64_t>>;
// Loops shorter than this run on the calling thread: a parallel region costs a barrier, which on a
// busy machine (a descheduled worker) can cost more than the loop. Results never depend on it.
constexpr std::int64_t kParallelMin = 1 << 16;

inline void atomic_min(std::uint64_t* slot, std::uint64_t key) {
  std::uint64_t cur = __atomic_load_n(slot, __ATOMIC_RELAXED);
  while (key < cur && !__atomic_compare_exchange_n(slot, &cur, key, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
}

int thread_count(int threads) {
  threads = clamp_threads(threads);
  return threads > 0 ? threads : omp_get_max_threads();
}

// Rasterizes every triangle into the view's key buffer (w*h, kEmpty where nothing is seen).
// Vertices are projected once per view into texel coordinates (texel centres at integers); each
// triangle then tests the texel centres of its bounds with 2D edge functions, inclusive with a
// tolerance of 1e-7 texel so that no centre on a shared edge falls between two triangles, and
// takes its depth from the exact ray-plane hit. A perspective triangle reaching behind the eye is
// clipped to the plane just in front of it first.
void rasterize(const MeshView& mesh, const RsmView& view, int threads, KeyBuffer& keys) {
  keys.assign(static_cast<std::size_t>(view.w) * view.h, kEmpty);
  const std::int64_t nv = mesh.num_vertices;
  std::vector<glm::dvec3> pv(static_cast<std::size_t>(nv));  // texel x, texel y, depth
#pragma omp parallel for schedule(static) num_threads(threads) if (nv > kParallelMin)
  for (std::int64_t i = 0; i < nv; ++i) {
    glm::dvec3 r = mesh.vertex(i) - view.o;
    double x = glm::dot(r, view.e1), y = glm::dot(r, view.e2), z = glm::dot(r, view.d);
    if (!view.ortho) {
      x /= z;
      y /= z;
    }
    pv[i] = {(x - view.x0) / view.dx - 0.5, (y - view.y0) / view.dy - 0.5, z};
  }
  RegionGuard guard(nullptr);
  const double near_z = 1e-9;
  auto texel = [&](int a, int b, std::int64_t f, double t) {
    float tf = static_cast<float>(t);
    std::uint32_t bits;
    std::memcpy(&bits, &tf, sizeof bits);
    atomic_min(&keys[static_cast<std::size_t>(b) * view.w + a], (std::uint64_t(bits) << 32) | std::uint64_t(f));
  };
#pragma omp parallel for schedule(dynamic, 4096) num_threads(threads) if (mesh.num_triangles > kParallelMin / 4)
  for (std::int64_t f = 0; f < mesh.num_triangles; ++f) {
    guard.run([&] {
      const std::int32_t* tri = mesh.triangles + 3 * f;
      const glm::dvec3 &p0 = pv[tri[0]], &p1 = pv[tri[1]], &p2 = pv[tri[2]];
      bool clipped = !view.ortho && (p0.z < near_z || p1.z < near_z || p2.z < near_z);
      if (!clipped) {
        double lo_x = std::min({p0.x, p1.x, p2.x}), hi_x = std::max({p0.x, p1.x, p2.x});
        double lo_y = std::min({p0.y, p1.y, p2.y}), hi_y = std::max({p0.y, p1.y, p2.y});
        // Bounds compared as doubles before any cast: far or huge coordinates (1e30) would
        // overflow int (issue 17). Once inside [0, w-1] x [0, h-1] the casts are exact.
        double fa0 = std::max(0.0, std::ceil(lo_x - 1e-7)), fb0 = std::max(0.0, std::ceil(lo_y - 1e-7));
        double fa1 = std::min(double(view.w - 1), std::floor(hi_x + 1e-7));
        double fb1 = std::min(double(view.h - 1), std::floor(hi_y + 1e-7));
        if (!(fa0 <= fa1) || !(fb0 <= fb1)) return;  // no texel centre: the usual case for small triangles
        int a0 = int(fa0), b0 = int(fb0), a1 = int(fa1), b1 = int(fb1);
        double area = (p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x);
        if (!(area != 0.0)) return;  // edge-on: it carries no flux
        const glm::dvec2 q[3] = {{p0.x, p0.y},
                                 area > 0 ? glm::dvec2(p1.x, p1.y) : glm::dvec2(p2.x, p2.y),
                                 area > 0 ? glm::dvec2(p2.x, p2.y) : glm::dvec2(p1.x, p1.y)};
        double tol[3];
        for (int e = 0; e < 3; ++e) tol[e] = -1e-7 * glm::length(q[(e + 1) % 3] - q[e]);
        glm::dvec3 v0 = mesh.vertex(tri[0]);
        glm::dvec3 n = glm::cross(mesh.vertex(tri[1]) - v0, mesh.vertex(tri[2]) - v0);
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
            if (t > 0.0 && std::isfinite(t)) texel(a, b, f, t);
          }
        return;
      }
      glm::dvec3 v[3] = {mesh.vertex(tri[0]), mesh.vertex(tri[1]), mesh.vertex(tri[2])};
      glm::dvec3 n = glm::cross(v[1] - v[0], v[2] - v[0]);
      if (!(glm::length(n) > 0.0)) return;  // degenerate: skipped (issue 2, step 1)
      // Clipped to depth >= near_z (Sutherland-Hodgman against one plane): a convex polygon of 3 or
      // 4 vertices, projected to texel coordinates and tested like a triangle.
      glm::dvec2 poly[4];
      int m = 0;
      auto add = [&](const glm::dvec3& p) {
        glm::dvec3 r = p - view.o;
        double z = glm::dot(r, view.d);
        poly[m++] = {(glm::dot(r, view.e1) / z - view.x0) / view.dx - 0.5,
                     (glm::dot(r, view.e2) / z - view.y0) / view.dy - 0.5};
      };
      double z[3] = {p0.z, p1.z, p2.z};
      if (z[0] < near_z && z[1] < near_z && z[2] < near_z) return;
      for (int i = 0; i < 3; ++i) {
        int j = (i + 1) % 3;
        if (z[i] >= near_z) add(v[i]);
        if ((z[i] >= near_z) != (z[j] >= near_z)) add(v[i] + (v[j] - v[i]) * ((near_z - z[i]) / (z[j] - z[i])));
      }
      double lo_x = INFINITY, lo_y = INFINITY, hi_x = -INFINITY, hi_y = -INFINITY;
      double area = 0;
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
          if (t > 0.0 && std::isfinite(t)) texel(a, b, f, t);
        }
    });
  }
  guard.rethrow();
}

// RsmView::solid_angle with each corner's F computed once: the rows of corners below and above
// the current texel row, filled when first asked (NaN = not yet). Moving to the next row keeps the
// shared one. A texel needs four atan2 alone; in a lit run of texels this is one per texel, and the
// values are the same bits, since a corner's F depends only on its lattice coordinates.
class CornerRows {
 public:
  explicit CornerRows(const RsmView& v) : v_(v) {}
  double solid_angle(int a, int b) {
    if (lo_.empty()) {
      lo_.assign(static_cast<std::size_t>(v_.w) + 1, kUnset);
      hi_.assign(lo_.size(), kUnset);
    } else if (b == row_ + 1) {
      lo_.swap(hi_);
      std::fill(hi_.begin(), hi_.end(), kUnset);
    } else if (b != row_) {
      std::fill(lo_.begin(), lo_.end(), kUnset);
      std::fill(hi_.begin(), hi_.end(), kUnset);
    }
    row_ = b;
    const double ya = v_.y0 + b * v_.dy, yb = v_.y0 + (b + 1) * v_.dy;
    return at(hi_, a + 1, yb) - at(hi_, a, yb) - at(lo_, a + 1, ya) + at(lo_, a, ya);
  }

 private:
  static constexpr double kUnset = std::numeric_limits<double>::quiet_NaN();
  double at(std::vector<double>& r, int a, double y) {
    double& s = r[static_cast<std::size_t>(a)];
    if (std::isnan(s)) s = RsmView::corner_integral(v_.x0 + a * v_.dx, y);
    return s;
  }
  const RsmView& v_;
  int row_ = -2;
  std::vector<double> lo_, hi_;
};

// Turns the winners of one view into texels; weight(dir, a, b, corners) gives the RGB flux of
// texel (a, b) whose ray travels along dir (0 drops it), drawing its solid angle from corners. Rows
// are gathered in parallel chunks and concatenated in row order.
template <class Weight>
void gather(const MeshView& mesh, const RsmView& view, const KeyBuffer& keys, int threads, Weight&& weight,
            std::vector<RsmTexel>& out) {
  const int chunk_rows = 16;
  const int chunks = (view.h + chunk_rows - 1) / chunk_rows;
  std::vector<std::vector<RsmTexel>> parts(chunks);
  RegionGuard guard(nullptr);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) if (double(view.w) * view.h > kParallelMin)
  for (int c = 0; c < chunks; ++c) {
    guard.run([&] {
      CornerRows corners(view);
      for (int b = c * chunk_rows; b < std::min(view.h, (c + 1) * chunk_rows); ++b)
        for (int a = 0; a < view.w; ++a) {
          std::uint64_t key = keys[static_cast<std::size_t>(b) * view.w + a];
          if (key == kEmpty) continue;
          auto f = static_cast<std::int64_t>(key & 0xffffffffu);
          const std::int32_t* tri = mesh.triangles + 3 * f;
          glm::dvec3 v0 = mesh.vertex(tri[0]), v1 = mesh.vertex(tri[1]), v2 = mesh.vertex(tri[2]);
          glm::dvec3 n = glm::normalize(glm::cross(v1 - v0, v2 - v0));
          glm::dvec3 ro = view.ray_origin(a, b), rd = view.ray_dir(a, b);
          double dn = glm::dot(n, rd);
          if (dn > 0) {
            n = -n;
            dn = -dn;
          }                         // the normal faces the light
          if (!(dn < 0)) continue;  // a ray in the triangle's plane carries no flux
          glm::dvec3 flux = weight(rd, a, b, corners);
          if (!(flux.x > 0 || flux.y > 0 || flux.z > 0)) continue;
          double t = glm::dot(n, v0 - ro) / dn;  // exact plane hit, not the float key
          const glm::dvec3 hit = ro + t * rd;
          // Texels are float32: a flux or a position past its range (a scene a trillion times too
          // large, an absurd power) is refused here rather than turned into inf, then NaN.
          const double largest = std::max({std::abs(hit.x), std::abs(hit.y), std::abs(hit.z), flux.x, flux.y, flux.z});
          if (!(largest <= double(std::numeric_limits<float>::max())))
            throw InvalidArgument(
                "a shadow-map texel's flux or position does not fit float32: the scene's scale "
                "or the light's power is out of range");
          RsmTexel tx;
          tx.position = glm::vec3(hit);
          tx.normal = glm::vec3(n);
          tx.flux = glm::vec3(flux);
          tx.cos_theta = static_cast<float>(-dn);
          tx.triangle = static_cast<std::int32_t>(f);
          parts[c].push_back(tx);
        }
    });
  }
  guard.rethrow();
  std::size_t total = out.size();
  for (auto& p : parts) total += p.size();
  if (total > out.capacity()) out.reserve(std::max(total, 2 * out.capacity()));  // geometric: many views
  for (auto& p : parts) out.insert(out.end(), p.begin(), p.end());
}

}  // namespace

std::vector<RsmTexel> render_rsm(const MeshView& mesh, const Light& light, const GridSpec& grid,
                                 const RsmParams& params, Interrupter* interrupter) {
  if (params.factor < 1 || params.factor > 16) throw InvalidArgument("rsm factor N must be in [1, 16]");
  if (!(grid.voxel_size > 0) || !std::isfinite(grid.voxel_size) || grid.dims.x < 1 || grid.dims.y < 1 ||
      grid.dims.z < 1)
    throw InvalidArgument("render_rsm: the grid needs voxel_size > 0 and dims >= 1");
  if (params.threads < 0) throw InvalidArgument("threads must be >= 0");
  if (mesh.num_triangles > std::int64_t(std::numeric_limits<std::int32_t>::max()))
    throw InvalidArgument("render_rsm: too many triangles");
  const int threads = thread_count(params.threads);
  std::vector<RsmTexel> out;
  KeyBuffer keys;
  // The views (rsm_views.h) are shared with the GPU rasterizer, so both see the same texels.
  const std::vector<RsmView> views = rsm_views(light, grid, params.factor, params.max_texels);
  for (std::size_t i = 0; i < views.size(); ++i) {
    const RsmView& v = views[i];
    check_interrupt(interrupter, double(i) / double(views.size()));
    rasterize(mesh, v, threads, keys);
    gather(
        mesh, v, keys, threads,
        [&](const glm::dvec3& dir, int a, int b, CornerRows& corners) {
          if (v.ortho) return v.flux;  // E * texel cross-section, W
          // The cone or the emitter's cosine first: a texel outside it costs no solid angle.
          double w = 1.0;
          if (light.type == LightType::Spot) w = v.cone(dir);
          if (light.type == LightType::Area) w = std::max(0.0, glm::dot(dir, v.axis));  // Lambert emitter
          if (!(w > 0)) return glm::dvec3(0.0);
          return v.flux * (corners.solid_angle(a, b) * w);  // I * dOmega, W (flux holds I per eye)
        },
        out);
  }
  return out;
}

// The batched maps' gather (rsm_gather.h, rsm_batch.cpp). The flux per texel is render_rsm's own,
// written out again here so that render_rsm stays as it is: keep the two in step (the RsmBatch tests,
// tests/native/test_rsm_batch.cpp and tests/python/test_rsm_batch.py, compare them bit for bit).
void detail::gather_rsm_view(const MeshView& mesh, const Light& light, const RsmView& v, const RsmKeyBuffer& keys,
                             int threads, std::vector<RsmTexel>& out) {
  gather(
      mesh, v, keys, threads,
      [&](const glm::dvec3& dir, int a, int b, CornerRows& corners) {
        if (v.ortho) return v.flux;  // E * texel cross-section, W
        double w = 1.0;              // the cone or the emitter's cosine first, as render_rsm
        if (light.type == LightType::Spot) w = v.cone(dir);
        if (light.type == LightType::Area) w = std::max(0.0, glm::dot(dir, v.axis));  // Lambert emitter
        if (!(w > 0)) return glm::dvec3(0.0);
        return v.flux * (corners.solid_angle(a, b) * w);  // I * dOmega, W (flux holds I per eye)
      },
      out);
}

}  // namespace lucent
