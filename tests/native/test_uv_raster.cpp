#include "lucent/uv_raster.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "lucent/errors.h"

namespace lucent {
namespace {

// Two triangles covering the unit square, values = (u, v) at each corner: every texel centre
// must get its own UV back (a linear function is reproduced exactly by barycentric interpolation).
TEST(UvRaster, LinearValuesAreReproducedAtTexelCentres) {
  const std::vector<float> uv = {0, 0, 1, 0, 1, 1, 0, 0, 1, 1, 0, 1};
  std::vector<float> values = uv;  // C = 2: the UV itself
  const int size = 8;
  UvImage img = rasterize_uv(uv.data(), values.data(), 2, 2, size);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const std::size_t p = std::size_t(y) * size + x;
      ASSERT_EQ(img.covered[p], 1) << x << "," << y;
      EXPECT_NEAR(img.values[p * 2], (x + 0.5) / size, 1e-6);
      EXPECT_NEAR(img.values[p * 2 + 1], (y + 0.5) / size, 1e-6);
    }
}

TEST(UvRaster, HalfSquareCoversOneSideAndSeamsFill) {
  // The lower-right triangle only: texels above the diagonal stay uncovered.
  const std::vector<float> uv = {0, 0, 1, 0, 1, 1};
  const std::vector<float> values = {2, 2, 2};  // C = 1, constant
  UvImage img = rasterize_uv(uv.data(), values.data(), 1, 1, 4);
  EXPECT_EQ(img.covered[0 * 4 + 3], 1);  // (x 3, y 0): below the diagonal
  EXPECT_EQ(img.covered[3 * 4 + 0], 0);  // (x 0, y 3): above it
  EXPECT_EQ(img.values[3 * 4 + 0], 0.f);
  fill_seams(img, 1);
  EXPECT_EQ(img.covered[3 * 4 + 0], 0);         // coverage is what the triangles covered
  EXPECT_FLOAT_EQ(img.values[2 * 4 + 1], 2.f);  // (1, 2): next to the diagonal, filled
  EXPECT_EQ(img.values[3 * 4 + 0], 0.f);        // three steps away: not within one ring
  fill_seams(img, 3);                           // from the coverage again, three rings
  EXPECT_FLOAT_EQ(img.values[3 * 4 + 0], 2.f);
}

TEST(UvRaster, DegenerateAndOutsideTrianglesCoverNothing) {
  const std::vector<float> uv = {0.2f, 0.2f, 0.5f, 0.5f, 0.8f, 0.8f, 2, 2, 3, 2, 3, 3};
  const std::vector<float> values(2 * 3, 1.f);
  UvImage img = rasterize_uv(uv.data(), values.data(), 2, 1, 16);
  for (std::uint8_t c : img.covered) EXPECT_EQ(c, 0);
}

TEST(UvRaster, BadInputThrows) {
  const std::vector<float> uv = {0, 0, 1, 0, std::nanf(""), 1};
  const std::vector<float> values(3, 1.f);
  EXPECT_THROW(rasterize_uv(uv.data(), values.data(), 1, 1, 4), InvalidArgument);
  EXPECT_THROW(rasterize_uv(uv.data(), values.data(), 1, 1, 0), InvalidArgument);
  EXPECT_THROW(rasterize_uv(uv.data(), values.data(), 1, 0, 4), InvalidArgument);
  UvImage img;
  EXPECT_THROW(fill_seams(img, -1), InvalidArgument);
}

// Fuzz reproducers (issue 17). UVs of 1e30 put the bounding box past int before the clamp (UBSan
// float-cast-overflow); finite UVs near float's limit overflow the determinant to inf.
TEST(UvRaster, HugeUvsCoverWhatTheyCoverWithoutOverflow) {
  const std::vector<float> uv = {-1e30f, -1e30f, 1e30f,  -1e30f, 0,      1e30f,   // covers the whole image
                                 3e38f,  3e38f,  -3e38f, 3e38f,  -3e38f, -3e38f,  // det overflows: skipped
                                 2e30f,  2e30f,  3e30f,  2e30f,  3e30f,  3e30f};  // far outside
  const std::vector<float> values(3 * 3, 1.f);
  UvImage img = rasterize_uv(uv.data(), values.data(), 3, 1, 8);
  for (std::uint8_t c : img.covered) EXPECT_EQ(c, 1);
  for (float v : img.values) EXPECT_FLOAT_EQ(v, 1.f);
}

// The border-list fill_seams against the ring-by-ring definition (every unfilled texel with a
// filled 4-neighbour takes their mean, reading the state before the ring), on a sparse random image.
TEST(UvRaster, FillSeamsMatchesTheRingDefinitionAndStopsWhenFull) {
  const int S = 23, C = 2;
  UvImage img;
  img.size = S;
  img.channels = C;
  img.values.assign(std::size_t(S) * S * C, 0.f);
  img.covered.assign(std::size_t(S) * S, 0);
  std::uint32_t state = 12345;  // a fixed LCG: the same image every run
  for (std::size_t p = 0; p < img.covered.size(); ++p) {
    state = state * 1664525u + 1013904223u;
    if (state % 17 == 0) {
      img.covered[p] = 1;
      img.values[p * C] = float(state % 1000);
      img.values[p * C + 1] = -float(p);
    }
  }
  for (int rings : {0, 1, 3, 2 * S}) {
    UvImage want = img, got = img;
    std::vector<std::uint8_t> filled = img.covered;
    for (int r = 0; r < rings; ++r) {
      std::vector<std::uint8_t> next = filled;
      for (int y = 0; y < S; ++y)
        for (int x = 0; x < S; ++x) {
          const std::size_t p = std::size_t(y) * S + x;
          if (filled[p]) continue;
          float sum[C] = {0, 0};
          int n = 0;
          const int nx[4] = {x + 1, x - 1, x, x}, ny[4] = {y, y, y + 1, y - 1};
          for (int k = 0; k < 4; ++k) {
            if (nx[k] < 0 || ny[k] < 0 || nx[k] >= S || ny[k] >= S) continue;
            const std::size_t q = std::size_t(ny[k]) * S + nx[k];
            if (!filled[q]) continue;
            for (int c = 0; c < C; ++c) sum[c] += want.values[q * C + c];
            ++n;
          }
          if (n == 0) continue;
          for (int c = 0; c < C; ++c) want.values[p * C + c] = sum[c] / float(n);
          next[p] = 1;
        }
      filled.swap(next);
    }
    fill_seams(got, rings);
    EXPECT_EQ(got.values, want.values) << "rings " << rings;
    EXPECT_EQ(got.covered, img.covered);
  }
  // 2^31 - 1 rings: the fuzz input that scanned the image that many times. The fill stops once full.
  UvImage all = img, full = img;
  fill_seams(all, 2 * S);
  fill_seams(full, std::numeric_limits<int>::max());
  EXPECT_EQ(full.values, all.values);
  UvImage bad = img;
  bad.values.pop_back();
  EXPECT_THROW(fill_seams(bad, 1), InvalidArgument);
}

// T overlapping full-image triangles are T * size^2 texels: the interrupter is polled as they go.
TEST(UvRaster, RasterizationCanBeCancelled) {
  struct CancelAfter : Interrupter {
    int polls = 0;
    bool poll(double) override { return ++polls > 2; }
  } cancel;
  std::vector<float> uv, values;
  for (int t = 0; t < 64; ++t) {
    uv.insert(uv.end(), {0, 0, 2, 0, 0, 2});
    values.insert(values.end(), {1, 1, 1});
  }
  EXPECT_THROW(rasterize_uv(uv.data(), values.data(), 64, 1, 512, &cancel), Cancelled);
  EXPECT_EQ(cancel.polls, 3);
}

}  // namespace
}  // namespace lucent
