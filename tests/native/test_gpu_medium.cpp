// The medium's edge costs on the GPU (gpu::build_sigma, shaders/medium.comp) against the CPU's
// build_sigma, and what gpu::bake reads back (gpu::readback_counts): no voxel flags for a per-point
// bake of one medium that asks for none, the flags once where the CPU medium stages need them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "gpu_test.h"
#include "lucent/bake.h"
#include "lucent/errors.h"
#include "lucent/gpu.h"
#include "lucent/medium.h"
#include "voxel_test_meshes.h"

namespace lucent {
namespace {

using testing::TestMesh;

// The GPU's point values against the CPU's: the largest error relative to each value, floored at
// 1e-6 of the peak (docs/gpu.md's bar for sampled values in bakes), and that peak.
struct PointError {
  double worst = 0, peak = 0;
};
PointError point_error(const std::vector<float>& gpu, const std::vector<float>& cpu) {
  PointError e;
  for (float v : cpu) e.peak = std::max(e.peak, double(v));
  for (std::size_t i = 0; i < cpu.size(); ++i)
    e.worst = std::max(e.worst, std::abs(double(gpu[i]) - cpu[i]) / std::max(std::abs(double(cpu[i])), 1e-6 * e.peak));
  return e;
}

// Number of values whose bits differ (the first one reported).
std::size_t bit_diffs(const std::vector<float>& g, const std::vector<float>& c, const char* what) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < c.size(); ++i)
    if (std::memcmp(&g[i], &c[i], 4) != 0 && n++ == 0)
      ADD_FAILURE() << what << ": first difference at " << i << ": gpu " << g[i] << " cpu " << c[i];
  return n;
}

TEST(GpuMedium, BuildSigmaIsTheCpusBitForBit) {
  REQUIRE_GPU();
  std::mt19937 rng(16);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  GridSpec spec;
  spec.dims = {13, 9, 37};  // nz over 32: two words per column
  spec.voxel_size = 0.01;
  const std::size_t count = spec.count();
  // Media: RGB, grey (equal channels: the luminance branch is skipped), zero, and extinctions near
  // FLT_MAX that a density above 1 pushes past it (clamped on both sides).
  std::vector<Medium> media(5);
  media[0].sigma_t = {40.f, 61.5f, 93.25f};
  media[1].sigma_t = {70.f, 70.f, 70.f};
  media[2].sigma_t = {0.f, 0.f, 0.f};
  media[3].sigma_t = {3e38f, 1e38f, 5.f};
  media[4].sigma_t = {0.1f, 1234.5f, 7.7f};
  std::vector<std::uint8_t> mask(count);
  std::vector<std::int32_t> ids(count);
  std::vector<float> d1(count), d3(count * 3);
  for (std::size_t v = 0; v < count; ++v) {
    mask[v] = u(rng) < 0.8f ? (u(rng) < 0.5f ? 1 : 3) : 0;                    // any nonzero byte is in the mask
    ids[v] = mask[v] ? int(u(rng) * 4.999f) - (u(rng) < 0.05f ? 6 : 0) : -1;  // some -1 inside: medium 0
    if (ids[v] < -1) ids[v] = -1;
    d1[v] = u(rng) < 0.1f ? 0.f : 4.f * u(rng);
    for (int c = 0; c < 3; ++c) d3[v * 3 + c] = u(rng) < 0.1f ? 1.f : 3.f * u(rng);
  }
  const DensityField f1{spec, 1, d1.data()}, f3{spec, 3, d3.data()};
  int cases = 0;
  for (int channels : {1, 3})
    for (const std::int32_t* vm :
         {static_cast<const std::int32_t*>(nullptr), static_cast<const std::int32_t*>(ids.data())})
      for (int d = 0; d < 4; ++d) {
        // 3: the RGB density again, as three planes (what a grid too large for one interleaved
        // block takes).
        const DensityField* dens = d == 0 ? nullptr : d == 1 ? &f1 : &f3;
        const bool planes = d == 3;
        SCOPED_TRACE("channels " + std::to_string(channels) + (vm ? ", several media" : ", one medium") +
                     ", density channels " + std::to_string(dens ? dens->channels : 0) + (planes ? " as planes" : ""));
        std::vector<float> c(count * channels), g(count * channels, -7.f);
        build_sigma(media, vm, dens, spec, mask.data(), channels, c.data());
        if (planes) setenv("LUCENT_GPU_DENSITY_PLANES", "1", 1);
        gpu::build_sigma(media, vm, dens, spec, mask.data(), channels, g.data());
        unsetenv("LUCENT_GPU_DENSITY_PLANES");
        EXPECT_EQ(bit_diffs(g, c, "sigma"), 0u);
        ++cases;
      }
  EXPECT_EQ(cases, 16);
  // The clamp is exercised: some voxel of medium 3 with density above 1 is at FLT_MAX.
  std::vector<float> c(count * 3);
  build_sigma(media, ids.data(), &f3, spec, mask.data(), 3, c.data());
  std::size_t at_max = 0;
  for (float x : c) at_max += x == FLT_MAX;
  EXPECT_GT(at_max, 0u);
}

