#include "lucent/model.h"

#include <gtest/gtest.h>

#include "voxel_test_meshes.h"

#include <cmath>
#include <vector>

#include "lucent/bake.h"
#include "lucent/errors.h"
#include "lucent/fresnel.h"

namespace lucent {

namespace {

Medium grey_medium(float sigma, float albedo, float g = 0.f) {
  Medium m;
  m.sigma_t = {sigma, sigma, sigma};
  m.albedo = {albedo, albedo, albedo};
  m.anisotropy = g;
  return m;
}

// A width x width x T slab centred in x, y, from z = 0 to z = T, as 12 triangles.
struct Slab : testing::TestMesh {
  Slab(double width, double T)
      : TestMesh(testing::box_mesh(glm::dvec3(-width / 2, -width / 2, 0), glm::dvec3(width / 2, width / 2, T))) {}
};

}  // namespace

TEST(Model, EdgeSigmaIsDiffusionWithFloor) {
  CalibratedParams p;
  p.scale = 1.0;
  p.absorption_floor = 0.0;
  // b = 0, a = 1: exactly diffusion theory's sigma_tr = sqrt(3 sigma_a sigma_t') (g = 0.5 included).
  const double st = 500.0, al = 0.9, g = 0.5;
  const double sa = (1 - al) * st, stp = (1 - g * al) * st;
  EXPECT_NEAR(calibrated_edge_sigma(st, al, g, p), std::sqrt(3 * sa * stp), 1e-9);
  // A pure absorber (alpha = 0, g = 0) gives sqrt(3) sigma_t.
  EXPECT_NEAR(calibrated_edge_sigma(st, 0.0, 0.0, p), std::sqrt(3.0) * st, 1e-9);
  // The floor keeps alpha = 1 finite and > 0.
  p.absorption_floor = 0.004;
  EXPECT_NEAR(calibrated_edge_sigma(st, 1.0, 0.0, p), st * std::sqrt(3 * 0.004), 1e-9);
  EXPECT_EQ(calibrated_edge_sigma(0.0, 0.5, 0.0, p), 0.0);
}

TEST(Model, FittedEdgeSigmaIsLinearInSigmaAndDecreasingInAlbedo) {
  const CalibratedParams p = fitted_calibrated_params();
  EXPECT_GT(p.scale, 0.0);
  EXPECT_GE(p.absorption_floor, 0.0);
  const double s1 = calibrated_edge_sigma(100.0, 0.95, 0.0, p);
  EXPECT_NEAR(calibrated_edge_sigma(1e6, 0.95, 0.0, p), s1 * 1e4, 1e-6 * s1 * 1e4);
  double prev = calibrated_edge_sigma(100.0, 0.0, 0.0, p);
  for (double al = 0.1; al <= 1.0 + 1e-9; al += 0.1) {
    double s = calibrated_edge_sigma(100.0, al, 0.0, p);
    EXPECT_TRUE(std::isfinite(s));
    EXPECT_LT(s, prev) << "alpha " << al;
    prev = s;
  }
  EXPECT_TRUE(std::isfinite(calibrated_edge_sigma(100.0, 1.0, 0.99, p)));
}

TEST(Model, IssueSlabAttenuationPerRadius) {
  // Issue 4's slab: Radius r and Subsurface Color 0.9 through Cycles 3.4 Random Walk is sigma_t =
  // 36.95/r with alpha = 0.99923 (addon/materials.py). Cycles decays at 4-6/r over 2-16 mm
  // (docs/model.md); sigma_t (36.95/r) and sigma_tr (1.78/r) do not.
  const double r = 0.01, st = 36.95 / r, al = 0.9992274;
  const double s = calibrated_edge_sigma(st, al, 0.0, fitted_calibrated_params()) * r;
  EXPECT_GT(s, 4.0);
  EXPECT_LT(s, 6.5);
}

TEST(Model, EdgeMediaKeepEverythingButSigma) {
  std::vector<Medium> in{grey_medium(200.f, 0.9f, 0.3f)};
  in[0].ior = 1.33f;
  in[0].sigma_t = {100.f, 200.f, 400.f};
  auto out = calibrated_edge_media(in, fitted_calibrated_params());
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].ior, 1.33f);
  EXPECT_EQ(out[0].anisotropy, 0.3f);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(out[0].albedo[c], 0.9f);
    EXPECT_FLOAT_EQ(out[0].sigma_t[c],
                    float(calibrated_edge_sigma(in[0].sigma_t[c], 0.9, 0.3, fitted_calibrated_params())));
  }
}

TEST(Model, NormalizationPositiveAndMonotonic) {
  const CalibratedParams p = fitted_calibrated_params();
  double prev = 1e300;
  for (double al = 0.0; al <= 1.0 + 1e-9; al += 0.05) {
    auto n = calibrated_normalization(grey_medium(100.f, float(al)), p);
    EXPECT_GT(n[0], 0.0);
    EXPECT_TRUE(std::isfinite(n[0]));
    EXPECT_EQ(n[0], n[2]);
    if (p.norm_power > 0) EXPECT_LE(n[0], prev) << "alpha " << al;  // more scattering, more back-reflection
    prev = n[0];
  }
}

