#include "lucent/grid_sample.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "lucent/errors.h"

namespace lucent {
namespace {

// A rotated, anisotropically scaled grid holding the linear field f = 2i + 3j - k: trilinear
// interpolation is exact for a linear field, so samples at world points equal f at their index.
TEST(GridSample, LinearFieldThroughAnAffineTransform) {
  AffineGrid g;
  g.dims = {5, 6, 7};
  std::vector<float> data(5 * 6 * 7);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 6; ++j)
      for (int k = 0; k < 7; ++k) data[(i * 6 + j) * 7 + k] = float(2 * i + 3 * j - k);
  g.data = data.data();
  glm::dmat4 m(1.0);
  m[0] = {0.0, 0.2, 0.0, 0.0};   // index x -> world +y, 0.2 m
  m[1] = {-0.1, 0.0, 0.0, 0.0};  // index y -> world -x, 0.1 m
  m[2] = {0.0, 0.0, 0.3, 0.0};
  m[3] = {1.0, 2.0, -1.0, 1.0};
  g.index_to_world = m;
  std::vector<glm::dvec3> idx = {{0, 0, 0}, {1.5, 2.25, 3.75}, {4, 5, 6}, {0.1, 4.9, 0.2}};
  std::vector<float> pts;
  for (auto& u : idx) {
    glm::dvec3 w = glm::dvec3(m * glm::dvec4(u, 1));
    pts.insert(pts.end(), {float(w.x), float(w.y), float(w.z)});
  }
  std::vector<float> out(idx.size());
  sample_affine_grid(g, pts.data(), idx.size(), -7.f, out.data());
  for (std::size_t p = 0; p < idx.size(); ++p) EXPECT_NEAR(out[p], 2 * idx[p].x + 3 * idx[p].y - idx[p].z, 1e-4) << p;
}

TEST(GridSample, OutsideIsBackgroundAndTheHalfVoxelBorderIsClamped) {
  AffineGrid g;
  g.dims = {2, 2, 2};
  std::vector<float> data(8, 5.f);
  g.data = data.data();
  float pts[] = {-0.4f, 0.5f, 0.5f, -0.6f, 0.5f, 0.5f, 1.45f, 1.f, 1.f, 3.f, 0.f, 0.f};
  float out[4];
  sample_affine_grid(g, pts, 4, 0.25f, out);
  EXPECT_EQ(out[0], 5.f);
  EXPECT_EQ(out[1], 0.25f);
  EXPECT_EQ(out[2], 5.f);
  EXPECT_EQ(out[3], 0.25f);
}

TEST(GridSample, SingularTransformIsRejected) {
  AffineGrid g;
  g.dims = {2, 2, 2};
  std::vector<float> data(8, 1.f);
  g.data = data.data();
  g.index_to_world[2] = glm::dvec4(0.0);
  float p[3] = {0, 0, 0}, o[1];
  EXPECT_THROW(sample_affine_grid(g, p, 1, 0.f, o), InvalidArgument);
}

}  // namespace
}  // namespace lucent
