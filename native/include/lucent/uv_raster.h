// Per-corner values rasterized over a UV layout, and seam padding of the result (issue 10: the
// UV-space texture export). The export rasterizes each texel's surface point (world position) and
// samples the radiance grid there, so a texel holds the value the per-pixel preview shows at the
// same point.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "lucent/interrupt.h"

namespace lucent {

// A square image of `channels` values per texel, row 0 at the bottom (Blender's pixel order):
// values is size*size*channels, covered is size*size flags (1 = a triangle covers the texel).
struct UvImage {
  int size = 0;
  int channels = 0;
  std::vector<float> values;
  std::vector<std::uint8_t> covered;
};

// uv: num_triangles*3*2 corner UVs; corner_values: num_triangles*3*channels values at the same
// corners. Texel (column x, row y) samples uv ((x + 1/2) / size, (y + 1/2) / size) and takes the
// barycentric interpolation of the corners of a triangle that covers it, edges included; where
// triangles overlap in UV space the last one in order wins. Degenerate triangles (zero UV area)
// and texels outside [0, 1]^2 are left uncovered (values 0). Throws InvalidArgument for size < 1,
// channels < 1, null arrays with triangles, or non-finite UVs; Cancelled when interrupter asks
// (polled between triangles, every 2^20 texels visited: T overlapping full-image triangles are T*size^2).
UvImage rasterize_uv(const float* uv, const float* corner_values, std::size_t num_triangles, int channels, int size,
                     Interrupter* interrupter = nullptr);

// Seam padding, `rings` times: every texel not yet filled with a filled 4-neighbour takes the mean
// of those neighbours, so that bilinear lookups at UV seams do not pull in the empty background.
// Filled starts as img.covered, which is left as it was. Only the texels on the filled region's
// border are visited, and it stops when a ring fills nothing, so any rings costs O(size^2) in all.
// Throws InvalidArgument for rings < 0 or an image whose arrays disagree with size and channels.
void fill_seams(UvImage& img, int rings);

}  // namespace lucent
