// Padding a radiance grid outward from its medium, so that a texture lookup at the surface never
// mixes in the empty outside (issue 10: the radiance grid as a 3D texture in the material).
//
// Why one ring suffices. A shading point p on the surface lies in a medium voxel V = floor(p / h)
// (the bake's medium mask is solid | surface, and "surface" marks every voxel a triangle passes
// through). Trilinear filtering reads the 8 voxel centres around p: with voxel centres at integer
// coordinates g = p / h - 1/2, they are floor(g) and floor(g) + 1 per axis, and g lies in
// [V - 1/2, V + 1/2), so each corner index is V - 1, V or V + 1 on every axis: the 3x3x3 block
// around V. Every empty voxel in that block is a 26-neighbour of the medium voxel V, which is the
// first ring. A second ring only matters for points up to a voxel outside the medium (a shape that
// moved since its bake), so `rings` is a parameter, 1 by default.
#pragma once

#include <cstdint>
#include <vector>

#include "lucent/grid.h"

namespace lucent {

// data: spec.count()*channels channels-last values (grid.h order); mask: spec.count() 0/1 flags,
// 1 = medium. Returns a copy in which every empty voxel within `rings` 26-neighbour steps of the
// medium holds the value of the nearest filled voxel of the previous ring (ring 1 takes medium
// voxels; ring r takes ring r-1's, so ring 2 inherits medium values through ring 1). "Nearest" is
// the Euclidean distance between voxel centres (1, sqrt 2, sqrt 3 voxels); ties go to the lowest
// linear index, so the result does not depend on the thread count. Medium voxels and voxels farther
// than `rings` keep their values. If filled_mask is given it receives spec.count() flags: medium or
// padded. Throws InvalidArgument for empty dims, channels < 1, rings < 0 or null arrays.
std::vector<float> pad_grid(const GridSpec& spec, int channels, const float* data, const std::uint8_t* mask,
                            int rings = 1, std::vector<std::uint8_t>* filled_mask = nullptr);

// The same into out (spec.count()*channels floats), which may be data itself (padding in place):
// a caller that keeps out between frames pays no fresh pages for it (issue 16).
void pad_grid_into(const GridSpec& spec, int channels, const float* data, const std::uint8_t* mask, int rings,
                   float* out, std::vector<std::uint8_t>* filled_mask = nullptr);

}  // namespace lucent
