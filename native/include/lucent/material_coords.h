// Rest-pose material coordinates per voxel (issue 5, deformation): veins, pits and bones move with
// a deforming surface because every voxel reads its medium at the rest-pose point it came from.
#pragma once

#include <cstddef>
#include <vector>

#include "lucent/grid.h"
#include "lucent/mesh.h"
#include "lucent/surface_field.h"

namespace lucent {

// For each voxel v with map.triangle[v] = f, writes the rest-space point that corresponds to its
// centre p through f's affine frame. In the deformed triangle (a, b, c) with e1 = b - a,
// e2 = c - a and the unit normal n = (e1 x e2) / |e1 x e2|, solve
//   p = a + u e1 + v e2 + w n,
// then return a' + u e1' + v e2' + w n' with the same frame built on the rest triangle (a', b', c').
// The map is exact for rigid motions and for any affine deformation within the triangle's plane
// (stretch, shear), and keeps the depth w in metres: skin that stretches or compresses along the
// surface keeps its thickness, as it does on the inside and outside of a bend. A uniform scale is
// therefore NOT undone along the normal: give rest_vertices in the deformed mesh's space (the rest
// pose moved by the object's current transform) so that only deformation separates the two.
// Voxels far inside are extrapolated from their surface triangle; the drift that causes under
// bending is measured in docs/media.md.
// deformed: the mesh the voxels belong to (world space). rest_vertices: deformed.num_vertices by
// 3 rest-pose positions (same topology; usually object space of the undeformed mesh).
// Returns spec.count()*3 floats; (0,0,0) where map.triangle is -1. A degenerate deformed or rest
// triangle falls back to the rest position of the closest vertex plus the offset p - a.
// Throws InvalidArgument for NaN/Inf rest positions or a bad grid placement (NaN/Inf origin),
// BudgetExceeded for an output over memory_budget (0: the machine's available memory), Cancelled.
std::vector<float> material_coords(const MeshView& deformed, const float* rest_vertices, const SurfaceMap& map,
                                   const GridSpec& spec, Interrupter* interrupter = nullptr,
                                   std::size_t memory_budget = 0);

}  // namespace lucent
