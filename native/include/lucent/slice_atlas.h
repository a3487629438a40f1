// A (nx,ny,nz,C) grid packed into one 2D image of z-slices, so that a 2D texture lookup per slice
// and a lerp between two slices give trilinear interpolation in any shading language (issue 10:
// Blender 3.4's Image Texture node has no 3D textures).
//
// The mapping. Slice k of the grid is tile (col, row) = (k % columns, k / columns). A tile is
// tile_width = nx + 2*border by tile_height = ny + 2*border texels. Image texel (x, y), with x to
// the right and y up from the bottom row (Blender's pixel order), of voxel (i, j, k) is
//     x = col * tile_width + border + i,   y = row * tile_height + border + j.
// Border texels repeat the nearest edge voxel of the same slice. A lookup at continuous voxel
// coordinate (gx, gy) in slice k (voxel centres at integers: g = (p - origin) / voxel_size - 1/2)
// samples the normalized image coordinate
//     u = (col * tile_width + border + gx + 1/2) / width,  v = (row * tile_height + border + gy + 1/2) / height,
// with linear filtering. Clamping gx to [0, nx-1] and gy to [0, ny-1] before the lookup gives
// clamp-to-edge behaviour; the border then keeps the GPU's fixed-point filter weights (8 bits on
// many GPUs) from reaching the neighbouring tile at the clamp limit, so tiles never bleed.
// Texels of unused tiles (the last row may be short) are 0, alpha 1.
#pragma once

#include <glm/glm.hpp>

namespace lucent {

struct SliceAtlas {
  glm::ivec3 dims{0};  // the grid's nx, ny, nz
  int border = 1;      // texels repeated around each tile
  int tile_width = 0, tile_height = 0;
  int columns = 0, rows = 0;  // tiles per row, rows of tiles
  int width = 0, height = 0;  // image size in texels: columns*tile_width by rows*tile_height
};

// The widest border slice_atlas_layout takes, in texels.
constexpr int kMaxAtlasBorder = 16;

// Chooses the columns that make the image closest to square without exceeding max_size on either
// side. Throws InvalidArgument for empty dims, a border outside [0, kMaxAtlasBorder] or max_size < 1,
// and BudgetExceeded when no layout fits in max_size (16384 is the largest texture Blender's GPU
// module accepts).
SliceAtlas slice_atlas_layout(const glm::ivec3& dims, int border = 1, int max_size = 16384);

// data: dims.x*dims.y*dims.z*channels channels-last values (grid.h order), channels 1 or 3.
// rgba: atlas.width*atlas.height*4 floats, written row 0 at the bottom (Blender's Image.pixels
// order); one channel is repeated into R, G and B; alpha is 1. Throws InvalidArgument.
void pack_slices(const SliceAtlas& atlas, int channels, const float* data, float* rgba);

}  // namespace lucent
