#include "lucent/bake.h"
#include "lucent/medium_source.h"

#include <gtest/gtest.h>

#include "voxel_test_meshes.h"

#include <cmath>
#include <vector>

#include "lucent/errors.h"
#include "lucent/fresnel.h"

namespace lucent {

namespace {

// Axis-aligned box [lo, hi], 12 outward-facing triangles (voxel_test_meshes.h).
struct Box : testing::TestMesh {
  Box(glm::dvec3 lo, glm::dvec3 hi) : TestMesh(testing::box_mesh(lo, hi)) {}
};

// Points on the exit face z = T of the slab [0,1]^2 x [0,T], away from its sides.
std::vector<float> exit_points(double T) {
  std::vector<float> p;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) p.insert(p.end(), {float(0.3 + 0.1 * i), float(0.3 + 0.1 * j), float(T)});
  return p;
}

double mean(const std::vector<float>& x, int channels, int c) {
  double s = 0;
  for (std::size_t i = c; i < x.size(); i += channels) s += x[i];
  return s / (x.size() / channels);
}

// A slab lit from behind (light enters at z = 0, we read z = T).
BakeResult back_lit_slab(double T, float sigma, int threads = 0, int channels = 3, int resolution = 48) {
  Box slab({0, 0, 0}, {1, 1, T});
  Light sun;
  sun.direction = {0, 0, 1};
  sun.strength = 4.0;
  Medium m;
  m.sigma_t = {sigma, sigma, sigma};
  BakeParams p;
  p.model = Model::Paper;  // the pre-issue-9 defaults this test was written for
  p.connectivity = 26;
  p.voxelize.resolution = resolution;
  p.threads = threads;
  p.channels = channels;
  auto pts = exit_points(T);
  return cpu::bake(slab.view(), {sun}, {m}, nullptr, nullptr, pts.data(), pts.size() / 3, p);
}

}  // namespace

TEST(Bake, BackLitSlabTransmitsBeerLambert) {
  const double T = 0.25, sigma = 8.0;
  BakeResult r = back_lit_slab(T, float(sigma));
  const double h = r.grid.spec.voxel_size;
  const double expected = diffuse_transmittance(1.4) * fresnel_transmittance(1.4, 1.0) * 4.0 * std::exp(-sigma * T);
  // Discretization: seeds sit in the entry layer of voxels and the exit face samples the last
  // layers, so the path is T within about two voxels.
  for (int c = 0; c < 3; ++c) {
    double L = mean(r.point_radiance, 3, c);
    EXPECT_NEAR(std::log(L / expected), 0.0, sigma * 2 * h) << "L " << L << " expected " << expected;
  }
  EXPECT_GT(r.times.total_ms, 0.0);
  EXPECT_GE(r.times.total_ms, r.times.solve_ms);
  EXPECT_TRUE(r.volume.empty());
}

TEST(Bake, ThickerAndDenserAreDarker) {
  double prev = INFINITY;
  for (double T : {0.1, 0.2, 0.3, 0.4}) {
    double L = mean(back_lit_slab(T, 8.f, 0, 3, 32).point_radiance, 3, 0);
    EXPECT_LT(L, prev) << "T " << T;
    EXPECT_GT(L, 0.0);
    prev = L;
  }
  prev = INFINITY;
  for (float s : {1.f, 4.f, 16.f, 64.f}) {
    double L = mean(back_lit_slab(0.2, s, 0, 3, 32).point_radiance, 3, 0);
    EXPECT_LT(L, prev) << "sigma " << s;
    prev = L;
  }
}

