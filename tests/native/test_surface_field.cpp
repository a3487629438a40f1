#include "lucent/surface_field.h"

#include <gtest/gtest.h>

#include <omp.h>

#include <algorithm>
#include <cmath>

#include "lucent/errors.h"
#include "lucent/voxelize.h"
#include "voxel_test_meshes.h"

namespace lucent {
namespace {

TEST(SurfaceField, ClosestBarycentricCoversEveryVoronoiRegion) {
  glm::dvec3 a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  glm::dvec3 w = closest_barycentric({0.25, 0.25, 3.0}, a, b, c);  // above the face
  EXPECT_NEAR(w.x, 0.5, 1e-12);
  EXPECT_NEAR(w.y, 0.25, 1e-12);
  EXPECT_NEAR(w.z, 0.25, 1e-12);
  w = closest_barycentric({-1, -1, 0}, a, b, c);  // beyond vertex a
  EXPECT_EQ(w, glm::dvec3(1, 0, 0));
  w = closest_barycentric({2, -0.5, 0}, a, b, c);  // beyond vertex b
  EXPECT_EQ(w, glm::dvec3(0, 1, 0));
  w = closest_barycentric({0.5, -2, 1}, a, b, c);  // beyond edge ab, at its midpoint
  EXPECT_NEAR(w.x, 0.5, 1e-12);
  EXPECT_NEAR(w.y, 0.5, 1e-12);
  EXPECT_NEAR(w.z, 0.0, 1e-12);
  w = closest_barycentric({1, 1, 0}, a, b, c);  // beyond edge bc
  EXPECT_NEAR(w.x, 0.0, 1e-12);
  EXPECT_NEAR(w.y, 0.5, 1e-12);
}

// A linear attribute (value = x) carried into a long box: barycentric blending reproduces a
// linear field on every face, so a surface voxel reads the x of its closest surface point (within
// half a voxel diagonal of its centre); away from the end caps an interior voxel's nearest surface
// voxel (in BFS steps) lies straight across in y or z, so it reads its own x within that bound too.
TEST(SurfaceField, LinearAttributeIsCarriedInward) {
  const float lo[3] = {0.f, 0.f, 0.f}, hi[3] = {2.f, 0.5f, 0.5f};
  auto box = testing::box_mesh(lo, hi);
  VoxelizeParams p;
  p.resolution = 40;
  SolidGrid g = voxelize(box.view(), p);
  const std::vector<std::uint8_t> mask = testing::medium_mask(g);
  SurfaceMap map = map_to_surface(box.view(), g.spec, mask.data());
  std::vector<float> values;
  for (std::size_t i = 0; i < box.vertices.size(); i += 3) values.push_back(box.vertices[i]);
  std::vector<float> f = carry_vertex_field(box.view(), map, g.spec, values.data(), 1, -1.f);
  const double h = g.spec.voxel_size;
  std::size_t checked = 0;
  for (int i = 0; i < g.spec.dims.x; ++i)
    for (int j = 0; j < g.spec.dims.y; ++j)
      for (int k = 0; k < g.spec.dims.z; ++k) {
        std::size_t v = g.spec.index(i, j, k);
        if (!mask[v]) {
          EXPECT_EQ(f[v], -1.f);
          continue;
        }
        ASSERT_GE(map.triangle[v], 0);
        double x = g.spec.centre(i, j, k).x;
        if (x < 0.3 || x > 1.7) continue;
        EXPECT_NEAR(f[v], x, 0.87 * h) << "voxel " << i << "," << j << "," << k;
        ++checked;
      }
  EXPECT_GT(checked, 1000u);
}

// More than 4096 triangles runs the surface pass in parallel: the atomic-minimum key is a total
// order, so the map must not depend on the thread count.
TEST(SurfaceField, MapDoesNotDependOnThreadCount) {
  auto sphere = testing::uv_sphere(0.5, 96, 48);
  ASSERT_GT(sphere.triangles.size() / 3, 4096u);
  VoxelizeParams p;
  p.resolution = 40;
  SolidGrid g = voxelize(sphere.view(), p);
  const std::vector<std::uint8_t> mask = testing::medium_mask(g);
  int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  SurfaceMap one = map_to_surface(sphere.view(), g.spec, mask.data());
  omp_set_num_threads(std::max(2, saved));
  SurfaceMap many = map_to_surface(sphere.view(), g.spec, mask.data());
  omp_set_num_threads(saved);
  EXPECT_EQ(one.triangle, many.triangle);
  EXPECT_EQ(one.source, many.source);
}

TEST(SurfaceField, NanAttributeIsAClearError) {
  const float lo[3] = {0.f, 0.f, 0.f}, hi[3] = {1.f, 1.f, 1.f};
  auto box = testing::box_mesh(lo, hi);
  VoxelizeParams p;
  p.resolution = 8;
  SolidGrid g = voxelize(box.view(), p);
  SurfaceMap map = map_to_surface(box.view(), g.spec, g.solid.data());
  std::vector<float> values(8, 1.f);
  values[5] = std::nanf("");
  try {
    carry_vertex_field(box.view(), map, g.spec, values.data(), 1);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("vertex 5"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace lucent
