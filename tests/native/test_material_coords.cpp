#include "lucent/material_coords.h"

#include <gtest/gtest.h>

#include <cmath>

#include "lucent/errors.h"
#include "lucent/voxelize.h"
#include "voxel_test_meshes.h"

namespace lucent {
namespace {

// A rigid motion maps every triangle frame onto its rest frame exactly, so every voxel (surface or
// deep inside) must come back to the rest point of its centre.
TEST(MaterialCoords, RigidMotionIsInvertedExactly) {
  auto rest = testing::uv_sphere(0.5, 24, 12);
  const double s = 1.0, ang = 0.6;
  const glm::dvec3 t(0.3, -1.2, 2.0);
  glm::dmat3 R(1.0);
  R[0] = {std::cos(ang), std::sin(ang), 0};
  R[1] = {-std::sin(ang), std::cos(ang), 0};
  testing::TestMesh def = rest;
  for (std::size_t v = 0; v < def.vertices.size(); v += 3) {
    glm::dvec3 p(rest.vertices[v], rest.vertices[v + 1], rest.vertices[v + 2]);
    glm::dvec3 q = s * (R * p) + t;
    for (int c = 0; c < 3; ++c) def.vertices[v + c] = float(q[c]);
  }
  VoxelizeParams p;
  p.resolution = 24;
  SolidGrid g = voxelize(def.view(), p);
  const std::vector<std::uint8_t> mask = testing::medium_mask(g);
  SurfaceMap map = map_to_surface(def.view(), g.spec, mask.data());
  std::vector<float> mc = material_coords(def.view(), rest.vertices.data(), map, g.spec);
  std::size_t n = 0;
  double worst = 0;
  for (int i = 0; i < g.spec.dims.x; ++i)
    for (int j = 0; j < g.spec.dims.y; ++j)
      for (int k = 0; k < g.spec.dims.z; ++k) {
        std::size_t v = g.spec.index(i, j, k);
        if (!mask[v]) continue;
        glm::dvec3 want = glm::transpose(R) * ((g.spec.centre(i, j, k) - t) / s);
        glm::dvec3 got(mc[3 * v], mc[3 * v + 1], mc[3 * v + 2]);
        worst = std::max(worst, glm::length(got - want));
        ++n;
      }
  EXPECT_GT(n, 2000u);
  EXPECT_LT(worst, 1e-4) << "rest-space error, metres (rest radius 0.5)";
}

// An in-plane stretch of a box along x (the deformed box is twice as long) is affine on every side
// triangle and keeps the thickness: voxels mapped through the side faces return to (x / 2, y, z).
TEST(MaterialCoords, StretchIsUndoneOnTheSurfaceFrames) {
  const float lo[3] = {0.f, 0.f, 0.f}, hi[3] = {1.f, 0.5f, 0.5f};
  const float lo2[3] = {0.f, 0.f, 0.f}, hi2[3] = {2.f, 0.5f, 0.5f};
  auto rest = testing::box_mesh(lo, hi), def = testing::box_mesh(lo2, hi2);
  VoxelizeParams p;
  p.resolution = 32;
  SolidGrid g = voxelize(def.view(), p);
  std::vector<std::uint8_t> mask(g.spec.count());
  for (std::size_t v = 0; v < mask.size(); ++v) mask[v] = g.solid[v];
  SurfaceMap map = map_to_surface(def.view(), g.spec, mask.data());
  std::vector<float> mc = material_coords(def.view(), rest.vertices.data(), map, g.spec);
  std::size_t n = 0;
  for (int i = 0; i < g.spec.dims.x; ++i)
    for (int j = 0; j < g.spec.dims.y; ++j)
      for (int k = 0; k < g.spec.dims.z; ++k) {
        std::size_t v = g.spec.index(i, j, k);
        if (!mask[v]) continue;
        glm::dvec3 c = g.spec.centre(i, j, k);
        // Voxels whose frame is a side face (y or z = const) see the stretch exactly; those mapped
        // through an end cap (x = const) keep their depth unscaled, so compare only mid-length ones.
        if (c.x < 0.3 || c.x > 1.7) continue;
        EXPECT_NEAR(mc[3 * v], c.x / 2, 1e-5);
        EXPECT_NEAR(mc[3 * v + 1], c.y, 1e-5);
        EXPECT_NEAR(mc[3 * v + 2], c.z, 1e-5);
        ++n;
      }
  EXPECT_GT(n, 200u);
}

TEST(MaterialCoords, NanRestPositionIsAClearError) {
  const float lo[3] = {0.f, 0.f, 0.f}, hi[3] = {1.f, 1.f, 1.f};
  auto box = testing::box_mesh(lo, hi);
  VoxelizeParams p;
  p.resolution = 8;
  SolidGrid g = voxelize(box.view(), p);
  SurfaceMap map = map_to_surface(box.view(), g.spec, g.solid.data());
  auto rest = box.vertices;
  rest[3 * 4 + 1] = std::nanf("");
  EXPECT_THROW(material_coords(box.view(), rest.data(), map, g.spec), InvalidArgument);
}

}  // namespace
}  // namespace lucent
