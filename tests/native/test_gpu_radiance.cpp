// gpu::emit_radiance and gpu::sample_points against the CPU functions of radiance.h.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "lucent/errors.h"
#include "lucent/gpu.h"
#include "lucent/radiance.h"

#include "gpu_test.h"

namespace lucent {
namespace {

TEST(GpuRadiance, EmitMatchesCpuIncludingTheGuards) {
  REQUIRE_GPU();
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<float> n = {0.f,   1e-6f, 0.5f, 3.f,   20.f,  60.f,  86.f,  87.f,  87.5f,  90.f,   104.f,        200.f,
                          800.f, inf,   -1.f, -50.f, -79.f, -81.f, -88.f, -89.f, -500.f, -1e30f, std::nanf("")};
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(-5.f, 95.f);
  for (int i = 0; i < 1000; ++i) n.push_back(u(rng));
  for (double ft : {0.0, 0.25, 0.6, 1.0}) {
    std::vector<float> g(n.size()), c(n.size());
    gpu::emit_radiance(n.data(), n.size(), ft, g.data());
    emit_radiance(n.data(), n.size(), ft, c.data());
    for (std::size_t i = 0; i < n.size(); ++i) {
      ASSERT_TRUE(std::isfinite(g[i])) << "n " << n[i];
      ASSERT_TRUE(g[i] == 0.f || std::isnormal(g[i])) << "denormal for n " << n[i];
      // GLSL exp is not correctly rounded (docs/gpu.md): relative 1e-5 while both are normal; near
      // the flush threshold one side may be 0 and the other just above FLT_MIN.
      if (c[i] == 0.f || g[i] == 0.f) {
        ASSERT_LE(std::max(g[i], c[i]), 1.2e-38f * 1.001f) << "n " << n[i] << " ft " << ft;
      } else {
        ASSERT_LE(std::abs(double(g[i]) - c[i]) / c[i], 1e-5)
            << "n " << n[i] << " ft " << ft << ": " << g[i] << " vs " << c[i];
      }
    }
  }
  std::vector<float> out(1);
  EXPECT_THROW(gpu::emit_radiance(n.data(), 1, -1.0, out.data()), InvalidArgument);
}

TEST(GpuRadiance, SampleMatchesCpu) {
  REQUIRE_GPU();
  GridSpec spec;
  spec.origin = {-0.3, 0.1, 0.25};
  spec.voxel_size = 0.05;
  spec.dims = {13, 9, 11};
  const int C = 3;
  std::mt19937 rng(12);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::vector<float> field(spec.count() * C);
  for (auto& f : field) f = u(rng) * 2.f;
  std::vector<std::uint8_t> valid(spec.count());
  for (auto& v : valid) v = u(rng) < 0.35f;  // sparse, so renormalization and the fallback both run
  std::vector<float> pts;
  for (int i = 0; i < 3000; ++i)
    for (int a = 0; a < 3; ++a)
      pts.push_back(float(spec.origin[a] + (u(rng) * 1.4 - 0.2) * spec.dims[a] * spec.voxel_size));
  pts.insert(pts.end(), {100.f, 100.f, 100.f});  // far outside: 0
  const std::size_t np = pts.size() / 3;
  std::vector<float> g(np * C), c(np * C);
  gpu::sample_points(spec, C, field.data(), valid.data(), pts.data(), np, g.data());
  sample_points(spec, C, field.data(), valid.data(), pts.data(), np, c.data());
  std::size_t nonzero = 0, differ = 0;
  for (std::size_t i = 0; i < np * C; ++i) {
    nonzero += c[i] != 0.f;
    // Double weights and sums on both sides: only the final float rounding differs (field scale
    // 2). A point exactly on the two-voxel fallback radius or between two equidistant fallback
    // voxels could still pick the other one; allow a handful of those.
    if (std::abs(g[i] - c[i]) > 1e-6f) ++differ;
  }
  EXPECT_GT(nonzero, np * C / 2);
  EXPECT_LE(differ, 3u * C) << "of " << np << " points";
  double worst = 0;
  for (std::size_t i = 0; i < np * C; ++i) worst = std::max(worst, double(std::abs(g[i] - c[i])));
  RecordProperty("max_abs_diff", std::to_string(worst));
  EXPECT_EQ(g[(np - 1) * C], 0.f);
}

}  // namespace
}  // namespace lucent