TEST(GpuMedium, BuildSigmaChecksLikeTheCpu) {
  REQUIRE_GPU();
  GridSpec spec;
  spec.dims = {2, 2, 2};
  std::vector<std::uint8_t> mask(8, 1);
  std::vector<float> out(8 * 2);
  EXPECT_THROW(gpu::build_sigma({}, nullptr, nullptr, spec, mask.data(), 1, out.data()), InvalidArgument);
  EXPECT_THROW(gpu::build_sigma({Medium()}, nullptr, nullptr, spec, mask.data(), 2, out.data()), InvalidArgument);
}

TestMesh load(const std::string& name) {
  TestMesh m;
  if (!testing::read_ply(testing::mesh_path(name), m)) ADD_FAILURE() << "cannot read " << name;
  return m;
}

struct Scene {
  TestMesh mesh = load("bunny.ply");
  std::vector<Light> lights;
  std::vector<float> points;
  Scene() {
    Light sun;
    sun.direction = glm::normalize(glm::dvec3(-0.4, -0.3, -1.0));
    sun.strength = 2.0;
    lights = {sun};
    points.assign(mesh.vertices.begin(), mesh.vertices.begin() + std::min<std::size_t>(mesh.vertices.size(), 3 * 2000));
  }
  BakeResult bake(Backend b, const std::vector<Medium>& media, const std::int32_t* tri_media, const MediumSource* src,
                  bool volume, gpu::GpuBakeOptions opt = {}, int channels = 3,
                  InsideTest inside = InsideTest::Auto) const {
    BakeParams p;
    p.voxelize.inside = inside;
    p.model = Model::Calibrated;  // the per-medium normalization N goes through media_table.comp
    p.voxelize.resolution = 28;
    p.backend = b;
    p.channels = channels;
    p.return_volume = volume;
    const std::size_t n = points.size() / 3;
    return b == Backend::Gpu ? gpu::bake(mesh.view(), lights, media, tri_media, src, points.data(), n, p, nullptr, opt)
                             : cpu::bake(mesh.view(), lights, media, tri_media, src, points.data(), n, p);
  }
};

gpu::ReadbackCounts since(const gpu::ReadbackCounts& a) {
  gpu::ReadbackCounts b = gpu::readback_counts();
  b.downloads -= a.downloads;
  b.flag_downloads -= a.flag_downloads;
  b.counter_downloads -= a.counter_downloads;
  return b;
}

TEST(GpuBake, PerPointUniformBakeReadsNoVoxelFlags) {
  REQUIRE_GPU();
  Scene s;
  Medium med;
  med.sigma_t = {60.f, 90.f, 140.f};
  gpu::GpuBakeOptions no_flags;
  no_flags.grid_flags = false;
  auto t0 = gpu::readback_counts();
  BakeResult a = s.bake(Backend::Gpu, {med}, nullptr, nullptr, false, no_flags);
  const gpu::ReadbackCounts ra = since(t0);
  t0 = gpu::readback_counts();
  BakeResult b = s.bake(Backend::Gpu, {med}, nullptr, nullptr, false);
  const gpu::ReadbackCounts rb = since(t0);
  std::printf(
      "per-point uniform bake: %llu read-backs (%llu counter checks, %llu flag read-backs); with the grid's "
      "flags %llu (%llu, %llu)\n",
      (unsigned long long)ra.downloads, (unsigned long long)ra.counter_downloads, (unsigned long long)ra.flag_downloads,
      (unsigned long long)rb.downloads, (unsigned long long)rb.counter_downloads,
      (unsigned long long)rb.flag_downloads);
  EXPECT_EQ(ra.flag_downloads, 0u);
  EXPECT_GT(ra.counter_downloads, 0u);
  // The point values and the relaxation's counter checks, nothing else.
  EXPECT_EQ(ra.downloads, ra.counter_downloads + 1);
  EXPECT_TRUE(a.grid.solid.empty() && a.grid.surface.empty());
  EXPECT_EQ(a.grid.spec.dims, b.grid.spec.dims);
  EXPECT_EQ(a.grid.used, b.grid.used);
  // The default still fills the grid (the Python result exposes it): one flag read-back, at the end.
  EXPECT_EQ(rb.flag_downloads, 1u);
  EXPECT_EQ(b.grid.solid.size(), b.grid.spec.count());
  // Sampling from the GPU's bits gives the values sampling from the host's mask gave.
  ASSERT_EQ(a.point_radiance.size(), b.point_radiance.size());
  EXPECT_EQ(bit_diffs(a.point_radiance, b.point_radiance, "points"), 0u);
  BakeResult c = s.bake(Backend::Cpu, {med}, nullptr, nullptr, false);
  EXPECT_EQ(c.grid.solid, b.grid.solid);
  const PointError e = point_error(a.point_radiance, c.point_radiance);
  EXPECT_GT(e.peak, 0);
  EXPECT_LE(e.worst, 5e-5);
}

