// The views a light's reflective shadow map is rasterized in (rsm.h): which projection, which cube
// faces, their bounds on the grid and their texel size, within a texel budget. One set-up serves
// the CPU rasterizer (rsm.cpp) and the GPU one (gpu/gpu_rsm.cpp), so both rasterize exactly the
// same texel lattice.
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include <glm/glm.hpp>

#include "lucent/grid.h"
#include "lucent/lights.h"

namespace lucent {

// The spot cone at cosine c to the axis (spot_factor below): zero outside the half angle, c itself
// inside, times a smoothstep over the blend zone of width smooth (in cosine).
inline double spot_cone(double c, double cos_half, double smooth) {
  if (c <= cos_half) return 0.0;
  const double t = c - cos_half;
  if (smooth > 0 && t < smooth) {
    const double s = t / smooth;
    return c * s * s * (3.0 - 2.0 * s);
  }
  return c;
}

// One view: texel (a, b) has its ray from origin(a, b) along dir(a, b).
struct RsmView {
  bool ortho = true;
  glm::dvec3 o{0.0};                                // ortho: corner of the projection plane; perspective: the eye
  glm::dvec3 e1{1, 0, 0}, e2{0, 1, 0}, d{0, 0, 1};  // orthonormal basis, d looks along the rays
  double x0 = 0, y0 = 0;                            // lower corner of the texel grid (ortho: metres; perspective: tan)
  double dx = 1, dy = 1;                            // texel size (ortho: metres; perspective: tan units at depth 1)
  int w = 0, h = 0;                                 // texels
  // What a texel carries. Sun: flux is E * pitch^2, the W through each texel. Perspective: flux is
  // the intensity per eye, W/sr; a texel carries flux * solid_angle, times the spot's cone or the
  // area emitter's cosine about axis.
  glm::dvec3 flux{0.0};
  int light_type = 0;  // LightType as an int
  glm::dvec3 axis{0, 0, -1};
  double cos_half = -1, smooth = 0;  // spot cone: cos of the half angle, blend width in cosine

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
  // The corners are the lattice x0 + i dx, y0 + j dy, so neighbouring texels share their F values
  // bit for bit (rsm.cpp's gather computes each corner once per row).
  static double corner_integral(double x, double y) { return std::atan2(x * y, std::sqrt(1.0 + x * x + y * y)); }
  double solid_angle(int a, int b) const {
    double xa = x0 + a * dx, xb = x0 + (a + 1) * dx, ya = y0 + b * dy, yb = y0 + (b + 1) * dy;
    return corner_integral(xb, yb) - corner_integral(xa, yb) - corner_integral(xb, ya) + corner_integral(xa, ya);
  }
  // The spot cone of spot_factor with this view's cos_half and smooth, computed once per view.
  double cone(const glm::dvec3& dir) const { return spot_cone(glm::dot(dir, axis), cos_half, smooth); }
};

// The views of light over grid at texel pitch voxel_size / factor, at most max_texels texels in all:
// one orthographic view for a sun (BudgetExceeded past the budget), cube faces cut to the grid for
// point, spot and area samples (coarsened by sqrt 2 until they fit). Empty for a black light.
std::vector<RsmView> rsm_views(const Light& light, const GridSpec& grid, int factor, std::size_t max_texels);

// Spot cone as Cycles 3.x evaluates it, for a ray along dir from a spot with this axis.
double spot_factor(const Light& light, const glm::dvec3& axis, const glm::dvec3& dir);

}  // namespace lucent
