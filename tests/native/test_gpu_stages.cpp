// Stages 1-3 on the GPU (gpu::voxelize, gpu::inject_seeds) and the all-GPU gpu::bake against the
// CPU core, on analytic cases first and the project's meshes second. Tolerances: docs/gpu.md.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <vector>

#include "gpu_test.h"
#include "lucent/bake.h"
#include "lucent/errors.h"
#include "lucent/gpu.h"
#include "lucent/radiance.h"
#include "lucent/rsm.h"
#include "voxel_test_meshes.h"

namespace lucent {
namespace {

using testing::TestMesh;

TestMesh load(const std::string& name) {
  TestMesh m;
  if (!testing::read_ply(testing::mesh_path(name), m)) ADD_FAILURE() << "cannot read " << name;
  return m;
}

void expect_same_grid(const SolidGrid& g, const SolidGrid& c, const char* what) {
  ASSERT_EQ(g.spec.dims, c.spec.dims) << what;
  ASSERT_EQ(g.solid.size(), c.solid.size()) << what;
  std::size_t solid_diff = 0, surface_diff = 0, solid = 0;
  for (std::size_t v = 0; v < c.solid.size(); ++v) {
    solid_diff += g.solid[v] != c.solid[v];
    surface_diff += g.surface[v] != c.surface[v];
    solid += c.solid[v];
  }
  EXPECT_GT(solid, 0u) << what;
  EXPECT_EQ(solid_diff, 0u) << what << ": solid voxels differ (of " << solid << ")";
  EXPECT_EQ(surface_diff, 0u) << what << ": surface voxels differ";
  EXPECT_EQ(g.used, c.used) << what;
  EXPECT_EQ(g.closed, c.closed) << what;
}

TEST(GpuVoxelize, MatchesCpuVoxelForVoxelOnClosedMeshes) {
  REQUIRE_GPU();
  // The UV sphere's poles sit exactly under column centres at even resolutions: the top-left rule
  // must agree with the CPU's there.
  TestMesh sphere = testing::uv_sphere(0.5, 48, 24);
  TestMesh bunny = load("bunny.ply");
  const float lo[3] = {0.1f, 0.2f, 0.3f}, hi[3] = {0.9f, 0.5f, 0.7f};
  TestMesh box = testing::box_mesh(lo, hi);
  for (int res : {16, 32, 57}) {
    VoxelizeParams p;
    p.resolution = res;
    for (const TestMesh* m : {&sphere, &bunny, &box}) {
      SolidGrid c = voxelize(m->view(), p);
      ASSERT_EQ(c.used, InsideTest::Parity);  // so the GPU path ran, not the CPU fallback
      SolidGrid g = gpu::voxelize(m->view(), p);
      expect_same_grid(g, c, ("res " + std::to_string(res)).c_str());
    }
  }
}

TEST(GpuVoxelize, EvenEdgeDragonUsesParityAndMatches) {
  REQUIRE_GPU();
  TestMesh dragon = load("dragon_5k.ply");
  VoxelizeParams p;
  p.resolution = 48;
  SolidGrid c = voxelize(dragon.view(), p);
  ASSERT_EQ(c.used, InsideTest::Parity);
  expect_same_grid(gpu::voxelize(dragon.view(), p), c, "dragon_5k");
}

TEST(GpuVoxelize, OddEdgeMeshesVoteLikeTheCpu) {
  REQUIRE_GPU();
  // Open meshes: Auto picks the three-axis vote; ties go to the winding number on both sides.
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  TestMesh open_box = testing::box_mesh(lo, hi, /*drop_top=*/true);
  TestMesh holes = testing::uv_sphere(0.5, 40, 20);
  holes.triangles.erase(holes.triangles.begin() + 3 * 300, holes.triangles.begin() + 3 * 330);  // a hole
  holes.triangles.erase(holes.triangles.begin(), holes.triangles.begin() + 3 * 12);             // the pole cap
  TestMesh teapot = load("teapot.ply");
  std::size_t ambiguous = 0;
  for (const TestMesh* m : {&open_box, &holes, &teapot}) {
    for (int res : {12, 37}) {
      VoxelizeParams p;
      p.resolution = res;
      SolidGrid c = voxelize(m->view(), p);
      if (c.used != InsideTest::Vote) continue;  // (the teapot may be closed in this copy)
      SolidGrid g = gpu::voxelize(m->view(), p);
      expect_same_grid(g, c, ("vote res " + std::to_string(res)).c_str());
      EXPECT_EQ(g.ambiguous, c.ambiguous);
      std::size_t solid = 0;
      for (auto f : c.solid) solid += f;
      std::printf("vote res %d: %zu triangles, %zu solid, %zu tied\n", res, m->triangles.size() / 3, solid,
                  c.ambiguous);
      ambiguous += c.ambiguous;
    }
  }
  EXPECT_GT(ambiguous, 0u) << "no tie was exercised";
  // WindingNumber asked for: the CPU voxelizer runs.
  VoxelizeParams p;
  p.resolution = 12;
  p.inside = InsideTest::WindingNumber;
  expect_same_grid(gpu::voxelize(open_box.view(), p), voxelize(open_box.view(), p), "winding");
}

// Seeds of the GPU against render_rsm + collect + reduce + seeds_from_irradiance on one mask.
struct SeedDiff {
  std::size_t lit = 0, only_one = 0;  // voxels lit on the CPU; lit on exactly one side
  std::size_t off = 0;                // both lit, |dn0| > 1e-5 max(1, |n0|)
  double max_rel = 0;                 // worst |dn0| / max(1, |n0|) where both are lit
};
SeedDiff compare_seeds(const TestMesh& m, const std::vector<Light>& lights, const GridSpec& spec,
                       const std::vector<std::uint8_t>& mask, int factor, int channels) {
  std::vector<IrradianceEntry> P;
  for (const Light& l : lights) {
    RsmParams rp;
    rp.factor = factor;
    collect_irradiance(render_rsm(m.view(), l, spec, rp), spec, mask.data(), factor, 1.4, nullptr, 0, channels, P);
  }
  reduce_irradiance(P);
  const std::size_t n = spec.count() * channels;
  std::vector<float> cpu(n), gpu(n);
  seeds_from_irradiance(P, n, cpu.data());
  gpu::inject_seeds(m.view(), lights, spec, mask.data(), factor, 1.4, nullptr, channels, gpu.data());
  SeedDiff d;
  if (std::getenv("LUCENT_TEST_VERBOSE")) {
    for (std::size_t i = 0; i < n; ++i)
      if (std::isfinite(cpu[i]) && std::abs(double(gpu[i]) - cpu[i]) > 1e-4)
        std::fprintf(stderr, "voxel %zu: cpu %.7g gpu %.7g\n", i, cpu[i], gpu[i]);
  }
  for (std::size_t i = 0; i < n; ++i) {
    bool a = std::isfinite(cpu[i]), b = std::isfinite(gpu[i]);
    d.lit += a;
    if (a != b) {
      ++d.only_one;
    } else if (a) {
      double rel = std::abs(double(gpu[i]) - cpu[i]) / std::max(1.0, std::abs(double(cpu[i])));
      d.max_rel = std::max(d.max_rel, rel);
      d.off += rel > 1e-5;
    }
  }
  return d;
}

TEST(GpuInject, SlabLitBySunMatchesCpu) {
  REQUIRE_GPU();
  // Analytic: a slab under a sun straight down; every texel lands on the top face, P = Ft(1) E.
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 0.25f};
  TestMesh slab = testing::box_mesh(lo, hi);
  VoxelizeParams vp;
  vp.resolution = 32;
  SolidGrid g = voxelize(slab.view(), vp);
  Light sun;
  sun.direction = {0.0, 0.0, -1.0};
  sun.strength = 3.0;
  SeedDiff d = compare_seeds(slab, {sun}, g.spec, testing::medium_mask(g), 2, 1);
  EXPECT_GT(d.lit, 32u * 32u / 2);
  EXPECT_EQ(d.only_one, 0u);
  EXPECT_LE(d.max_rel, 1e-6);
  // A tilted sun reaches two faces.
  sun.direction = glm::normalize(glm::dvec3(0.3, -0.2, -1.0));
  d = compare_seeds(slab, {sun}, g.spec, testing::medium_mask(g), 3, 3);
  EXPECT_LE(d.only_one, d.lit / 1000);
  EXPECT_LE(d.max_rel, 1e-6);
}

TEST(GpuInject, EveryLightTypeOnTheBunnyMatchesCpu) {
  REQUIRE_GPU();
  TestMesh bunny = load("bunny.ply");
  VoxelizeParams vp;
  vp.resolution = 40;
  SolidGrid g = voxelize(bunny.view(), vp);
  const glm::dvec3 c = g.spec.origin + 0.5 * glm::dvec3(g.spec.dims) * g.spec.voxel_size;
  const double R = g.spec.voxel_size * g.spec.dims.x;
  Light sun, point, spot, area;
  sun.direction = glm::normalize(glm::dvec3(-0.4, -0.3, -1.0));
  sun.color = {1.0, 0.8, 0.5};
  point.type = LightType::Point;
  point.position = c + glm::dvec3(R, 0.3 * R, 0.8 * R);
  point.strength = 2.0;
  spot.type = LightType::Spot;
  spot.position = c + glm::dvec3(-R, -0.5 * R, 0.5 * R);
  spot.direction = glm::normalize(c - spot.position);
  spot.spot_angle = 0.6;
  spot.spot_blend = 0.3;
  area.type = LightType::Area;
  area.position = c + glm::dvec3(0, 0, 1.2 * R);
  area.direction = {0, 0, -1};
  area.area_u = {0.2 * R, 0, 0};
  area.area_v = {0, 0.2 * R, 0};
  area.area_samples = 2;
  for (const Light& l : {sun, point, spot, area}) {
    SeedDiff d = compare_seeds(bunny, {l}, g.spec, testing::medium_mask(g), 2, 3);
    SCOPED_TRACE("light type " + std::to_string(int(l.type)));
    std::printf("light type %d: lit %zu, lit on one side only %zu, |dn0| > 1e-5: %zu, worst %.3g\n", int(l.type), d.lit,
                d.only_one, d.off, d.max_rel);
    EXPECT_GT(d.lit, 100u);
    // Texel-level ties at silhouettes may differ (docs/gpu.md); bound them.
    EXPECT_LE(double(d.only_one), 0.002 * d.lit) << d.only_one << " of " << d.lit;
    EXPECT_LE(d.max_rel, 1e-4);
  }
  // All four together: the fixed-point sum over lights.
  SeedDiff d = compare_seeds(bunny, {sun, point, spot, area}, g.spec, testing::medium_mask(g), 2, 3);
  EXPECT_LE(double(d.only_one), 0.002 * d.lit);
  EXPECT_LE(d.max_rel, 1e-4);
}

BakeResult bake_with(const TestMesh& m, Backend b, int res, const std::vector<Light>& lights, int channels = 3) {
  BakeParams p;
  p.model = Model::Paper;  // the pre-issue-9 defaults this test was written for
  p.connectivity = 26;
  p.voxelize.resolution = res;
  p.backend = b;
  p.channels = channels;
  p.return_volume = true;
  Medium med;
  med.sigma_t = {60.f, 90.f, 140.f};
  std::vector<float> pts(m.vertices.begin(), m.vertices.begin() + std::min<std::size_t>(m.vertices.size(), 3 * 3000));
  return b == Backend::Gpu ? gpu::bake(m.view(), lights, {med}, nullptr, nullptr, pts.data(), pts.size() / 3, p)
                           : cpu::bake(m.view(), lights, {med}, nullptr, nullptr, pts.data(), pts.size() / 3, p);
}

// Sampled radiance: the fraction of points off by more than rel 1e-3 (floor 1e-6 of the max).
double off_fraction(const BakeResult& g, const BakeResult& c, double& worst_rel) {
  double mx = 0;
  for (float v : c.point_radiance) mx = std::max(mx, double(v));
  std::size_t off = 0;
  worst_rel = 0;
  for (std::size_t i = 0; i < c.point_radiance.size(); ++i) {
    double a = g.point_radiance[i], b = c.point_radiance[i];
    double rel = std::abs(a - b) / std::max(std::abs(b), 1e-6 * mx);
    worst_rel = std::max(worst_rel, rel);
    off += rel > 1e-3;
  }
  return double(off) / std::max<std::size_t>(1, c.point_radiance.size());
}

TEST(GpuBake, AllGpuStagesMatchTheCpuBake) {
  REQUIRE_GPU();
  Light sun;
  sun.direction = glm::normalize(glm::dvec3(-0.4, -0.3, -1.0));
  sun.strength = 2.0;
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 0.25f};
  struct Case {
    TestMesh mesh;
    int res;
    const char* name;
  };
  std::vector<Case> cases = {{testing::box_mesh(lo, hi), 32, "slab"},
                             {load("bunny.ply"), 40, "bunny"},
                             {load("dragon_5k.ply"), 40, "dragon_5k"}};
  for (const Case& k : cases) {
    SCOPED_TRACE(k.name);
    BakeResult c = bake_with(k.mesh, Backend::Cpu, k.res, {sun});
    BakeResult g = bake_with(k.mesh, Backend::Gpu, k.res, {sun});
    expect_same_grid(g.grid, c.grid, k.name);
    double worst = 0;
    double frac = off_fraction(g, c, worst);
    // Texel ties at silhouettes may move a texel's light to another voxel (docs/gpu.md): allow a
    // few sampled values off; none are on llvmpipe.
    EXPECT_LE(frac, 0.002) << "worst rel " << worst;
    // Path values where both are finite.
    double max_rel = 0;
    std::size_t reach_diff = 0, reach = 0;
    for (std::size_t i = 0; i < c.paths.size(); ++i) {
      bool a = std::isfinite(c.paths[i]), b = std::isfinite(g.paths[i]);
      reach += a;
      if (a != b)
        ++reach_diff;
      else if (a)
        max_rel =
            std::max(max_rel, std::abs(double(g.paths[i]) - c.paths[i]) / std::max(1.0, std::abs(double(c.paths[i]))));
    }
    std::printf("%s: sampled off %.4f (worst rel %.2g), reachable %zu, on one side only %zu, path max rel %.2g\n",
                k.name, frac, worst, reach, reach_diff, max_rel);
    EXPECT_EQ(reach_diff, 0u);
    EXPECT_GT(reach, 0u);
    EXPECT_LE(max_rel, 1e-5) << "path values, relative to max(1, |n|)";
  }
}

TEST(GpuBake, AllGpuBakeIsBitwiseDeterministic) {
  REQUIRE_GPU();
  TestMesh bunny = load("bunny.ply");
  Light sun, point;
  sun.direction = glm::normalize(glm::dvec3(-0.4, -0.3, -1.0));
  point.type = LightType::Point;
  point.position = {0.3, 0.3, 0.4};
  point.color = {1.0, 0.5, 0.25};
  BakeResult a = bake_with(bunny, Backend::Gpu, 36, {sun, point});
  BakeResult b = bake_with(bunny, Backend::Gpu, 36, {sun, point});
  EXPECT_EQ(a.grid.solid, b.grid.solid);
  EXPECT_EQ(a.paths, b.paths);
  EXPECT_EQ(a.volume, b.volume);
  EXPECT_EQ(a.point_radiance, b.point_radiance);
}

}  // namespace
}  // namespace lucent
