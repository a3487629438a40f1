#include "lucent/mesh_topology.h"

#include <gtest/gtest.h>
#include <omp.h>

#include "voxel_test_meshes.h"

namespace lucent {
namespace {

TEST(MeshTopology, CubeIsClosedAndHolesAndFinsAreFound) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  testing::TestMesh cube = testing::box_mesh(lo, hi);
  EdgeCounts c = count_edges(cube.view());
  EXPECT_EQ(c.edges, 18);
  EXPECT_TRUE(c.closed());
  EdgeCounts open = count_edges(testing::box_mesh(lo, hi, true).view());
  EXPECT_EQ(open.boundary, 4);  // the square rim; the top's diagonal is gone with it
  EXPECT_FALSE(open.closed());
  testing::TestMesh fin = cube;
  fin.vertices.insert(fin.vertices.end(), {0.5f, -1.f, 0.5f});
  fin.triangles.insert(fin.triangles.end(), {0, 1, 8});  // a third triangle on edge 0-1
  EdgeCounts f = count_edges(fin.view());
  EXPECT_EQ(f.non_manifold, 1);
  EXPECT_EQ(f.boundary, 2);
  EXPECT_FALSE(f.closed());
}

TEST(MeshTopology, ProjectMeshesAndThreadCounts) {
  struct Case {
    const char* name;
    bool closed;
  };
  int saved = omp_get_max_threads();
  for (Case k : {Case{"bunny.ply", true}, Case{"teapot.ply", false}, Case{"dragon_5k.ply", false}}) {
    testing::TestMesh m;
    ASSERT_TRUE(testing::read_ply(testing::mesh_path(k.name), m)) << k.name;
    omp_set_num_threads(1);
    EdgeCounts ref = count_edges(m.view());
    EXPECT_EQ(ref.closed(), k.closed) << k.name;
    omp_set_num_threads(3);
    EdgeCounts c = count_edges(m.view());
    EXPECT_EQ(c.edges, ref.edges);
    EXPECT_EQ(c.boundary, ref.boundary);
    EXPECT_EQ(c.non_manifold, ref.non_manifold);
  }
  omp_set_num_threads(saved);
  // The README's figures: 528 boundary edges on the teapot, 803 non-manifold on dragon_5k.
  testing::TestMesh t, d;
  ASSERT_TRUE(testing::read_ply(testing::mesh_path("teapot.ply"), t));
  ASSERT_TRUE(testing::read_ply(testing::mesh_path("dragon_5k.ply"), d));
  EXPECT_EQ(count_edges(t.view()).boundary, 528);
  EXPECT_EQ(count_edges(d.view()).non_manifold, 803);
}

}  // namespace
}  // namespace lucent
