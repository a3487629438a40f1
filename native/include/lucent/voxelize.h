// Solid voxelization of a triangle mesh (step 1 of Ozawa et al. 2016: every solid voxel is a node).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "lucent/grid.h"
#include "lucent/interrupt.h"
#include "lucent/mesh.h"

namespace lucent {

enum class InsideTest {
  Auto,           // parity when the mesh is closed (every edge shared by exactly two triangles), else winding
  Parity,         // exact crossing parity along z columns through voxel centres: closed meshes
  WindingNumber,  // generalized winding number >= 0.5 (Jacobson et al. 2013): open, non-manifold, soups
};

struct VoxelizeParams {
  int resolution = 64;        // voxels along the longest axis of the fitted grid (>= 4); ignored if voxel_size > 0
  double voxel_size = 0.0;    // metres; > 0 overrides resolution
  double margin = 1.0;        // empty voxels added on every side, in voxels (>= 0)
  InsideTest inside = InsideTest::Auto;
  std::size_t memory_budget = std::size_t(4) << 30;  // bytes; a larger grid is refused (BudgetExceeded)
  int max_resolution = 2048;  // per axis, matches EEVEE's 3D texture limit
  bool deterministic = true;  // results never depend on thread count (always true today; kept for parity with other params)
};

struct SolidGrid {
  GridSpec spec;
  std::vector<std::uint8_t> solid;    // spec.count() flags: voxel centre is inside the mesh
  std::vector<std::uint8_t> surface;  // spec.count() flags: solid voxel that the surface passes through or that touches an empty 6-neighbour
  bool closed = false;                // the mesh was found closed (edge-manifold, no boundary)
  InsideTest used = InsideTest::Parity;
};

// Fits a grid to the mesh bounds (plus margin) and returns the spec only; throws InvalidArgument
// for bad settings or a zero-extent mesh, BudgetExceeded past the memory budget.
GridSpec fit_grid(const MeshView& mesh, const VoxelizeParams& params);

// Validates the mesh and voxelizes it on fit_grid(mesh, params).
SolidGrid voxelize(const MeshView& mesh, const VoxelizeParams& params, Interrupter* interrupter = nullptr);

// Voxelizes on a given grid (the mesh need not fit inside it).
SolidGrid voxelize_on(const MeshView& mesh, const GridSpec& spec, InsideTest inside,
                      Interrupter* interrupter = nullptr);

}  // namespace lucent
