#include "lucent/mesh.h"

#include <cmath>
#include <string>

#include "lucent/errors.h"

namespace lucent {

void validate_mesh(const MeshView& mesh) {
  if (mesh.num_vertices <= 0 || mesh.num_triangles <= 0 || !mesh.vertices || !mesh.triangles)
    throw InvalidArgument("the mesh is empty: it needs at least one vertex and one triangle");
  for (std::int64_t i = 0; i < 3 * mesh.num_vertices; ++i)
    if (!std::isfinite(mesh.vertices[i]))
      throw InvalidArgument("vertex " + std::to_string(i / 3) + " has a NaN or infinite coordinate");
  for (std::int64_t i = 0; i < 3 * mesh.num_triangles; ++i) {
    std::int32_t v = mesh.triangles[i];
    if (v < 0 || v >= mesh.num_vertices)
      throw InvalidArgument("triangle " + std::to_string(i / 3) + " refers to vertex " + std::to_string(v) +
                            ", outside [0, " + std::to_string(mesh.num_vertices) + ")");
  }
}

void mesh_bounds(const MeshView& mesh, glm::dvec3& lo, glm::dvec3& hi) {
  lo = glm::dvec3(INFINITY);
  hi = glm::dvec3(-INFINITY);
  for (std::int64_t i = 0; i < 3 * mesh.num_triangles; ++i) {
    glm::dvec3 p = mesh.vertex(mesh.triangles[i]);
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
}

}  // namespace lucent
