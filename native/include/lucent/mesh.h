// A triangle mesh seen by the core, owned by the caller (an adapter, after OpenVDB: the algorithms
// do not care who owns the arrays).
#pragma once

#include <cstdint>

#include <glm/glm.hpp>

namespace lucent {

struct MeshView {
  const float* vertices = nullptr;  // num_vertices by 3 world-space positions, metres
  std::int64_t num_vertices = 0;
  const std::int32_t* triangles = nullptr;  // num_triangles by 3 vertex indices
  std::int64_t num_triangles = 0;
  // Set by the bake plan (plan.h) once validate_mesh has passed, so that the stages it runs
  // (voxelize, map_to_surface, the RSMs) do not scan the same arrays again. Leave it false.
  bool validated = false;

  glm::dvec3 vertex(std::int64_t v) const { return {vertices[3 * v], vertices[3 * v + 1], vertices[3 * v + 2]}; }
};

// Throws InvalidArgument for empty input, NaN/Inf coordinates and out-of-range indices, naming
// the first offending vertex or triangle. Degenerate triangles are accepted (skipped later).
// Returns at once for a mesh marked validated.
void validate_mesh(const MeshView& mesh);

// Axis-aligned bounds of the vertices that triangles reference. Requires a validated mesh.
void mesh_bounds(const MeshView& mesh, glm::dvec3& lo, glm::dvec3& hi);

}  // namespace lucent
