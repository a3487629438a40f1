#include "lucent/mesh.h"

#include <cmath>
#include <limits>
#include <string>

#include "lucent/errors.h"

namespace lucent {

// Both scans keep the smallest offending index, so the error names the first offender whatever the
// thread count. They run in parallel only for meshes past kParallelScan elements: a parallel region
// costs milliseconds when the other core is busy (issue 16), a serial scan of a 100k-triangle mesh
// about 0.2 ms.
namespace {
constexpr std::int64_t kParallelScan = std::int64_t(1) << 21;
}
void validate_mesh(const MeshView& mesh) {
  if (mesh.validated) return;
  if (mesh.num_vertices <= 0 || mesh.num_triangles <= 0 || !mesh.vertices || !mesh.triangles)
    throw InvalidArgument("the mesh is empty: it needs at least one vertex and one triangle");
  const std::int64_t none = std::numeric_limits<std::int64_t>::max();
  std::int64_t bad_vertex = none;
#pragma omp parallel for schedule(static) reduction(min : bad_vertex) if (3 * mesh.num_vertices > kParallelScan)
  for (std::int64_t i = 0; i < 3 * mesh.num_vertices; ++i)
    if (!std::isfinite(mesh.vertices[i]) && i < bad_vertex) bad_vertex = i;
  if (bad_vertex != none)
    throw InvalidArgument("vertex " + std::to_string(bad_vertex / 3) + " has a NaN or infinite coordinate");
  std::int64_t bad_index = none;
#pragma omp parallel for schedule(static) reduction(min : bad_index) if (3 * mesh.num_triangles > kParallelScan)
  for (std::int64_t i = 0; i < 3 * mesh.num_triangles; ++i) {
    std::int32_t v = mesh.triangles[i];
    if ((v < 0 || v >= mesh.num_vertices) && i < bad_index) bad_index = i;
  }
  if (bad_index != none)
    throw InvalidArgument("triangle " + std::to_string(bad_index / 3) + " refers to vertex " +
                          std::to_string(mesh.triangles[bad_index]) + ", outside [0, " +
                          std::to_string(mesh.num_vertices) + ")");
}

void mesh_bounds(const MeshView& mesh, glm::dvec3& lo, glm::dvec3& hi) {
  // min/max are exact, so the parallel reduction gives the same bounds for any thread count.
  double x0 = INFINITY, y0 = INFINITY, z0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY, z1 = -INFINITY;
#pragma omp parallel for schedule(static) reduction(min           \
                                                    : x0, y0, z0) \
    reduction(max                                                 \
              : x1, y1, z1) if (3 * mesh.num_triangles > kParallelScan)
  for (std::int64_t i = 0; i < 3 * mesh.num_triangles; ++i) {
    const float* p = mesh.vertices + 3 * static_cast<std::int64_t>(mesh.triangles[i]);
    x0 = std::min<double>(x0, p[0]);
    y0 = std::min<double>(y0, p[1]);
    z0 = std::min<double>(z0, p[2]);
    x1 = std::max<double>(x1, p[0]);
    y1 = std::max<double>(y1, p[1]);
    z1 = std::max<double>(z1, p[2]);
  }
  lo = {x0, y0, z0};
  hi = {x1, y1, z1};
}

}  // namespace lucent