TEST(Bake, DeterministicForAnyThreadCountAndGreyMatchesOneChannel) {
  BakeResult a = back_lit_slab(0.2, 8.f, 1), b = back_lit_slab(0.2, 8.f, 2);
  ASSERT_EQ(a.point_radiance.size(), b.point_radiance.size());
  for (std::size_t i = 0; i < a.point_radiance.size(); ++i) EXPECT_EQ(a.point_radiance[i], b.point_radiance[i]);
  // A grey light and medium: the three channels equal each other and the one-channel bake.
  BakeResult g = back_lit_slab(0.2, 8.f, 0, 1);
  for (std::size_t q = 0; q < g.point_radiance.size(); ++q) {
    EXPECT_EQ(a.point_radiance[3 * q], a.point_radiance[3 * q + 1]);
    EXPECT_EQ(a.point_radiance[3 * q], a.point_radiance[3 * q + 2]);
    EXPECT_FLOAT_EQ(g.point_radiance[q], a.point_radiance[3 * q]);
  }
}

TEST(Bake, ColouredMediumAndVolumeAndDensity) {
  Box slab({0, 0, 0}, {1, 1, 0.2});
  Light sun;
  sun.direction = {0, 0, 1};
  Medium m;
  m.sigma_t = {2.f, 8.f, 32.f};
  BakeParams p;
  p.model = Model::Paper;  // the pre-issue-9 defaults this test was written for
  p.connectivity = 26;
  p.voxelize.resolution = 32;
  p.return_volume = true;
  auto pts = exit_points(0.2);
  BakeResult r = cpu::bake(slab.view(), {sun}, {m}, nullptr, nullptr, pts.data(), pts.size() / 3, p);
  double R = mean(r.point_radiance, 3, 0), G = mean(r.point_radiance, 3, 1), B = mean(r.point_radiance, 3, 2);
  EXPECT_GT(R, G);
  EXPECT_GT(G, B);
  ASSERT_EQ(r.volume.size(), r.grid.spec.count() * 3);
  ASSERT_EQ(r.paths.size(), r.grid.spec.count() * 3);
  // A density of 2 everywhere equals doubling sigma.
  float two = 2.f;
  DensityField d;
  d.spec.dims = {1, 1, 1};
  d.spec.origin = {-5, -5, -5};
  d.spec.voxel_size = 10.0;
  d.data = &two;
  const MediumSource two_everywhere = world_grid_source(d);
  BakeResult rd = cpu::bake(slab.view(), {sun}, {m}, nullptr, &two_everywhere, pts.data(), pts.size() / 3, p);
  Medium m2 = m;
  for (auto& s : m2.sigma_t) s *= 2;
  BakeResult r2 = cpu::bake(slab.view(), {sun}, {m2}, nullptr, nullptr, pts.data(), pts.size() / 3, p);
  for (std::size_t i = 0; i < rd.point_radiance.size(); ++i)
    EXPECT_FLOAT_EQ(rd.point_radiance[i], r2.point_radiance[i]);
}

TEST(Bake, TriangleMediaCarryInward) {
  // The same slab with every triangle's medium the light one, then the dense one: the media ids
  // reach the voxels through triangle_media, and the dense slab's exit is far darker.
  Box slab({0, 0, 0}, {1, 1, 0.2});
  Light sun;
  sun.direction = {0, 0, 1};
  Medium light_m, dense_m;
  light_m.sigma_t = {2.f, 2.f, 2.f};
  dense_m.sigma_t = {40.f, 40.f, 40.f};
  std::vector<std::int32_t> ids(12, 0);
  BakeParams p;
  p.model = Model::Paper;  // the pre-issue-9 defaults this test was written for
  p.connectivity = 26;
  p.voxelize.resolution = 32;
  auto pts = exit_points(0.2);
  BakeResult all_light =
      cpu::bake(slab.view(), {sun}, {light_m, dense_m}, ids.data(), nullptr, pts.data(), pts.size() / 3, p);
  for (int f = 0; f < 12; ++f) ids[f] = 1;
  BakeResult all_dense =
      cpu::bake(slab.view(), {sun}, {light_m, dense_m}, ids.data(), nullptr, pts.data(), pts.size() / 3, p);
  EXPECT_GT(mean(all_light.point_radiance, 3, 0), 10 * mean(all_dense.point_radiance, 3, 0));
}