TEST(GpuBake, CpuVoxelizedBakeSamplesTheUploadedMask) {
  REQUIRE_GPU();
  // WindingNumber asked for: the CPU voxelizer's grid is on the host already (no flag read-back),
  // and its mask goes up as the bits the injection and the sampler read.
  Scene s;
  Medium med;
  med.sigma_t = {60.f, 90.f, 140.f};
  gpu::GpuBakeOptions no_flags;
  no_flags.grid_flags = false;
  const auto t0 = gpu::readback_counts();
  const BakeResult g = s.bake(Backend::Gpu, {med}, nullptr, nullptr, false, no_flags, 3, InsideTest::WindingNumber);
  EXPECT_EQ(since(t0).flag_downloads, 0u);
  const BakeResult c = s.bake(Backend::Cpu, {med}, nullptr, nullptr, false, {}, 3, InsideTest::WindingNumber);
  EXPECT_EQ(g.grid.used, InsideTest::WindingNumber);
  EXPECT_EQ(g.grid.solid, c.grid.solid);
  EXPECT_EQ(g.grid.surface, c.grid.surface);
  const PointError e = point_error(g.point_radiance, c.point_radiance);
  EXPECT_GT(e.peak, 0);
  EXPECT_LE(e.worst, 5e-5);
}

TEST(GpuBake, SeveralMediaAndDensityMatchTheCpuBake) {
  REQUIRE_GPU();
  Scene s;
  std::vector<Medium> media(2);
  media[0].sigma_t = {60.f, 90.f, 140.f};
  media[0].ior = 1.3f;
  media[1].sigma_t = {200.f, 50.f, 20.f};
  media[1].ior = 1.5f;
  std::vector<std::int32_t> tri(s.mesh.triangles.size() / 3);
  for (std::size_t f = 0; f < tri.size(); ++f) tri[f] = f % 5 == 0 ? 1 : 0;
  // A per-vertex density carried inward (MediumSourceKind::VertexField), RGB.
  std::vector<float> dv(s.mesh.vertices.size());
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.5f, 2.f);
  for (float& x : dv) x = u(rng);
  MediumSource src;
  src.kind = MediumSourceKind::VertexField;
  src.vertex_values = dv.data();
  src.vertex_channels = 3;
  for (int channels : {1, 3}) {
    SCOPED_TRACE("channels " + std::to_string(channels));
    const BakeResult c = s.bake(Backend::Cpu, media, tri.data(), &src, true, {}, channels);
    auto t0 = gpu::readback_counts();
    gpu::GpuBakeOptions no_flags;
    no_flags.grid_flags = false;
    const BakeResult g = s.bake(Backend::Gpu, media, tri.data(), &src, true, no_flags, channels);
    // assign_media and evaluate_density are CPU code: the mask comes back once, and with it r.grid.
    EXPECT_EQ(since(t0).flag_downloads, 1u);
    EXPECT_EQ(g.grid.solid, c.grid.solid);
    EXPECT_EQ(g.density, c.density);
    ASSERT_EQ(g.paths.size(), c.paths.size());
    double max_rel = 0;
    std::size_t reach_diff = 0, reach = 0;
    for (std::size_t i = 0; i < c.paths.size(); ++i) {
      const bool a = std::isfinite(c.paths[i]), b = std::isfinite(g.paths[i]);
      reach += a;
      if (a != b)
        ++reach_diff;
      else if (a)
        max_rel =
            std::max(max_rel, std::abs(double(g.paths[i]) - c.paths[i]) / std::max(1.0, std::abs(double(c.paths[i]))));
    }
    EXPECT_GT(reach, 0u);
    EXPECT_EQ(reach_diff, 0u);
    EXPECT_LE(max_rel, 1e-5) << "path values, relative to max(1, |n|) (docs/gpu.md)";
    const PointError e = point_error(g.point_radiance, c.point_radiance);
    EXPECT_GT(e.peak, 0);
    EXPECT_LE(e.worst, 5e-5);
    // Deterministic to the bit, and the same without the volume.
    const BakeResult g2 = s.bake(Backend::Gpu, media, tri.data(), &src, false, {}, channels);
    EXPECT_EQ(bit_diffs(g2.point_radiance, g.point_radiance, "points"), 0u);
  }
}

}  // namespace
}  // namespace lucent
