// Packing a grid into an atlas of z-slices (slice_atlas.h).
#include "lucent/slice_atlas.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "lucent/errors.h"

namespace lucent {

SliceAtlas slice_atlas_layout(const glm::ivec3& dims, int border, int max_size) {
  if (dims.x < 1 || dims.y < 1 || dims.z < 1) throw InvalidArgument("slice_atlas_layout: grid has no voxels");
  // The border only repeats edge texels for the GPU's bilinear filter (slice_atlas.h), which reads one
  // texel beyond the tile; a wider one only multiplies the atlas (a 64-voxel grid with a border of
  // 10^4 filled gigabytes, 14 s under ASan: issue 17).
  if (border < 0 || border > kMaxAtlasBorder)
    throw InvalidArgument("slice_atlas_layout: border must be in [0, " + std::to_string(kMaxAtlasBorder) + "], got " +
                          std::to_string(border));
  if (max_size < 1) throw InvalidArgument("slice_atlas_layout: max_size must be >= 1");
  // A tile wider than the atlas cannot fit; checked in int64 first, since dims + 2 * border overflows
  // int for a border near 2^30 (UBSan signed-integer-overflow; issue 17).
  const std::int64_t tw = std::int64_t(dims.x) + 2 * std::int64_t(border);
  const std::int64_t th = std::int64_t(dims.y) + 2 * std::int64_t(border);
  if (tw > max_size || th > max_size)
    throw BudgetExceeded("slice_atlas_layout: a tile of " + std::to_string(tw) + "x" + std::to_string(th) +
                         " texels does not fit in a " + std::to_string(max_size) + " texel square atlas");
  SliceAtlas a;
  a.dims = dims;
  a.border = border;
  a.tile_width = static_cast<int>(tw);
  a.tile_height = static_cast<int>(th);
  // The side ratio of c columns is (c * tw) / (ceil(nz / c) * th); pick the c nearest to square
  // (|log ratio| smallest, fewer columns on a tie) among those that fit.
  double best = -1;
  for (int c = 1; c <= dims.z; ++c) {
    const int r = int((std::int64_t(dims.z) + c - 1) / c);  // int64: nz near 2^31 overflowed int
    const std::int64_t w = std::int64_t(c) * a.tile_width, h = std::int64_t(r) * a.tile_height;
    if (w > max_size) break;  // wider with every column: no later c fits (bounds the loop at max_size)
    if (h > max_size) continue;
    const double score = std::fabs(std::log(double(w) / double(h)));
    if (best < 0 || score < best) {
      best = score;
      a.columns = c;
      a.rows = r;
    }
  }
  if (a.columns == 0)
    throw BudgetExceeded("slice_atlas_layout: a " + std::to_string(dims.x) + "x" + std::to_string(dims.y) + "x" +
                         std::to_string(dims.z) + " grid does not fit in a " + std::to_string(max_size) +
                         " texel square atlas");
  a.width = a.columns * a.tile_width;
  a.height = a.rows * a.tile_height;
  return a;
}

void pack_slices(const SliceAtlas& a, int channels, const float* data, float* rgba) {
  if (channels != 1 && channels != 3) throw InvalidArgument("pack_slices: channels must be 1 or 3");
  if (!data || !rgba) throw InvalidArgument("pack_slices: null array");
  if (a.dims.x < 1 || a.dims.y < 1 || a.dims.z < 1 || a.border < 0 || a.columns < 1 ||
      a.tile_width != a.dims.x + 2 * std::int64_t(a.border) || a.tile_height != a.dims.y + 2 * std::int64_t(a.border) ||
      std::int64_t(a.rows) * a.columns < a.dims.z || a.width != std::int64_t(a.columns) * a.tile_width ||
      a.height != std::int64_t(a.rows) * a.tile_height)
    throw InvalidArgument("pack_slices: inconsistent atlas layout (use slice_atlas_layout)");
  const std::size_t W = static_cast<std::size_t>(a.width);
  const std::int64_t H = a.height;
  const int nx = a.dims.x, ny = a.dims.y, nz = a.dims.z, b = a.border;
#pragma omp parallel for schedule(static)
  for (std::int64_t y = 0; y < H; ++y) {
    const int row = static_cast<int>(y / a.tile_height);
    // Border texels clamp to the nearest voxel of the tile: the repeated edge.
    const int j = std::clamp(static_cast<int>(y % a.tile_height) - b, 0, ny - 1);
    for (std::size_t x = 0; x < W; ++x) {
      float* o = rgba + (static_cast<std::size_t>(y) * W + x) * 4;
      const int col = static_cast<int>(x / a.tile_width);
      const int k = row * a.columns + col;
      o[3] = 1.f;
      if (k >= nz) {
        o[0] = o[1] = o[2] = 0.f;
        continue;
      }
      const int i = std::clamp(static_cast<int>(x % a.tile_width) - b, 0, nx - 1);
      const float* s = data + ((static_cast<std::size_t>(i) * ny + j) * nz + k) * channels;
      for (int c = 0; c < 3; ++c) o[c] = s[channels == 3 ? c : 0];
    }
  }
}

}  // namespace lucent
