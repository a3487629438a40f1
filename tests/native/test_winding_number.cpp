#include "lucent/winding_number.h"

#include <gtest/gtest.h>

#include <random>

#include "voxel_test_meshes.h"

namespace lucent {
namespace {

TEST(WindingNumber, ClosedCubeIsOneInsideZeroOutside) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  testing::TestMesh m = testing::box_mesh(lo, hi);
  WindingNumberTree tree(m.view(), {2.5, 1});
  for (glm::dvec3 q : {glm::dvec3(0.5), glm::dvec3(0.1, 0.9, 0.3), glm::dvec3(0.99, 0.01, 0.5)}) {
    EXPECT_NEAR(winding_number_exact(m.view(), q), 1.0, 1e-12);
    EXPECT_NEAR(tree(q), 1.0, 1e-12);
  }
  for (glm::dvec3 q : {glm::dvec3(1.5, 0.5, 0.5), glm::dvec3(-0.01, 0.5, 0.5), glm::dvec3(30, -20, 10)}) {
    EXPECT_NEAR(winding_number_exact(m.view(), q), 0.0, 1e-12);
    EXPECT_NEAR(tree(q), 0.0, 0.02);  // far away the dipole term stands in for the cube
  }
}

TEST(WindingNumber, OpenCubeCentreSeesFiveSixths) {
  // Each face subtends 4 pi / 6 from the centre; without the top, w = 5/6.
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  testing::TestMesh m = testing::box_mesh(lo, hi, true);
  EXPECT_NEAR(winding_number_exact(m.view(), glm::dvec3(0.5)), 5.0 / 6.0, 1e-12);
}

TEST(WindingNumber, TreeMatchesExactSumOnTheBunny) {
  testing::TestMesh m;
  ASSERT_TRUE(testing::read_ply(testing::mesh_path("bunny.ply"), m));
  WindingNumberTree tree(m.view());
  glm::dvec3 lo, hi;
  mesh_bounds(m.view(), lo, hi);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  double worst = 0;
  int inside = 0;
  for (int i = 0; i < 400; ++i) {
    glm::dvec3 q = lo + (hi - lo) * glm::dvec3(u(rng), u(rng), u(rng));
    double exact = winding_number_exact(m.view(), q);
    worst = std::max(worst, std::abs(tree(q) - exact));
    inside += exact > 0.5;
  }
  EXPECT_LT(worst, 0.05) << "largest |tree - exact| over 400 points";
  EXPECT_GT(inside, 50);
}

}  // namespace
}  // namespace lucent
