#include "lucent/radiance.h"

#include <gtest/gtest.h>

#include "voxel_test_meshes.h"

#include <cfloat>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "lucent/errors.h"
#include "lucent/fresnel.h"

namespace lucent {

namespace {

// Axis-aligned box [lo, hi], 12 outward-facing triangles (voxel_test_meshes.h).
struct Box : testing::TestMesh {
  Box(glm::dvec3 lo, glm::dvec3 hi) : TestMesh(testing::box_mesh(lo, hi)) {}
};

}  // namespace

TEST(Inject, UniformSunOnASlabGivesFtTimesIrradiance) {
  // Voxels of 0.1 m on [0, 1.2]^2 x [0, 0.8]; the slab's faces sit inside voxels (not on their
  // boundaries) so every texel lands in one voxel without ambiguity.
  GridSpec g;
  g.voxel_size = 0.1;
  g.dims = {12, 12, 8};
  Box slab({0.23, 0.23, 0.23}, {0.97, 0.97, 0.57});
  std::vector<std::uint8_t> mask(g.count(), 0);
  for (int i = 2; i <= 9; ++i)
    for (int j = 2; j <= 9; ++j)
      for (int k = 2; k <= 5; ++k) mask[g.index(i, j, k)] = 1;
  const double E = 5.0, eta = 1.4;
  for (int N : {1, 2, 3}) {
    Light sun;
    sun.direction = {0, 0, -1};
    sun.strength = E;
    RsmParams rp;
    rp.factor = N;
    auto tx = render_rsm(slab.view(), sun, g, rp);
    std::vector<float> seeds(g.count() * 3);
    inject_seeds(tx, g, mask.data(), N, eta, 3, seeds.data());
    const double P = fresnel_transmittance(eta, 1.0) * E;
    for (int i = 0; i < 12; ++i)
      for (int j = 0; j < 12; ++j)
        for (int k = 0; k < 8; ++k) {
          float s = seeds[3 * g.index(i, j, k)];
          bool interior_top = i >= 3 && i <= 8 && j >= 3 && j <= 8 && k == 5;
          if (interior_top) {
            EXPECT_NEAR(s, -std::log(P), 1e-5) << "N " << N << " voxel " << i << "," << j;
          } else if (k != 5) {
            EXPECT_TRUE(std::isinf(s)) << "seed off the lit layer at " << i << "," << j << "," << k;
          }
        }
    // Power is conserved: sum P_v voxel^2 = Ft E times the area the texels cover (texel centres
    // at (k + 1/2) pitch inside [0.23, 0.97] on each axis).
    double pitch = 0.1 / N;
    int covered = 0;
    for (int k = 0; (k + 0.5) * pitch < 1.2; ++k) covered += (k + 0.5) * pitch >= 0.23 && (k + 0.5) * pitch <= 0.97;
    double power = 0;
    for (std::size_t v = 0; v < g.count(); ++v)
      if (std::isfinite(seeds[3 * v])) power += std::exp(-double(seeds[3 * v])) * 0.01;
    EXPECT_NEAR(power, P * std::pow(covered * pitch, 2), 1e-4 * P) << "N " << N;
  }
  // One channel: luminance of the colour.
  Light sun;
  sun.direction = {0, 0, -1};
  sun.strength = E;
  sun.color = {1.0, 0.5, 0.0};
  auto tx = render_rsm(slab.view(), sun, g, RsmParams{});
  std::vector<float> seeds(g.count());
  inject_seeds(tx, g, mask.data(), 2, eta, 1, seeds.data());
  double lum = 0.2126 * 1.0 + 0.7152 * 0.5;
  EXPECT_NEAR(seeds[g.index(5, 5, 5)], -std::log(fresnel_transmittance(eta, 1.0) * E * lum), 1e-5);
}

TEST(Inject, TexelInAnEmptyVoxelStepsInward) {
  GridSpec g;
  g.voxel_size = 1.0;
  g.dims = {4, 4, 4};
  std::vector<std::uint8_t> mask(g.count(), 0);
  mask[g.index(1, 1, 1)] = 1;
  RsmTexel t{};
  t.position = {1.5f, 1.5f, 2.4f};  // in voxel (1,1,2), empty
  t.normal = {0, 0, 1};
  t.flux = {1, 1, 1};
  t.cos_theta = 1;
  std::vector<float> seeds(g.count());
  inject_seeds({t}, g, mask.data(), 1, 1.0, 1, seeds.data());
  EXPECT_NEAR(seeds[g.index(1, 1, 1)], 0.0, 1e-6);  // Ft(1) = 1, P = 1 W / 1 m^2
  // Three voxels away: dropped.
  t.position = {1.5f, 1.5f, 3.9f};
  mask[g.index(1, 1, 1)] = 0;
  mask[g.index(1, 1, 0)] = 1;
  inject_seeds({t}, g, mask.data(), 1, 1.0, 1, seeds.data());
  for (float s : seeds) EXPECT_TRUE(std::isinf(s));
}

TEST(Emit, ExtremesAreFiniteNonNegativeAndNeverDenormal) {
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<float> n = {-1e30f, -100.f, 0.f, 87.f, 88.f, 104.f, 1e30f, inf, -inf, std::nanf("")};
  std::vector<float> L(n.size());
  const double ft = diffuse_transmittance(1.4);
  emit_radiance(n.data(), n.size(), ft, L.data());
  for (std::size_t i = 0; i < n.size(); ++i) {
    EXPECT_TRUE(std::isfinite(L[i])) << n[i];
    EXPECT_GE(L[i], 0.f) << n[i];
    EXPECT_TRUE(L[i] == 0.f || std::fpclassify(L[i]) == FP_NORMAL) << "denormal at n = " << n[i];
  }
  EXPECT_EQ(L[0], FLT_MAX);
  EXPECT_EQ(L[1], FLT_MAX);  // ft e^100 is past the float range: saturated, not inf
  float m50 = -50.f, l50;
  emit_radiance(&m50, 1, ft, &l50);
  EXPECT_NEAR(l50 / (ft * std::exp(50.0)), 1.0, 1e-6);
  EXPECT_NEAR(L[2], ft, 1e-7);
  EXPECT_EQ(L[3], 0.f);  // ft e^-87 is below FLT_MIN: flushed to exactly 0
  EXPECT_EQ(L[4], 0.f);
  EXPECT_EQ(L[6], 0.f);
  EXPECT_EQ(L[7], 0.f);
  EXPECT_EQ(L[9], 0.f);
  float a = 86.f;
  float la;
  emit_radiance(&a, 1, 1.0, &la);
  EXPECT_NEAR(la / std::exp(-86.0), 1.0, 1e-5);
}

TEST(SamplePoints, ReproducesALinearFieldAndIgnoresInvalidVoxels) {
  GridSpec g;
  g.origin = {-0.3, 0.2, 1.0};
  g.voxel_size = 0.05;
  g.dims = {10, 12, 9};
  std::vector<float> f(g.count() * 2);
  std::vector<std::uint8_t> valid(g.count(), 0);
  auto lin = [](glm::dvec3 p) { return 1.0 + 2.0 * p.x - 3.0 * p.y + 0.5 * p.z; };
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 12; ++j)
      for (int k = 0; k < 9; ++k) {
        std::size_t v = g.index(i, j, k);
        bool ok = k <= 5;  // valid: the lower part only
        valid[v] = ok;
        glm::dvec3 c = g.centre(i, j, k);
        f[2 * v] = ok ? float(lin(c)) : 1e6f;
        f[2 * v + 1] = ok ? float(-lin(c)) : 1e6f;
      }
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<float> pts, out;
  for (int q = 0; q < 200; ++q) {
    // Inside the valid block's centres: every trilinear corner is valid.
    glm::dvec3 p = g.centre(0, 0, 0) + glm::dvec3(u(rng) * 9, u(rng) * 11, u(rng) * 5) * g.voxel_size;
    pts.insert(pts.end(), {float(p.x), float(p.y), float(p.z)});
  }
  out.resize(pts.size() / 3 * 2);
  sample_points(g, 2, f.data(), valid.data(), pts.data(), pts.size() / 3, out.data());
  for (std::size_t q = 0; q < pts.size() / 3; ++q) {
    glm::dvec3 p(pts[3 * q], pts[3 * q + 1], pts[3 * q + 2]);
    EXPECT_NEAR(out[2 * q], lin(p), 1e-5);
    EXPECT_NEAR(out[2 * q + 1], -lin(p), 1e-5);
  }
  // Points near and past the valid block's top: never the 1e6 of invalid voxels.
  pts.clear();
  for (int q = 0; q < 200; ++q) {
    glm::dvec3 p = g.origin + glm::dvec3(u(rng) * 10, u(rng) * 12, 5 + u(rng) * 2.4) * g.voxel_size;
    pts.insert(pts.end(), {float(p.x), float(p.y), float(p.z)});
  }
  out.assign(pts.size() / 3 * 2, -1.f);
  sample_points(g, 2, f.data(), valid.data(), pts.data(), pts.size() / 3, out.data());
  for (float o : out) EXPECT_LT(std::fabs(o), 100.f);
  // Fallback: 1.6 voxels above the last valid centre takes the nearest valid voxel; 3 voxels: 0.
  glm::dvec3 c = g.centre(4, 4, 5);
  float p1[3] = {float(c.x), float(c.y), float(c.z + 1.6 * g.voxel_size)};
  float p2[3] = {float(c.x), float(c.y), float(c.z + 3.0 * g.voxel_size)};
  float o1[2], o2[2];
  sample_points(g, 2, f.data(), valid.data(), p1, 1, o1);
  sample_points(g, 2, f.data(), valid.data(), p2, 1, o2);
  EXPECT_FLOAT_EQ(o1[0], f[2 * g.index(4, 4, 5)]);
  EXPECT_EQ(o2[0], 0.f);
  EXPECT_EQ(o2[1], 0.f);
}

}  // namespace lucent
