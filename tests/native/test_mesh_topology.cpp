#include "lucent/mesh_topology.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>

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
  EXPECT_FALSE(f.even());
  EXPECT_TRUE(c.even());
  EXPECT_EQ(open.odd, 4);
  EXPECT_FALSE(open.even());
}

TEST(MeshTopology, TwoCubesSharingAnEdgeAreEvenButNotClosed) {
  // Two unit cubes touching along one edge (vertex indices shared): that edge is used by four
  // triangles, so the mesh is not a manifold but still a cycle mod 2, and parity stays exact.
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  testing::TestMesh a = testing::box_mesh(lo, hi);
  const float lo2[3] = {1, 1, 0}, hi2[3] = {2, 2, 1};
  testing::TestMesh b = testing::box_mesh(lo2, hi2);
  // Weld b's vertices at (1,1,0) and (1,1,1) onto a's, so the shared edge is one edge as indexed.
  auto find = [](const testing::TestMesh& m, float x, float y, float z) {
    for (std::size_t v = 0; v < m.vertices.size() / 3; ++v)
      if (m.vertices[3 * v] == x && m.vertices[3 * v + 1] == y && m.vertices[3 * v + 2] == z) return int(v);
    return -1;
  };
  int base = int(a.vertices.size() / 3);
  testing::TestMesh both = a;
  both.vertices.insert(both.vertices.end(), b.vertices.begin(), b.vertices.end());
  for (std::int32_t t : b.triangles) {
    int v = t;
    float x = b.vertices[3 * v], y = b.vertices[3 * v + 1], z = b.vertices[3 * v + 2];
    int weld = (x == 1 && y == 1) ? find(a, x, y, z) : -1;
    both.triangles.push_back(weld >= 0 ? weld : base + v);
  }
  EdgeCounts c = count_edges(both.view());
  EXPECT_GE(c.non_manifold, 1);
  EXPECT_FALSE(c.closed());
  EXPECT_TRUE(c.even());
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

namespace lucent {

TEST(EdgeCountCache, KeepsTheCountsOfOneTopologyAndRecountsAnother) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  testing::TestMesh closed = testing::box_mesh(lo, hi);
  testing::TestMesh open = closed;
  // The same number of triangles and vertices, triangle 0 replaced by a copy of triangle 1: the
  // cache must compare the indices themselves, not their count.
  std::copy(open.triangles.begin() + 3, open.triangles.begin() + 6, open.triangles.begin());
  EdgeCountCache cache;
  const EdgeCounts a = cache(closed.view());
  EXPECT_TRUE(a.closed());
  EXPECT_GT(cache.bytes(), 0u);
  for (const testing::TestMesh* m : {&closed, &open, &open, &closed}) {
    const EdgeCounts kept = cache(m->view()), fresh = count_edges(m->view());
    EXPECT_EQ(kept.edges, fresh.edges);
    EXPECT_EQ(kept.boundary, fresh.boundary);
    EXPECT_EQ(kept.non_manifold, fresh.non_manifold);
    EXPECT_EQ(kept.odd, fresh.odd);
  }
  EXPECT_NE(count_edges(open.view()).odd, 0);
  cache.clear();
  EXPECT_EQ(cache.bytes(), 0u);
}

}  // namespace lucent
