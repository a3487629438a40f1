// A per-vertex surface attribute carried into the solid (issue 5, source 3), and the map from every
// medium voxel to the surface triangle it takes its material from (shared with material_coords.h).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "lucent/grid.h"
#include "lucent/interrupt.h"
#include "lucent/mesh.h"

namespace lucent {

// For every voxel of mask: the triangle its material comes from and the surface voxel that gave it.
struct SurfaceMap {
  // spec.count() triangle ids; -1 outside mask, or where no surface voxel reaches (a mask with no
  // triangle through it).
  std::vector<std::int32_t> triangle;
  // spec.count() voxel indices of the surface voxel each voxel was reached from (itself for a
  // surface voxel); -1 where triangle is -1.
  std::vector<std::int64_t> source;
  // Surface samples taken in step 1 (those inside the grid's box grown by a voxel): the work, which
  // the clipping keeps bounded by the grid rather than by the triangles' size.
  std::uint64_t samples = 0;
};

// Each mask voxel that a triangle passes through takes the triangle whose closest point is nearest
// to the voxel centre (Euclidean point-triangle distance; ties to the lower index), found by sampling
// every triangle at a pitch of half a voxel (as assign_media does) and marking every voxel whose
// closed box holds a sample (so a face on a voxel boundary seeds both sides). Those are carried inward by a
// breadth-first search over 6-neighbours in index order, so an interior voxel takes the triangle of
// its nearest (in BFS steps) surface voxel. Deterministic for any thread count.
// mask: spec.count() 0/1 flags (usually solid | surface). Samples outside the grid are skipped
// (each row of samples is clipped to the grid's box), so the work is bounded by the triangles' area
// inside the grid. Throws InvalidArgument (bad mesh or grid placement: NaN/Inf origin, voxel_size),
// BudgetExceeded (28 bytes a voxel over memory_budget, 0: the machine's available memory; nothing
// allocated) or Cancelled (the interrupter is polled every 64 triangles and through the BFS).
SurfaceMap map_to_surface(const MeshView& mesh, const GridSpec& spec, const std::uint8_t* mask,
                          Interrupter* interrupter = nullptr, std::size_t memory_budget = 0);

// Barycentric coordinates (wa, wb, wc; sum 1, each >= 0) of the point of triangle abc closest to p
// (Ericson, Real-Time Collision Detection, 5.1.5). A degenerate triangle returns (1,0,0).
glm::dvec3 closest_barycentric(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c);

// Carries a per-vertex attribute inward: a surface voxel takes the barycentric blend of its
// triangle's three vertex values at the point closest to its centre; an interior voxel takes the
// value of its source surface voxel (so the field is constant along the BFS front, not blended).
// values: num_vertices by channels. Returns spec.count()*channels, `outside` where map.triangle
// is -1. Throws InvalidArgument for a NaN or Inf value (naming the vertex), channels < 1 or a bad
// grid placement, BudgetExceeded for an output over memory_budget (0: the machine's), Cancelled.
std::vector<float> carry_vertex_field(const MeshView& mesh, const SurfaceMap& map, const GridSpec& spec,
                                      const float* values, int channels, float outside = 0.f,
                                      Interrupter* interrupter = nullptr, std::size_t memory_budget = 0);

}  // namespace lucent