TEST(Bake, TwoMediaSideBySideEachDarkenTheirOwnHalf) {
  // Two boxes side by side as one mesh, x in [0, 0.5] light and [0.5, 1] dense: each voxel takes the
  // medium of its nearest triangle, so the exit face is bright over the left half only.
  testing::TestMesh left = testing::box_mesh(glm::dvec3(0, 0, 0), glm::dvec3(0.5, 1, 0.2));
  testing::TestMesh both = left, right = testing::box_mesh(glm::dvec3(0.5, 0, 0), glm::dvec3(1, 1, 0.2));
  const std::int32_t base = std::int32_t(left.vertices.size() / 3);
  both.vertices.insert(both.vertices.end(), right.vertices.begin(), right.vertices.end());
  for (std::int32_t v : right.triangles) both.triangles.push_back(base + v);
  std::vector<std::int32_t> ids(both.triangles.size() / 3, 0);
  std::fill(ids.begin() + std::ptrdiff_t(left.triangles.size() / 3), ids.end(), 1);
  Light sun;
  sun.direction = {0, 0, 1};
  Medium light_m, dense_m;
  light_m.sigma_t = {2.f, 2.f, 2.f};
  dense_m.sigma_t = {40.f, 40.f, 40.f};
  BakeParams p;
  p.model = Model::Paper;  // the pre-issue-9 defaults this test was written for
  p.connectivity = 26;
  p.voxelize.resolution = 48;
  const std::vector<float> pts = {0.2f, 0.5f, 0.2f, 0.8f, 0.5f, 0.2f};  // over the left, then the right half
  BakeResult r = cpu::bake(both.view(), {sun}, {light_m, dense_m}, ids.data(), nullptr, pts.data(), 2, p);
  const float lit = r.point_radiance[0], dark = r.point_radiance[3];
  EXPECT_GT(lit, 0.f);
  // exp(-2 * 0.2) against exp(-40 * 0.2): a ratio of about 2000, whatever the discretization.
  EXPECT_GT(lit, 100.f * dark) << "light half " << lit << ", dense half " << dark;
}

TEST(Bake, RejectsBadInputAndCancels) {
  Box slab({0, 0, 0}, {1, 1, 0.2});
  Light sun;
  Medium m;
  float pt[3] = {0.5f, 0.5f, 0.2f};
  BakeParams p;
  p.model = Model::Paper;  // the pre-issue-9 defaults this test was written for
  p.connectivity = 26;
  p.voxelize.resolution = 16;
  p.channels = 2;
  EXPECT_THROW(cpu::bake(slab.view(), {sun}, {m}, nullptr, nullptr, pt, 1, p), InvalidArgument);
  p.channels = 3;
  p.rsm_factor = 0;
  EXPECT_THROW(cpu::bake(slab.view(), {sun}, {m}, nullptr, nullptr, pt, 1, p), InvalidArgument);
  p.rsm_factor = 2;
  EXPECT_THROW(cpu::bake(slab.view(), {sun}, {}, nullptr, nullptr, pt, 1, p), InvalidArgument);
  Medium bad = m;
  bad.sigma_t[1] = -1.f;
  EXPECT_THROW(cpu::bake(slab.view(), {sun}, {bad}, nullptr, nullptr, pt, 1, p), InvalidArgument);
  float nanpt[3] = {0.f, NAN, 0.f};
  EXPECT_THROW(cpu::bake(slab.view(), {sun}, {m}, nullptr, nullptr, nanpt, 1, p), InvalidArgument);

  struct CancelAt : Interrupter {
    int calls = 0;
    bool poll(double) override { return ++calls > 2; }
  } cancel;
  EXPECT_THROW(cpu::bake(slab.view(), {sun}, {m}, nullptr, nullptr, pt, 1, p, &cancel), Cancelled);
  // No lights: nothing is lit, everything is 0 (not NaN).
  BakeResult dark = cpu::bake(slab.view(), {}, {m}, nullptr, nullptr, pt, 1, p);
  for (float x : dark.point_radiance) EXPECT_EQ(x, 0.f);
}

}  // namespace lucent
