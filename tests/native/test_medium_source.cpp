// The engine's evaluation of a medium source on the bake grid (medium_source.h): the per-kind
// semantics are checked against the add-on's old computation in tests/python/test_contract.py;
// these are the analytic cases.
#include "lucent/medium_source.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "lucent/errors.h"
#include "lucent/voxelize.h"
#include "voxel_test_meshes.h"

namespace lucent {
namespace {

struct Box : testing::TestMesh {
  Box(glm::dvec3 lo, glm::dvec3 hi) : TestMesh(testing::box_mesh(lo, hi)) {}
};

TEST(MediumSource, InclusionSetsItsRatioInsideAndOneElsewhere) {
  Box host({0, 0, 0}, {1, 1, 1}), core({0.3, 0.3, 0.3}, {0.7, 0.7, 0.7});
  VoxelizeParams p;
  p.resolution = 20;
  SolidGrid g = voxelize(host.view(), p);
  auto mask = testing::medium_mask(g);
  MediumSource s;
  s.inclusions.push_back({core.view(), {0.5f, 2.f, 4.f}});
  ASSERT_EQ(density_channels(s), 3);
  std::vector<float> d = evaluate_density(host.view(), s, g.spec, mask.data());
  SolidGrid inside = voxelize_on(core.view(), g.spec, InsideTest::Auto);
  std::size_t n_in = 0;
  for (std::size_t v = 0; v < g.spec.count(); ++v) {
    const bool in = inside.solid[v] && mask[v];
    n_in += in;
    EXPECT_EQ(d[3 * v + 0], in ? 0.5f : 1.f) << v;
    EXPECT_EQ(d[3 * v + 2], in ? 4.f : 1.f) << v;
  }
  // the core's volume, 0.4^3 of the unit box, in voxels of 1/20 (+- a layer of the core's surface)
  EXPECT_NEAR(double(n_in), 0.064 * 8000, 0.064 * 8000 * 0.25);
}

TEST(MediumSource, VertexFieldIsClampedAndScaled) {
  Box host({0, 0, 0}, {1, 1, 1});
  VoxelizeParams p;
  p.resolution = 12;
  SolidGrid g = voxelize(host.view(), p);
  auto mask = testing::medium_mask(g);
  std::vector<float> values(host.view().num_vertices, -2.f);
  values[0] = 3.f;
  MediumSource s;
  s.kind = MediumSourceKind::VertexField;
  s.vertex_values = values.data();
  s.strength = 2.f;
  std::vector<float> d = evaluate_density(host.view(), s, g.spec, mask.data());
  bool saw_six = false;
  for (std::size_t v = 0; v < g.spec.count(); ++v) {
    if (!mask[v]) {
      EXPECT_EQ(d[v], 2.f);  // 1 outside the medium, times the strength
      continue;
    }
    EXPECT_GE(d[v], 0.f);  // -2 clamped to 0 before the strength
    saw_six = saw_six || d[v] == 6.f;
  }
  EXPECT_TRUE(saw_six);  // the voxel at vertex 0 reads 3 * 2
}

TEST(MediumSource, OpenInclusionIsNamed) {
  Box host({0, 0, 0}, {1, 1, 1}), core({0.3, 0.3, 0.3}, {0.7, 0.7, 0.7});
  VoxelizeParams p;
  p.resolution = 12;
  SolidGrid g = voxelize(host.view(), p);
  auto mask = testing::medium_mask(g);
  MediumSource s;
  s.inclusions.push_back({core.view(), {1, 1, 1}});
  s.inclusions.push_back({core.view(), {1, 1, 1}});
  s.inclusions[1].mesh.num_triangles -= 2;  // drop one face of the cube
  try {
    evaluate_density(host.view(), s, g.spec, mask.data());
    FAIL() << "an open inclusion was accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("inclusion 1"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace lucent
