#include "lucent/triangle_box.h"

#include <gtest/gtest.h>

#include <random>

namespace lucent {
namespace {

TEST(TriangleBox, ObviousCases) {
  glm::dvec3 c(0.5), h(0.5);
  // Through the middle, touching a corner, just outside.
  EXPECT_TRUE(triangle_box_overlap(c, h, {-1, -1, 0.5}, {2, -1, 0.5}, {0.5, 2, 0.5}));
  EXPECT_TRUE(triangle_box_overlap(c, h, {1, 1, 1}, {2, 1, 1}, {1, 2, 1}));
  EXPECT_FALSE(triangle_box_overlap(c, h, {1.01, 1, 1}, {2, 1, 1}, {1.01, 2, 1}));
  // Bounding boxes overlap; the plane x + y + z = d misses the box for d > 3.
  EXPECT_FALSE(triangle_box_overlap(c, h, {3.1, 0, 0}, {0, 3.1, 0}, {0, 0, 3.1}));
  EXPECT_TRUE(triangle_box_overlap(c, h, {2.9, 0, 0}, {0, 2.9, 0}, {0, 0, 2.9}));
}

// The set-up-once test agrees with the separating-axis reference on random triangles near a unit
// box, including ones snapped to a coarse lattice so faces, edges and corners touch exactly.
TEST(TriangleBox, SchwarzSeidelMatchesAkenineMoller) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.7, 1.7);
  int overlaps = 0, n = 200000;
  for (int t = 0; t < n; ++t) {
    glm::dvec3 v[3];
    for (auto& p : v) {
      p = {u(rng), u(rng), u(rng)};
      if (t % 3 == 0) p = glm::round(p * 4.0) / 4.0;  // exact contacts
      if (t % 7 == 0) p.z = 0.25;                     // axis-aligned planes (degenerate projections)
    }
    if (glm::length(glm::cross(v[1] - v[0], v[2] - v[0])) == 0) continue;
    bool ref = triangle_box_overlap(glm::dvec3(0.5), glm::dvec3(0.5), v[0], v[1], v[2]);
    // The fast test assumes the bounding boxes overlap (the voxelizer loops over the bounding box).
    glm::dvec3 lo = glm::min(glm::min(v[0], v[1]), v[2]), hi = glm::max(glm::max(v[0], v[1]), v[2]);
    bool boxes = lo.x <= 1 && lo.y <= 1 && lo.z <= 1 && hi.x >= 0 && hi.y >= 0 && hi.z >= 0;
    bool fast = boxes && TriangleUnitBoxTest(v[0], v[1], v[2]).overlaps(glm::dvec3(0.0));
    ASSERT_EQ(fast, ref) << "triangle " << t << ": (" << v[0].x << "," << v[0].y << "," << v[0].z << ") (" << v[1].x
                         << "," << v[1].y << "," << v[1].z << ") (" << v[2].x << "," << v[2].y << "," << v[2].z << ")";
    overlaps += ref;
  }
  EXPECT_GT(overlaps, n / 10);
  EXPECT_LT(overlaps, n - n / 10);
}

}  // namespace
}  // namespace lucent
