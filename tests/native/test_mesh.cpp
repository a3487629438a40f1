#include "lucent/mesh.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "lucent/errors.h"
#include "voxel_test_meshes.h"

namespace lucent {
namespace {

std::string message_of(const MeshView& m) {
  try {
    validate_mesh(m);
  } catch (const InvalidArgument& e) {
    return e.what();
  }
  return "";
}

TEST(Mesh, ValidationNamesTheFirstOffender) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  testing::TestMesh m = testing::box_mesh(lo, hi);
  EXPECT_EQ(message_of(m.view()), "");
  testing::TestMesh nan = m;
  nan.vertices[3 * 5 + 1] = std::nanf("");
  nan.vertices[3 * 6 + 2] = INFINITY;
  EXPECT_NE(message_of(nan.view()).find("vertex 5 "), std::string::npos) << message_of(nan.view());
  testing::TestMesh idx = m;
  idx.triangles[3 * 4 + 2] = -1;
  idx.triangles[3 * 9] = 99;
  EXPECT_NE(message_of(idx.view()).find("triangle 4 "), std::string::npos) << message_of(idx.view());
  MeshView empty;
  EXPECT_NE(message_of(empty).find("empty"), std::string::npos);
}

TEST(Mesh, BoundsCoverOnlyReferencedVertices) {
  const float lo[3] = {-1, 2, 3}, hi[3] = {4, 5, 6.5f};
  testing::TestMesh m = testing::box_mesh(lo, hi);
  m.vertices.insert(m.vertices.end(), {100.f, 100.f, 100.f});  // unreferenced
  glm::dvec3 a, b;
  mesh_bounds(m.view(), a, b);
  EXPECT_EQ(a, glm::dvec3(-1, 2, 3));
  EXPECT_EQ(b, glm::dvec3(4, 5, 6.5));
}

}  // namespace
}  // namespace lucent
