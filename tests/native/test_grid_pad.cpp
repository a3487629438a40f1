#include "lucent/grid_pad.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "lucent/errors.h"

namespace lucent {
namespace {

GridSpec cube(int n) {
  GridSpec s;
  s.dims = {n, n, n};
  return s;
}

TEST(GridPad, FirstRingTakesTheNearestMediumVoxel) {
  // One medium voxel at the centre of a 5^3 grid holding 7, a second one beside it holding 3.
  GridSpec s = cube(5);
  std::vector<float> v(s.count(), 0.f);
  std::vector<std::uint8_t> m(s.count(), 0);
  v[s.index(2, 2, 2)] = 7.f;
  m[s.index(2, 2, 2)] = 1;
  v[s.index(3, 2, 2)] = 3.f;
  m[s.index(3, 2, 2)] = 1;
  std::vector<std::uint8_t> filled;
  std::vector<float> p = pad_grid(s, 1, v.data(), m.data(), 1, &filled);
  EXPECT_EQ(p[s.index(2, 2, 2)], 7.f);  // medium unchanged
  EXPECT_EQ(p[s.index(3, 2, 2)], 3.f);
  EXPECT_EQ(p[s.index(1, 2, 2)], 7.f);  // face neighbour of the 7 only
  EXPECT_EQ(p[s.index(4, 2, 2)], 3.f);  // face neighbour of the 3 only
  EXPECT_EQ(p[s.index(3, 3, 2)], 3.f);  // face neighbour of 3 (distance 1) beats diagonal of 7 (sqrt 2)
  EXPECT_EQ(p[s.index(2, 3, 2)], 7.f);
  EXPECT_EQ(p[s.index(1, 1, 1)], 7.f);  // corner neighbour (sqrt 3) of the 7 only
  EXPECT_EQ(p[s.index(0, 2, 2)], 0.f);  // two steps away: not padded with one ring
  EXPECT_TRUE(filled[s.index(1, 1, 1)]);
  EXPECT_FALSE(filled[s.index(0, 2, 2)]);
  std::size_t count = 0;
  for (auto f : filled) count += f;
  EXPECT_EQ(count, 4u * 3u * 3u);  // the 4x3x3 block around the two voxels
}

TEST(GridPad, TiesGoToTheLowestIndex) {
  // Voxel (1,1,0) has two medium face neighbours, (0,1,0) and (2,1,0); the lower index wins.
  GridSpec s;
  s.dims = {3, 3, 1};
  std::vector<float> v(s.count(), 0.f);
  std::vector<std::uint8_t> m(s.count(), 0);
  v[s.index(0, 1, 0)] = 1.f;
  m[s.index(0, 1, 0)] = 1;
  v[s.index(2, 1, 0)] = 2.f;
  m[s.index(2, 1, 0)] = 1;
  std::vector<float> p = pad_grid(s, 1, v.data(), m.data(), 1);
  EXPECT_EQ(p[s.index(1, 1, 0)], 1.f);
  EXPECT_EQ(p[s.index(1, 0, 0)], 1.f);  // diagonal to both: still the lower index
}

TEST(GridPad, SecondRingInheritsThroughTheFirstAndChannelsTravelTogether) {
  GridSpec s = cube(5);
  std::vector<float> v(s.count() * 3, 0.f);
  std::vector<std::uint8_t> m(s.count(), 0);
  const std::size_t c = s.index(2, 2, 2);
  m[c] = 1;
  v[3 * c] = 1.f, v[3 * c + 1] = 2.f, v[3 * c + 2] = 3.f;
  std::vector<std::uint8_t> filled;
  std::vector<float> p = pad_grid(s, 3, v.data(), m.data(), 2, &filled);
  for (std::size_t q = 0; q < s.count(); ++q) {
    ASSERT_TRUE(filled[q]);  // two rings cover the whole 5^3 grid
    EXPECT_EQ(p[3 * q], 1.f);
    EXPECT_EQ(p[3 * q + 1], 2.f);
    EXPECT_EQ(p[3 * q + 2], 3.f);
  }
}

TEST(GridPad, TrilinearLookupInsideMediumVoxelsNeverSeesTheOutside) {
  // A 4^3 medium block holding 5 in an 8^3 grid of zeros: after one ring, trilinear interpolation
  // at any point inside a medium voxel reads only 5s (the 3x3x3-block argument of grid_pad.h).
  GridSpec s = cube(8);
  std::vector<float> v(s.count(), 0.f);
  std::vector<std::uint8_t> m(s.count(), 0);
  for (int i = 2; i < 6; ++i)
    for (int j = 2; j < 6; ++j)
      for (int k = 2; k < 6; ++k) {
        v[s.index(i, j, k)] = 5.f;
        m[s.index(i, j, k)] = 1;
      }
  std::vector<float> p = pad_grid(s, 1, v.data(), m.data(), 1);
  // Points at the outer corners of medium voxels (2,2,2) and (5,5,5): the most exposed spots.
  for (double x : {2.0001, 5.9999}) {
    glm::dvec3 g = glm::dvec3(x) - 0.5;
    glm::ivec3 b(glm::floor(g));
    glm::dvec3 t = g - glm::floor(g);
    double acc = 0;
    for (int corner = 0; corner < 8; ++corner) {
      int i = b.x + (corner & 1), j = b.y + ((corner >> 1) & 1), k = b.z + ((corner >> 2) & 1);
      double w = ((corner & 1) ? t.x : 1 - t.x) * (((corner >> 1) & 1) ? t.y : 1 - t.y) *
                 (((corner >> 2) & 1) ? t.z : 1 - t.z);
      acc += w * p[s.index(i, j, k)];
    }
    EXPECT_NEAR(acc, 5.0, 1e-9) << "at " << x;
  }
}

TEST(GridPad, InPlaceAndIntoABufferGiveTheCopy) {
  // Non-cubic grids, one of them a single voxel thick along each axis in turn (the dilation's edge
  // lines), a random medium, up to three rings and three channels.
  std::mt19937 rng(11);
  for (glm::ivec3 dims : {glm::ivec3(9, 6, 5), glm::ivec3(1, 7, 6), glm::ivec3(6, 1, 7), glm::ivec3(7, 6, 1)}) {
    GridSpec s;
    s.dims = dims;
    for (int channels : {1, 3}) {
      std::vector<float> v(s.count() * channels);
      std::vector<std::uint8_t> m(s.count());
      for (auto& x : v) x = std::uniform_real_distribution<float>(0.f, 1.f)(rng);
      for (auto& x : m) x = std::uniform_int_distribution<int>(0, 9)(rng) == 0;
      m[0] = 1, m[1] = 0;  // at least one medium voxel with an empty neighbour to pad
      for (int rings = 0; rings <= 3; ++rings) {
        std::vector<std::uint8_t> filled_copy, filled_into;
        const std::vector<float> copy = pad_grid(s, channels, v.data(), m.data(), rings, &filled_copy);
        std::vector<float> into(v.size(), -1.f), in_place = v;
        pad_grid_into(s, channels, v.data(), m.data(), rings, into.data(), &filled_into);
        pad_grid_into(s, channels, in_place.data(), m.data(), rings, in_place.data());
        EXPECT_EQ(into, copy) << dims.x << "x" << dims.y << "x" << dims.z << " rings " << rings;
        EXPECT_EQ(in_place, copy) << dims.x << "x" << dims.y << "x" << dims.z << " rings " << rings;
        EXPECT_EQ(filled_into, filled_copy);
        if (rings > 0) EXPECT_NE(copy, v);  // something was padded: the test exercises the rings
      }
    }
  }
}

TEST(GridPad, ZeroRingsIsACopyAndBadInputThrows) {
  GridSpec s = cube(2);
  std::vector<float> v = {1, 2, 3, 4, 5, 6, 7, 8};
  std::vector<std::uint8_t> m(8, 0);
  m[0] = 1;
  EXPECT_EQ(pad_grid(s, 1, v.data(), m.data(), 0), v);
  EXPECT_THROW(pad_grid(s, 0, v.data(), m.data()), InvalidArgument);
  EXPECT_THROW(pad_grid(s, 1, v.data(), m.data(), -1), InvalidArgument);
  EXPECT_THROW(pad_grid(s, 1, nullptr, m.data()), InvalidArgument);
  EXPECT_THROW(pad_grid(cube(0), 1, v.data(), m.data()), InvalidArgument);
}

}  // namespace
}  // namespace lucent
