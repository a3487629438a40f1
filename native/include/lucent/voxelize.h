// Solid voxelization of a triangle mesh (step 1 of Ozawa et al. 2016: every solid voxel is a node).
//
// Inside tests sample voxel CENTRES. Parity: the mesh's triangles are rasterized onto the centres of
// columns along an axis with exact integer edge functions (vertices snapped to 1/4096 voxel) and the
// top-left rule, so a column through a shared edge or vertex is counted exactly once, and each
// column is XOR-filled. For a closed mesh that is exact. For open meshes (holes make a column's
// crossing count odd) Vote runs parity along x, y and z and takes the majority of the columns whose
// crossing count is even; where that is a tie, the generalized winding number decides.
// docs/voxelization.md says what each mode costs and gives on the project's meshes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "lucent/grid.h"
#include "lucent/interrupt.h"
#include "lucent/mesh.h"
#include "lucent/mesh_topology.h"

namespace lucent {

enum class InsideTest {
  Auto,           // Parity when every edge is used by an even number of triangles (closed, or
                  // non-manifold edges that pair up), else Vote
  Parity,         // exact crossing parity along z columns through voxel centres: closed meshes
  WindingNumber,  // generalized winding number >= 0.5 (Jacobson et al. 2013) at every centre: exact, slow
  Vote,           // parity along x, y, z; majority of the even columns; winding number where tied: fast
};

struct VoxelizeParams {
  int resolution = 64;      // voxels along the longest axis of the fitted grid (>= 4); ignored if voxel_size > 0
  double voxel_size = 0.0;  // metres; > 0 overrides resolution
  double margin = 1.0;      // empty voxels added on every side, in voxels (>= 0)
  InsideTest inside = InsideTest::Auto;
  std::size_t memory_budget = std::size_t(4) << 30;  // bytes; a larger grid is refused (BudgetExceeded)
  int max_resolution = 2048;                         // per axis, matches EEVEE's 3D texture limit
};

// Bytes the voxelizer needs per voxel: the solid and surface outputs (the parity bits live in the
// solid array until the last stage). fit_grid refuses grids whose count() * this exceeds
// memory_budget; per-column scratch (one byte per column and axis) is not counted.
constexpr std::size_t kVoxelizeBytesPerVoxel = 2;

struct SolidGrid {
  GridSpec spec;
  std::vector<std::uint8_t> solid;  // spec.count() 0/1 flags: the voxel CENTRE is inside the mesh
  // spec.count() 0/1 flags: some non-degenerate triangle passes through the voxel, whether or not
  // the centre is inside: the triangle overlaps the voxel's closed box (exact separating-axis test,
  // Akenine-Moller 2001 / Schwarz & Seidel 2010) and the voxel lies in the triangle's bounding box
  // counted half-open, floor(min) .. floor(max) per axis (so a triangle whose lowest x is exactly
  // on a voxel face marks the voxel above the face, not the one below, as in [i, i+1)). A shell
  // thinner than a voxel has no solid centres but does have surface voxels, so the bake's medium
  // mask is solid | surface.
  std::vector<std::uint8_t> surface;
  bool closed = false;                   // the mesh is closed: every edge (as indexed) has exactly two triangles
  InsideTest used = InsideTest::Parity;  // Parity, Vote or WindingNumber: the test that ran
  std::size_t ambiguous = 0;             // Vote only: voxels the vote left tied and the winding number decided
};

// Fits a grid to the mesh bounds (plus margin) and returns the spec only; throws InvalidArgument
// for bad settings or a zero-extent mesh, BudgetExceeded past the memory budget.
GridSpec fit_grid(const MeshView& mesh, const VoxelizeParams& params);

// Validates the mesh and voxelizes it on fit_grid(mesh, params). Deterministic whatever the thread
// count. Throws InvalidArgument, BudgetExceeded or Cancelled (the interrupter is polled between stages
// and chunks, from the calling thread only).
SolidGrid voxelize(const MeshView& mesh, const VoxelizeParams& params, Interrupter* interrupter = nullptr);

// Validates the mesh and voxelizes it on a given grid (the mesh need not fit inside it, but every
// vertex must lie within 2^18 voxels of it). Auto is resolved as in voxelize. BudgetExceeded when
// the grid is over memory_budget (0: the machine's available memory), before anything is allocated.
// edges: the caller's kept edge counts (the bake workspace's), or nullptr to count them afresh.
SolidGrid voxelize_on(const MeshView& mesh, const GridSpec& spec, InsideTest inside, Interrupter* interrupter = nullptr,
                      std::size_t memory_budget = 0, EdgeCountCache* edges = nullptr);

}  // namespace lucent
