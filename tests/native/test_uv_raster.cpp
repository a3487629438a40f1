#include "lucent/uv_raster.h"

#include <gtest/gtest.h>

#include <cmath>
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

}  // namespace
}  // namespace lucent
