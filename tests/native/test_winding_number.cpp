#include "lucent/winding_number.h"

#include <gtest/gtest.h>

#include <cmath>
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

TEST(WindingNumber, SolidAngleIsTheArctangentToRounding) {
  // solid_angle takes atan(det / den) by its series for distant triangles (|det / den| < 1/8) and
  // atan2 otherwise: against 2 atan2(det, den) (Van Oosterom & Strackee) on random triangles of
  // every size and distance, within 2 ulp of the value.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1, 1), size(1e-3, 0.5);
  int series = 0;
  for (int i = 0; i < 200000; ++i) {
    const glm::dvec3 q(u(rng), u(rng), u(rng)), a(u(rng), u(rng), u(rng));
    const double s = size(rng);
    const glm::dvec3 b = a + s * glm::dvec3(u(rng), u(rng), u(rng)), c = a + s * glm::dvec3(u(rng), u(rng), u(rng));
    const glm::dvec3 x = a - q, y = b - q, z = c - q;
    const double lx = glm::length(x), ly = glm::length(y), lz = glm::length(z);
    const double det = glm::dot(x, glm::cross(y, z));
    const double den = lx * ly * lz + glm::dot(x, y) * lz + glm::dot(y, z) * lx + glm::dot(z, x) * ly;
    const double ref = det == 0.0 && den >= 0.0 ? 0.0 : 2.0 * std::atan2(det, den);
    series += den > 0 && std::fabs(det / den) < 0.125;
    ASSERT_NEAR(solid_angle(a, b, c, q), ref, 4.5e-16 * std::fabs(ref)) << i;
  }
  EXPECT_GT(series, 100000);  // most of them took the series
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
