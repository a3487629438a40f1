#include "lucent/slice_atlas.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "lucent/errors.h"
#include "lucent/grid.h"

namespace lucent {
namespace {

TEST(SliceAtlas, LayoutIsNearSquareAndFits) {
  SliceAtlas a = slice_atlas_layout({64, 64, 64});
  EXPECT_EQ(a.tile_width, 66);
  EXPECT_EQ(a.tile_height, 66);
  EXPECT_EQ(a.columns, 8);
  EXPECT_EQ(a.rows, 8);
  EXPECT_EQ(a.width, 528);
  EXPECT_EQ(a.height, 528);
  SliceAtlas b = slice_atlas_layout({128, 128, 128});
  EXPECT_GE(b.columns * b.rows, 128);
  EXPECT_LE(std::max(b.width, b.height), 16384);
  // A flat grid: one row of tiles beats a tall column.
  SliceAtlas c = slice_atlas_layout({4, 40, 3}, 0);
  EXPECT_EQ(c.columns, 3);
  EXPECT_EQ(c.rows, 1);
  EXPECT_THROW(slice_atlas_layout({100, 100, 100}, 1, 500), BudgetExceeded);
  EXPECT_THROW(slice_atlas_layout({0, 1, 1}), InvalidArgument);
}

// The mapping written in slice_atlas.h, evaluated independently of pack_slices.
float texel(const std::vector<float>& rgba, const SliceAtlas& a, int x, int y, int c) {
  return rgba[(static_cast<std::size_t>(y) * a.width + x) * 4 + c];
}

TEST(SliceAtlas, PackFollowsTheDocumentedMappingWithRepeatedBorders) {
  GridSpec s;
  s.dims = {3, 2, 5};
  std::vector<float> data(s.count() * 3);
  auto value = [](int i, int j, int k, int c) { return 100.f * k + 10.f * j + i + 0.25f * c; };
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 2; ++j)
      for (int k = 0; k < 5; ++k)
        for (int c = 0; c < 3; ++c) data[s.index(i, j, k) * 3 + c] = value(i, j, k, c);
  SliceAtlas a = slice_atlas_layout(s.dims, 1);
  ASSERT_EQ(a.tile_width, 5);
  ASSERT_EQ(a.tile_height, 4);
  std::vector<float> rgba(static_cast<std::size_t>(a.width) * a.height * 4, -1.f);
  pack_slices(a, 3, data.data(), rgba.data());
  for (int k = 0; k < 5; ++k) {
    const int x0 = (k % a.columns) * a.tile_width, y0 = (k / a.columns) * a.tile_height;
    for (int tx = 0; tx < a.tile_width; ++tx)
      for (int ty = 0; ty < a.tile_height; ++ty) {
        const int i = std::clamp(tx - 1, 0, 2), j = std::clamp(ty - 1, 0, 1);
        for (int c = 0; c < 3; ++c) ASSERT_EQ(texel(rgba, a, x0 + tx, y0 + ty, c), value(i, j, k, c));
        ASSERT_EQ(texel(rgba, a, x0 + tx, y0 + ty, 3), 1.f);
      }
  }
  // Unused tiles are black.
  for (int k = 5; k < a.columns * a.rows; ++k) {
    const int x0 = (k % a.columns) * a.tile_width, y0 = (k / a.columns) * a.tile_height;
    EXPECT_EQ(texel(rgba, a, x0 + 2, y0 + 2, 0), 0.f);
  }
}

TEST(SliceAtlas, TwoBilinearLookupsAndALerpAreTrilinear) {
  // A linear field f = 1 + 2x + 3y + 5z (voxel coordinates) is reproduced exactly by the
  // documented lookup: clamp, two bilinear fetches in slices floor(gz) and floor(gz)+1, lerp.
  GridSpec s;
  s.dims = {4, 5, 6};
  std::vector<float> data(s.count());
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 6; ++k) data[s.index(i, j, k)] = 1.f + 2.f * i + 3.f * j + 5.f * k;
  SliceAtlas a = slice_atlas_layout(s.dims, 1);
  std::vector<float> rgba(static_cast<std::size_t>(a.width) * a.height * 4);
  pack_slices(a, 1, data.data(), rgba.data());
  auto bilinear = [&](double u, double v) {  // texel centres at (x + 1/2) / width, as GPUs and Cycles do
    double x = u * a.width - 0.5, y = v * a.height - 0.5;
    int x0 = int(std::floor(x)), y0 = int(std::floor(y));
    double tx = x - x0, ty = y - y0;
    auto at = [&](int xx, int yy) { return double(texel(rgba, a, xx, yy, 0)); };
    return (1 - ty) * ((1 - tx) * at(x0, y0) + tx * at(x0 + 1, y0)) +
           ty * ((1 - tx) * at(x0, y0 + 1) + tx * at(x0 + 1, y0 + 1));
  };
  for (glm::dvec3 g : {glm::dvec3(0.3, 1.7, 2.25), glm::dvec3(2.9, 3.99, 0.01), glm::dvec3(-0.4, 4.3, 5.0)}) {
    glm::dvec3 q = glm::clamp(g, glm::dvec3(0.0), glm::dvec3(s.dims - 1));
    int k0 = int(std::floor(q.z)), k1 = std::min(k0 + 1, s.dims.z - 1);
    double t = q.z - k0;
    double f[2];
    for (int n = 0; n < 2; ++n) {
      int k = n ? k1 : k0;
      double u = ((k % a.columns) * a.tile_width + a.border + q.x + 0.5) / a.width;
      double v = ((k / a.columns) * a.tile_height + a.border + q.y + 0.5) / a.height;
      f[n] = bilinear(u, v);
    }
    EXPECT_NEAR((1 - t) * f[0] + t * f[1], 1 + 2 * q.x + 3 * q.y + 5 * q.z, 1e-4) << g.x << " " << g.y << " " << g.z;
  }
}

