#include "lucent/rsm_views.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include "lucent/errors.h"

namespace lucent {
namespace {

constexpr double kMaxFace = double(1 << 30);  // texels on a side; more never fits a budget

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

// Cube-map faces around eye with axes from the basis (e1, e2, n): +-n, +-e1, +-e2. Each face is
// cut to the part the grid projects onto (full face when the grid reaches behind the eye), with
// texel size dt (tan units). keep(axis) may reject a whole face.
template <class Keep>
std::vector<RsmView> cube_views(const glm::dvec3& eye, const glm::dvec3& n, const GridSpec& grid, double dt,
                                Keep&& keep) {
  glm::dvec3 t1, t2;
  basis(n, t1, t2);
  // (e1, e2, d) right-handed for each face.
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
      bx0 = std::min(bx0, x);
      bx1 = std::max(bx1, x);
      by0 = std::min(by0, y);
      by1 = std::max(by1, y);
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
    kx1 = std::min(kx1, kmax);
    ky1 = std::min(ky1, kmax);
    v.x0 = -1 + kx0 * dt;
    v.y0 = -1 + ky0 * dt;
    v.dx = v.dy = dt;
    // A face more than 2^30 texels wide (a tiny dt at extreme voxel sizes) keeps a width that
    // still counts as over any budget, so rsm_views coarsens it, instead of an int overflow that
    // dropped the face silently (issue 17).
    if (!(kx1 - kx0 > 0) || !(ky1 - ky0 > 0)) continue;
    v.w = static_cast<int>(std::min(kx1 - kx0, kMaxFace));
    v.h = static_cast<int>(std::min(ky1 - ky0, kMaxFace));
    views.push_back(v);
  }
  return views;
}

double texel_count(const std::vector<RsmView>& views) {
  double n = 0;
  for (auto& v : views) n += double(v.w) * v.h;
  return n;
}

// Perspective texel size (tan units) for an eye: the footprint at the grid's farthest corner is
// pitch, then coarsened until the views fit in budget texels.
double perspective_dt(const glm::dvec3& eye, const GridSpec& grid, double pitch) {
  double r = 0;
  for (auto& c : grid_corners(grid)) r = std::max(r, glm::length(c - eye));
  return std::min(pitch / std::max(r, 1e-300), 0.5);
}

}  // namespace

// Spot cone as Cycles 3.x evaluates it (spot_attenuation in kernel/light/light.h): the cosine to
// the axis itself, times a smoothstep over the blend zone, zero outside the half angle. The
// spot_smooth width is (1 - cos_half) * blend, in cosine. So a spot is not a masked point light:
// off axis it is dimmer by cos(angle), which the add-on's Cycles renders confirm
// (tests/blender/test_lights_units.py: 0.928 at 22 degrees, 0.802 at 37).
double spot_factor(const Light& l, const glm::dvec3& axis, const glm::dvec3& dir) {
  const double cos_half = std::cos(0.5 * l.spot_angle);
  return spot_cone(glm::dot(dir, axis), cos_half, (1.0 - cos_half) * l.spot_blend);
}

std::vector<RsmView> rsm_views(const Light& light, const GridSpec& grid, int factor, std::size_t max_texels) {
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
      u0 = std::min(u0, glm::dot(c, v.e1));
      u1 = std::max(u1, glm::dot(c, v.e1));
      w0 = std::min(w0, glm::dot(c, v.e2));
      w1 = std::max(w1, glm::dot(c, v.e2));
      s0 = std::min(s0, glm::dot(c, v.d));
    }
    v.o = (s0 - pitch) * v.d;
    v.x0 = u0;
    v.y0 = w0;
    v.dx = v.dy = pitch;
    double w = std::ceil((u1 - u0) / pitch), h = std::ceil((w1 - w0) / pitch);
    // Each side alone too: w * h is NaN for inf * 0, and a NaN passed the test (issue 17).
    if (!(w * h <= budget) || !(w <= budget) || !(h <= budget))
      throw BudgetExceeded("the sun's shadow map needs " + std::to_string(w * h) + " texels, over the budget of " +
                           std::to_string(max_texels) + "; lower the resolution or the RSM factor");
    v.w = std::max(1, static_cast<int>(w));
    v.h = std::max(1, static_cast<int>(h));
    v.flux = rgb * (pitch * pitch);
    v.light_type = 0;
    out.push_back(v);
    return out;
  }
  std::vector<glm::dvec3> eyes;
  glm::dvec3 axis = glm::normalize(
      light.type == LightType::Point && !(glm::length(light.direction) > 0) ? glm::dvec3(0, 0, -1) : light.direction);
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
      total += texel_count(views[e]);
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

}  // namespace lucent