TEST(Model, CalibratedSlabMatchesTheFittedContinuumLaw) {
  // The bake of a back-lit slab under model Calibrated follows the law the constants were fitted
  // with (docs/model.md): L(T) = N Ft_d Ft(1) E exp(-sigma_edge T), up to the voxel discretization.
  const double eta = 1.4, E = 10.0;
  const Medium m = [&] {
    Medium x = grey_medium(1847.5f, 0.9992274f);
    x.ior = float(eta);
    return x;
  }();
  const CalibratedParams p = fitted_calibrated_params();
  const double se = calibrated_edge_sigma(m.sigma_t[0], m.albedo[0], 0.0, p);
  const double N = calibrated_normalization(m, p)[0];
  Light sun;
  sun.direction = {0, 0, 1};
  sun.strength = E;
  for (double T : {0.004, 0.008, 0.016}) {
    Slab s(0.04, T);
    BakeParams bp;
    bp.model = Model::Paper;  // the pre-issue-9 defaults this test was written for
    bp.connectivity = 26;
    bp.model = Model::Calibrated;
    bp.voxelize.voxel_size = 0.0005;
    float pt[3] = {0.f, 0.f, float(T)};
    BakeResult r = cpu::bake(s.view(), {sun}, {m}, nullptr, nullptr, pt, 1, bp);
    const double want = N * diffuse_transmittance(eta) * fresnel_transmittance(eta, 1.0) * E * std::exp(-se * T);
    EXPECT_NEAR(r.point_radiance[0] / want, 1.0, 0.15)
        << "T=" << T << " got " << r.point_radiance[0] << " want " << want;
  }
}

TEST(Model, PaperIsUnchangedByTheCalibratedModel) {
  // Model::Paper charges sigma_t: its slab transmission is exp(-sigma_t T) up to the voxel grid.
  Slab s(0.04, 0.01);
  Light sun;
  sun.direction = {0, 0, 1};
  sun.strength = 10.0;
  Medium m = grey_medium(200.f, 0.9f);
  float pt[3] = {0.f, 0.f, 0.01f};
  BakeParams bp;
  bp.model = Model::Paper;  // the pre-issue-9 defaults this test was written for
  bp.connectivity = 26;
  bp.voxelize.voxel_size = 0.0005;
  double paper = cpu::bake(s.view(), {sun}, {m}, nullptr, nullptr, pt, 1, bp).point_radiance[0];
  bp.model = Model::Calibrated;
  double cal = cpu::bake(s.view(), {sun}, {m}, nullptr, nullptr, pt, 1, bp).point_radiance[0];
  const double want = diffuse_transmittance(1.4) * fresnel_transmittance(1.4, 1.0) * 10.0 * std::exp(-200.0 * 0.01);
  EXPECT_NEAR(paper / want, 1.0, 0.15);
  EXPECT_GT(cal, paper);  // sigma_edge < sigma_t for a scattering medium
}

TEST(Model, AutoResolution) {
  std::vector<Medium> media{grey_medium(1847.5f, 0.9992274f)};
  const CalibratedParams p = fitted_calibrated_params();
  const double se = calibrated_edge_sigma(1847.5, 0.9992274, 0.0, p);
  // Scattering length only (no chord).
  EXPECT_EQ(auto_resolution(0.05, media, 0.0, 2.0, 6.0, 16, 256), int(std::ceil(0.05 * 2.0 * se)));
  EXPECT_EQ(auto_resolution(1e-4, media), 16);    // clamped below
  EXPECT_EQ(auto_resolution(100.0, media), 256);  // clamped above
  EXPECT_LE(auto_resolution(0.02, media), auto_resolution(0.04, media));
  // A thin object: the chord term wins (a 2 mm slab, mean chord ~4 mm, 6 voxels per chord).
  EXPECT_EQ(auto_resolution(0.08, media, 0.004, 2.0, 6.0, 16, 1024), int(std::ceil(0.08 * 6.0 / 0.004)));
  media.push_back(grey_medium(50.f, 0.5f));  // the most transmissive medium decides
  EXPECT_EQ(auto_resolution(0.05, media, 0.0, 2.0, 6.0, 4, 256),
            std::max(4, int(std::ceil(0.05 * 2.0 * calibrated_edge_sigma(50.0, 0.5, 0.0, p)))));
  EXPECT_THROW(auto_resolution(0.0, media), InvalidArgument);
  EXPECT_THROW(auto_resolution(1.0, {}), InvalidArgument);
}

TEST(Model, MeanChordLength) {
  // A closed box of w x w x T: 4 V / A = 4 w^2 T / (2 w^2 + 4 w T).
  Slab s(0.08, 0.002);
  const double w = 0.08, T = 0.002;
  EXPECT_NEAR(mean_chord_length(s.view()), 4 * w * w * T / (2 * w * w + 4 * w * T), 1e-9);
  MeshView empty;
  EXPECT_EQ(mean_chord_length(empty), 0.0);
}

TEST(Model, DisplayCutoffIsHalfAStep) {
  const double E = 10.0, eta = 1.4;
  const double n_min = -std::log(fresnel_transmittance(eta, 1.0) * E);
  EXPECT_NEAR(std::exp(-(display_cutoff(E, eta, 8) - n_min)), 0.5 / 255.0, 1e-12);
  EXPECT_NEAR(std::exp(-(display_cutoff(E, eta, 16) - n_min)), 0.5 / 65535.0, 1e-15);
  EXPECT_NEAR(display_cutoff(E, eta, 8, 0.5), display_cutoff(E, eta, 8) + std::log(2.0), 1e-12);
  EXPECT_THROW(display_cutoff(0.0, eta, 8), InvalidArgument);
  EXPECT_THROW(display_cutoff(E, eta, 0), InvalidArgument);
}

}  // namespace lucent