TEST(SliceAtlas, BadInputThrows) {
  SliceAtlas a = slice_atlas_layout({2, 2, 2});
  std::vector<float> data(8 * 3), rgba(static_cast<std::size_t>(a.width) * a.height * 4);
  EXPECT_THROW(pack_slices(a, 2, data.data(), rgba.data()), InvalidArgument);
  SliceAtlas bad = a;
  bad.width += 1;
  EXPECT_THROW(pack_slices(bad, 3, data.data(), rgba.data()), InvalidArgument);
}

// Fuzz reproducers (issue 17): a border near 2^30 overflowed dims + 2 * border (UBSan), and a deep
// grid with a large max_size looped over every column count.
TEST(SliceAtlas, HugeBordersAndDepthsAreRefusedOrBounded) {
  EXPECT_THROW(slice_atlas_layout({4, 4, 4}, 1 << 30, 1 << 30), InvalidArgument);
  EXPECT_THROW(slice_atlas_layout({4, 4, 4}, std::numeric_limits<int>::max(), std::numeric_limits<int>::max()),
               InvalidArgument);
  EXPECT_THROW(slice_atlas_layout({4, 4, 4}, kMaxAtlasBorder + 1), InvalidArgument);  // only multiplies the atlas
  EXPECT_EQ(slice_atlas_layout({4, 4, 4}, kMaxAtlasBorder).tile_width, 4 + 2 * kMaxAtlasBorder);
  // A tile wider than max_size is still a budget error.
  EXPECT_THROW(slice_atlas_layout({5000, 4, 4}, 1, 4096), BudgetExceeded);
  SliceAtlas deep = slice_atlas_layout({1, 1, std::numeric_limits<int>::max()}, 0, 1 << 20);
  EXPECT_LE(deep.width, 1 << 20);
  EXPECT_GE(std::int64_t(deep.columns) * deep.rows, std::numeric_limits<int>::max());
}

}  // namespace
}  // namespace lucent
