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

namespace lucent {

namespace {

constexpr std::uint64_t kEmpty = ~std::uint64_t(0);
// Loops shorter than this run on the calling thread: a parallel region costs a barrier, which on a
// busy machine (a descheduled worker) can cost more than the loop. Results never depend on it.
constexpr std::int64_t kParallelMin = 1 << 16;

// One view: texel (a, b) has its ray from origin(a, b) along dir(a, b).
struct View {
  bool ortho = true;
  glm::dvec3 o{0.0};             // ortho: corner of the projection plane; perspective: the eye
  glm::dvec3 e1{1, 0, 0}, e2{0, 1, 0}, d{0, 0, 1};  // orthonormal basis, d looks along the rays
  double x0 = 0, y0 = 0;         // lower corner of the texel grid (ortho: metres; perspective: tan)
  double dx = 1, dy = 1;         // texel size (ortho: metres; perspective: tan units at depth 1)
  int w = 0, h = 0;              // texels

  glm::dvec3 ray_origin(int a, int b) const {
    if (!ortho) return o;
    return o + (x0 + (a + 0.5) * dx) * e1 + (y0 + (b + 0.5) * dy) * e2;
  }
  glm::dvec3 ray_dir(int a, int b) const {
    if (ortho) return d;
    return glm::normalize((x0 + (a + 0.5) * dx) * e1 + (y0 + (b + 0.5) * dy) * e2 + d);
  }
  // Solid angle of a perspective texel, exact: the integral of dA / (1 + x^2 + y^2)^{3/2} over the
  // texel on the plane at depth 1 is F(x1,y1) - F(x0,y1) - F(x1,y0) + F(x0,y0) with
  // F(x, y) = atan(x y / sqrt(1 + x^2 + y^2)); the six faces of a cube sum to 4 pi.
  double solid_angle(int a, int b) const {
    auto F = [](double x, double y) { return std::atan2(x * y, std::sqrt(1.0 + x * x + y * y)); };
    double xa = x0 + a * dx, xb = xa + dx, ya = y0 + b * dy, yb = ya + dy;
    return F(xb, yb) - F(xa, yb) - F(xb, ya) + F(xa, ya);
  }
};

// Any unit vector's two orthonormal complements (Duff et al. 2017, "Building an orthonormal basis,
// revisited"), so that e1 x e2 = n.
void basis(const glm::dvec3& n, glm::dvec3& e1, glm::dvec3& e2) {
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

inline void atomic_min(std::uint64_t* slot, std::uint64_t key) {
  std::uint64_t cur = __atomic_load_n(slot, __ATOMIC_RELAXED);
  while (key < cur && !__atomic_compare_exchange_n(slot, &cur, key, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
}

int thread_count(int threads) { return threads > 0 ? threads : omp_get_max_threads(); }

// Rasterizes every triangle into the view's key buffer (w*h, kEmpty where nothing is seen).
// Vertices are projected once per view into texel coordinates (texel centres at integers); each
// triangle then tests the texel centres of its bounds with 2D edge functions, inclusive with a
// tolerance of 1e-7 texel so that no centre on a shared edge falls between two triangles, and
// takes its depth from the exact ray-plane hit. A perspective triangle reaching behind the eye is
// clipped to the plane just in front of it first.
void rasterize(const MeshView& mesh, const View& view, int threads, std::vector<std::uint64_t>& keys) {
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
        int a0 = static_cast<int>(std::max(0.0, std::ceil(lo_x - 1e-7)));
        int b0 = static_cast<int>(std::max(0.0, std::ceil(lo_y - 1e-7)));
        double fa1 = std::min(double(view.w - 1), std::floor(hi_x + 1e-7));
        double fb1 = std::min(double(view.h - 1), std::floor(hi_y + 1e-7));
        if (!(a0 <= fa1) || !(b0 <= fb1)) return;  // no texel centre: the usual case for small triangles
        int a1 = int(fa1), b1 = int(fb1);
        double area = (p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x);
        if (!(area != 0.0)) return;  // edge-on: it carries no flux
        const glm::dvec2 q[3] = {{p0.x, p0.y}, area > 0 ? glm::dvec2(p1.x, p1.y) : glm::dvec2(p2.x, p2.y),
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
        poly[m++] = {(glm::dot(r, view.e1) / z - view.x0) / view.dx - 0.5, (glm::dot(r, view.e2) / z - view.y0) / view.dy - 0.5};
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
        lo_x = std::min(lo_x, u.x); hi_x = std::max(hi_x, u.x);
        lo_y = std::min(lo_y, u.y); hi_y = std::max(hi_y, u.y);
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

// Turns the winners of one view into texels; weight(dir, a, b) gives the RGB flux of texel (a, b)
// whose ray travels along dir (0 drops it). Rows are gathered in parallel chunks and concatenated
// in row order.
template <class Weight>
void gather(const MeshView& mesh, const View& view, const std::vector<std::uint64_t>& keys, int threads,
            Weight&& weight, std::vector<RsmTexel>& out) {
  const int chunk_rows = 16;
  const int chunks = (view.h + chunk_rows - 1) / chunk_rows;
  std::vector<std::vector<RsmTexel>> parts(chunks);
  RegionGuard guard(nullptr);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) if (double(view.w) * view.h > kParallelMin)
  for (int c = 0; c < chunks; ++c) {
    guard.run([&] {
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
          if (dn > 0) { n = -n; dn = -dn; }  // the normal faces the light
          if (!(dn < 0)) continue;            // a ray in the triangle's plane carries no flux
          glm::dvec3 flux = weight(rd, a, b);
          if (!(flux.x > 0 || flux.y > 0 || flux.z > 0)) continue;
          double t = glm::dot(n, v0 - ro) / dn;  // exact plane hit, not the float key
          RsmTexel tx;
          tx.position = glm::vec3(ro + t * rd);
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

// Cube-map faces around eye with axes from the basis (e1, e2, n): +-n, +-e1, +-e2. Each face is
// cut to the part the grid projects onto (full face when the grid reaches behind the eye), with
// texel size dt (tan units). keep(axis) may reject a whole face.
template <class Keep>
std::vector<View> cube_views(const glm::dvec3& eye, const glm::dvec3& n, const GridSpec& grid, double dt, Keep&& keep) {
  glm::dvec3 t1, t2;
  basis(n, t1, t2);
  // (e1, e2, d) right-handed for each face.
  const glm::dvec3 faces[6][3] = {{t1, t2, n},  {t2, t1, -n}, {t2, n, t1},
                                  {n, t2, -t1}, {n, t1, t2},  {t1, n, -t2}};
  auto corners = grid_corners(grid);
  std::vector<View> views;
  for (auto& f : faces) {
    View v;
    v.ortho = false;
    v.o = eye;
    v.e1 = f[0];
    v.e2 = f[1];
    v.d = f[2];
    if (!keep(v.d)) continue;
    // Bounds of the grid box's projection: its corners in front of the eye, plus the points where
    // its 12 edges cross the plane just in front of it (what reaches behind the eye is clipped away;
    // those crossings project far out, towards the face's edges, as they should).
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
    if (!(lo_x < hi_x) || !(lo_y < hi_y)) continue;  // the grid is not in this face
    // Snap to the face's global texel lattice (-1 + k dt), so faces meet without gaps.
    double kx0 = std::floor((lo_x + 1) / dt), kx1 = std::ceil((hi_x + 1) / dt);
    double ky0 = std::floor((lo_y + 1) / dt), ky1 = std::ceil((hi_y + 1) / dt);
    double kmax = std::ceil(2.0 / dt);
    kx1 = std::min(kx1, kmax); ky1 = std::min(ky1, kmax);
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

double texel_count(const std::vector<View>& views) {
  double n = 0;
  for (auto& v : views) n += double(v.w) * v.h;
  return n;
}

// Spot cone as Cycles 3.x evaluates it (spot_attenuation in kernel/light/light.h): the cosine to
// the axis itself, times a smoothstep over the blend zone, zero outside the half angle. The
// spot_smooth width is (1 - cos_half) * blend, in cosine. So a spot is not a masked point light:
// off axis it is dimmer by cos(angle), which the add-on's Cycles renders confirm
// (tests/blender/test_lights_units.py: 0.928 at 22 degrees, 0.802 at 37).
double spot_factor(const Light& l, const glm::dvec3& axis, const glm::dvec3& dir) {
  double cos_half = std::cos(0.5 * l.spot_angle);
  double c = glm::dot(dir, axis);
  if (c <= cos_half) return 0.0;
  double smooth = (1.0 - cos_half) * l.spot_blend;
  double t = c - cos_half;
  if (smooth > 0 && t < smooth) {
    double s = t / smooth;
    return c * s * s * (3.0 - 2.0 * s);
  }
  return c;
}

// Perspective texel size (tan units) for an eye: the footprint at the grid's farthest corner is
// pitch, then coarsened until the views fit in budget texels.
double perspective_dt(const glm::dvec3& eye, const GridSpec& grid, double pitch) {
  double r = 0;
  for (auto& c : grid_corners(grid)) r = std::max(r, glm::length(c - eye));
  return std::min(pitch / std::max(r, 1e-300), 0.5);
}

}  // namespace

std::vector<RsmTexel> render_rsm(const MeshView& mesh, const Light& light, const GridSpec& grid,
                                 const RsmParams& params, Interrupter* interrupter) {
  if (params.factor < 1 || params.factor > 16) throw InvalidArgument("rsm factor N must be in [1, 16]");
  if (!(grid.voxel_size > 0) || !std::isfinite(grid.voxel_size) || grid.dims.x < 1 || grid.dims.y < 1 || grid.dims.z < 1)
    throw InvalidArgument("render_rsm: the grid needs voxel_size > 0 and dims >= 1");
  if (params.threads < 0) throw InvalidArgument("threads must be >= 0");
  if (mesh.num_triangles > std::int64_t(std::numeric_limits<std::int32_t>::max()))
    throw InvalidArgument("render_rsm: too many triangles");
  const int threads = thread_count(params.threads);
  const double pitch = grid.voxel_size / params.factor;
  const double budget = static_cast<double>(params.max_texels);
  std::vector<RsmTexel> out;
  std::vector<std::uint64_t> keys;
  const glm::dvec3 rgb = light.color * light.strength;
  if (!(rgb.x > 0 || rgb.y > 0 || rgb.z > 0)) return out;  // a black light lights nothing

  if (light.type == LightType::Sun) {
    View v;
    v.d = glm::normalize(light.direction);
    basis(v.d, v.e1, v.e2);
    double u0 = INFINITY, u1 = -INFINITY, w0 = INFINITY, w1 = -INFINITY, s0 = INFINITY;
    for (auto& c : grid_corners(grid)) {
      u0 = std::min(u0, glm::dot(c, v.e1)); u1 = std::max(u1, glm::dot(c, v.e1));
      w0 = std::min(w0, glm::dot(c, v.e2)); w1 = std::max(w1, glm::dot(c, v.e2));
      s0 = std::min(s0, glm::dot(c, v.d));
    }
    // The plane sits one pitch before the grid, so every ray starts outside the object.
    v.o = (s0 - pitch) * v.d;
    v.x0 = u0;
    v.y0 = w0;
    v.dx = v.dy = pitch;
    double w = std::ceil((u1 - u0) / pitch), h = std::ceil((w1 - w0) / pitch);
    if (w * h > budget)
      throw BudgetExceeded("the sun's shadow map needs " + std::to_string(static_cast<long long>(w * h)) +
                           " texels, over the budget of " + std::to_string(params.max_texels) +
                           "; lower the resolution or the RSM factor");
    v.w = std::max(1, static_cast<int>(w));
    v.h = std::max(1, static_cast<int>(h));
    check_interrupt(interrupter, 0.0);
    rasterize(mesh, v, threads, keys);
    const glm::dvec3 flux = rgb * (pitch * pitch);  // E * texel cross-section, W
    gather(mesh, v, keys, threads, [&](const glm::dvec3&, int, int) { return flux; }, out);
    return out;
  }

  // Point-like eyes: one for point and spot, area_samples^2 for an area light.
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

  // Face selection: a spot keeps faces that can meet its cone (a face spans up to acos(1/sqrt 3)
  // from its axis), an area sample drops the face behind the emitter.
  const double face_half = std::acos(1.0 / std::sqrt(3.0));
  auto keep = [&](const glm::dvec3& d) {
    double ang = std::acos(std::clamp(glm::dot(d, axis), -1.0, 1.0));
    if (light.type == LightType::Spot) return ang - face_half < 0.5 * light.spot_angle + 1e-9;
    if (light.type == LightType::Area) return ang < M_PI - 1e-6;
    return true;
  };

  // One texel size for all eyes, coarsened (x sqrt 2 per try) until everything fits the budget.
  double dt = INFINITY;
  for (auto& e : eyes) dt = std::min(dt, perspective_dt(e, grid, pitch));
  std::vector<std::vector<View>> views(eyes.size());
  for (int tries = 0;; ++tries) {
    // 2/dt texels exactly per face, so neighbouring faces share their edge and solid angles sum to 4 pi.
    dt = 2.0 / std::ceil(2.0 / dt - 1e-9);
    double total = 0;
    for (std::size_t e = 0; e < eyes.size(); ++e) {
      views[e] = cube_views(eyes[e], axis, grid, dt, keep);
      total += texel_count(views[e]);
    }
    if (total <= budget) break;
    if (tries > 60) throw BudgetExceeded("render_rsm: the light's cube map does not fit the texel budget");
    dt *= std::sqrt(2.0);
  }

  std::size_t done = 0, all = 0;
  for (auto& vs : views) all += vs.size();
  for (std::size_t e = 0; e < eyes.size(); ++e)
    for (const View& v : views[e]) {
      check_interrupt(interrupter, all ? double(done++) / all : 0.0);
      rasterize(mesh, v, threads, keys);
      gather(mesh, v, keys, threads,
             [&](const glm::dvec3& dir, int a, int b) {
               double w = v.solid_angle(a, b) * per_eye;  // I * dOmega, W
               if (light.type == LightType::Spot) w *= spot_factor(light, axis, dir);
               if (light.type == LightType::Area) w *= std::max(0.0, glm::dot(dir, axis));  // Lambert emitter
               return rgb * w;
             },
             out);
    }
  return out;
}

}  // namespace lucent
