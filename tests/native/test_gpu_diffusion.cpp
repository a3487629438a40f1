// gpu::solve_diffusion against the CPU solver on llvmpipe: a small heterogeneous sphere, three
// channels, sources from texels, both solved to a tight tolerance (the discrete system is the
// same, so the answers agree to the float precision of the GPU's iteration).
#include "lucent/gpu_diffusion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "gpu_test.h"
#include "lucent/diffusion_stage.h"
#include "lucent/errors.h"
#include "lucent/gpu.h"
#include "lucent/rsm.h"
#include "lucent/voxelize.h"
#include "voxel_test_meshes.h"

namespace lucent {
namespace {

TEST(GpuDiffusion, MatchesCpuOnAHeterogeneousSphere) {
  REQUIRE_GPU();
  const int n = 20, C = 3;
  GridSpec spec;
  spec.dims = {n, n + 3, n - 2};  // not a power of two, not a cube: odd coarse levels
  spec.voxel_size = 1e-3;
  const std::size_t count = spec.count();
  std::vector<std::uint8_t> mask(count, 0);
  std::vector<float> sa(count * C, 0.f), ss(count * C, 0.f), eta(count, 1.f);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> ua(2, 80), us(300, 3000), ue(1.0f, 1.5f);
  const glm::dvec3 centre = spec.centre(n / 2, (n + 3) / 2, (n - 2) / 2);
  const double R = 8.3e-3;
  for (int i = 0; i < spec.dims.x; ++i)
    for (int j = 0; j < spec.dims.y; ++j)
      for (int k = 0; k < spec.dims.z; ++k) {
        if (glm::length(spec.centre(i, j, k) - centre) > R) continue;
        const std::size_t v = spec.index(i, j, k);
        mask[v] = 1;
        eta[v] = ue(rng);
        for (int c = 0; c < C; ++c) sa[v * C + c] = ua(rng), ss[v * C + c] = us(rng);
      }
  DiffusionMedium m;
  m.spec = spec;
  m.channels = C;
  m.mask = mask.data();
  m.sigma_a = sa.data();
  m.sigma_s = ss.data();
  m.eta = eta.data();
  std::vector<RsmTexel> texels;
  for (int a = 0; a < 60; ++a) {
    const double th = 1.4 * (a % 10) / 10.0, ph = 6.283 * (a / 10) / 6.0;
    const glm::dvec3 nrm(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
    RsmTexel t;
    t.position = glm::vec3(centre + nrm * R);
    t.normal = glm::vec3(nrm);
    t.cos_theta = float(nrm.z);
    t.flux = glm::vec3(1e-3f, 0.5e-3f, 0.2e-3f);
    t.triangle = -1;
    texels.push_back(t);
  }
  std::vector<float> q(count * C, 0.f), cpu(count * C, 0.f), gpu(count * C, 0.f);
  diffusion_sources(texels, m, nullptr, 0, q.data());
  DiffusionParams p;
  p.tolerance = 1e-6;
  p.max_iterations = 100;
  p.threads = 1;
  const DiffusionStats sc = solve_diffusion(m, q.data(), cpu.data(), false, p);
  ASSERT_TRUE(sc.converged);
  p.tolerance = 1e-5;
  const DiffusionStats sg = gpu::solve_diffusion(m, q.data(), gpu.data(), false, p);
  std::printf("gpu: %d v-cycles, residual %.1e\n", sg.iterations, sg.residual);
  ASSERT_TRUE(sg.converged) << sg.residual;
  float peak = 0.f;
  for (float x : cpu) peak = std::max(peak, x);
  double worst = 0;
  for (std::size_t i = 0; i < cpu.size(); ++i) {
    if (!mask[i / C]) {
      ASSERT_EQ(gpu[i], 0.f);
      continue;
    }
    worst = std::max(worst, std::abs(double(gpu[i]) - cpu[i]) / (cpu[i] + 1e-3 * peak));
  }
  std::printf("gpu vs cpu: worst |dphi| / (phi + 1e-3 max phi) = %.2e\n", worst);
  EXPECT_LT(worst, 1e-3);
  // A warm start from the converged answer needs no cycle.
  const DiffusionStats sw = gpu::solve_diffusion(m, q.data(), gpu.data(), true, p);
  EXPECT_EQ(sw.iterations, 0);
}

TEST(GpuDiffusion, SourcesMatchCpu) {
  REQUIRE_GPU();
  // A box lit by a slanted sun and a point light, voxelized at 24 voxels on its longest axis; a
  // medium with a per-voxel reduced mean free path from 0.2 to 3 voxels (so the depths, halvings
  // and trilinear weights all vary) and per-voxel IORs.
  const testing::TestMesh box = testing::box_mesh(glm::dvec3(0.0, 0.0, 0.0), glm::dvec3(0.024, 0.018, 0.01));
  VoxelizeParams vp;
  vp.resolution = 24;
  const SolidGrid grid = voxelize(box.view(), vp);
  const GridSpec& spec = grid.spec;
  const int C = 3;
  const std::vector<std::uint8_t> mask = testing::medium_mask(grid);
  std::vector<float> sa(spec.count() * C), ss(spec.count() * C), eta(spec.count());
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> umfp(0.2f, 3.f), ue(1.f, 1.6f);
  for (std::size_t v = 0; v < spec.count(); ++v) {
    eta[v] = ue(rng);
    for (int c = 0; c < C; ++c) {
      const float st = float(1.0 / (umfp(rng) * spec.voxel_size));
      sa[v * C + c] = 0.02f * st;
      ss[v * C + c] = 0.98f * st;
    }
  }
  DiffusionMedium m;
  m.spec = spec;
  m.channels = C;
  m.mask = mask.data();
  m.sigma_a = sa.data();
  m.sigma_s = ss.data();
  m.eta = eta.data();
  Light sun;
  sun.direction = glm::normalize(glm::dvec3(0.3, -0.4, -0.85));
  sun.strength = 3.0;
  sun.color = {1.0, 0.5, 0.25};
  Light point;
  point.type = LightType::Point;
  point.position = {0.05, 0.03, 0.04};
  point.strength = 0.2;
  const std::vector<Light> lights = {sun, point};
  RsmParams rp;
  rp.factor = 2;
  std::vector<float> deep;                 // the CPU's sources at 1 / sigma_t'
  std::vector<float> depth(spec.count());  // per voxel: Cycles' cosine entry or a volume's 1
  for (std::size_t v = 0; v < spec.count(); ++v) depth[v] = v % 3 ? float(kCosineEntryDepth) : 1.f;
  for (bool cosine : {false, true}) {
    m.entry_depth = cosine ? depth.data() : nullptr;  // the bake's depths (diffusion.h)
    std::vector<float> cpu(spec.count() * C, 0.f), gpu_q(spec.count() * C, 0.f);
    for (const Light& l : lights) diffusion_sources(render_rsm(box.view(), l, spec, rp), m, nullptr, 0, cpu.data());
    gpu::diffusion_sources(box.view(), lights, m, 2, nullptr, gpu_q.data());
    double peak = 0, total_c = 0, total_g = 0, worst = 0;
    for (float x : cpu) peak = std::max(peak, double(x));
    ASSERT_GT(peak, 0);
    for (std::size_t i = 0; i < cpu.size(); ++i) {
      total_c += cpu[i];
      total_g += gpu_q[i];
      worst = std::max(worst, std::abs(double(gpu_q[i]) - cpu[i]) / peak);
    }
    std::printf("gpu sources (entry depths %d): worst |dq| / max q = %.2e, totals %.8e vs %.8e\n", int(cosine), worst,
                total_g, total_c);
    EXPECT_LT(worst, 1e-5);
    EXPECT_NEAR(total_g, total_c, 1e-6 * total_c);
    if (!cosine)
      deep = cpu;
    else
      EXPECT_NE(cpu, deep);  // the depth reached the deposits: the comparison covers both
  }
}

TEST(GpuDiffusion, StageMatchesCpu) {
  REQUIRE_GPU();
  // Two media on a box (one per half of its triangles, carried inward as the bake does), a
  // slanted sun, 3 channels, 20 voxels: the whole stage on both backends.
  const testing::TestMesh box = testing::box_mesh(glm::dvec3(0.0), glm::dvec3(0.02, 0.016, 0.008));
  VoxelizeParams vp;
  vp.resolution = 20;
  const SolidGrid grid = voxelize(box.view(), vp);
  const GridSpec& spec = grid.spec;
  const std::vector<std::uint8_t> mask = testing::medium_mask(grid);
  Medium a, b;
  a.sigma_t = {900.f, 1500.f, 2500.f};
  a.albedo = {0.99f, 0.97f, 0.9f};
  a.ior = 1.4f;
  b.sigma_t = {300.f, 300.f, 300.f};
  b.albedo = {0.95f, 0.95f, 0.95f};
  b.anisotropy = 0.3f;
  b.ior = 1.3f;
  const std::vector<Medium> media = {a, b};
  std::vector<std::int32_t> ids(spec.count(), 0);
  for (int i = spec.dims.x / 2; i < spec.dims.x; ++i)
    for (int j = 0; j < spec.dims.y; ++j)
      for (int k = 0; k < spec.dims.z; ++k) ids[spec.index(i, j, k)] = 1;
  Light sun;
  sun.direction = glm::normalize(glm::dvec3(-0.2, 0.1, -1.0));
  sun.strength = 4.0;
  const std::vector<Light> lights = {sun};
  const MeshView mv = box.view();
  DiffusionStageInput in;
  in.mesh = &mv;
  in.lights = &lights;
  in.media = &media;
  in.voxel_media = ids.data();
  in.spec = spec;
  in.mask = mask.data();
  in.channels = 3;
  DiffusionParams p;
  p.tolerance = 1e-5;
  p.threads = 1;
  p.max_iterations = 100;
  const std::size_t n = spec.count() * 3;
  std::vector<float> phi_c(n, 0.f), phi_g(n, 0.f), L_c(n), L_g(n);
  ASSERT_TRUE(diffusion_stage(in, p, nullptr, phi_c.data(), false, L_c.data()).converged);
  ASSERT_TRUE(gpu::diffusion_stage(in, p, phi_g.data(), false, L_g.data()).converged);
  float peak = 0.f;
  for (float x : L_c) peak = std::max(peak, x);
  ASSERT_GT(peak, 0.f);
  double worst = 0;
  for (std::size_t i = 0; i < n; ++i) worst = std::max(worst, std::abs(double(L_g[i]) - L_c[i]) / peak);
  std::printf("gpu stage: worst |dL| / max L = %.2e\n", worst);
  EXPECT_LT(worst, 1e-3);
}

}  // namespace
}  // namespace lucent
