// gpu::shortest_paths against analytic answers, a small Dijkstra written here, and the CPU solver.
// Runs on llvmpipe in CI; where no GL 4.3 context exists at all (LUCENT_GPU=off) the tests skip,
// anything else that stops the backend is a failure.
#include "lucent/gpu.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <queue>
#include <random>
#include <string>
#include <vector>

#include "lucent/errors.h"
#include "lucent/shortest_paths.h"

#include "gpu_test.h"

namespace lucent {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// Textbook Dijkstra in double on the graph of shortest_paths.h, one channel: the oracle that does
// not depend on the engine's CPU solver.
std::vector<float> dijkstra(const glm::ivec3& n, const std::vector<float>& sigma, const std::vector<float>& seeds,
                            const std::vector<std::uint8_t>& mask, double h, int conn, float cutoff) {
  const std::size_t count = std::size_t(n.x) * n.y * n.z;
  std::vector<double> d(count, INFINITY);
  using E = std::pair<double, std::size_t>;
  std::priority_queue<E, std::vector<E>, std::greater<E>> q;
  for (std::size_t v = 0; v < count; ++v)
    if ((mask.empty() || mask[v]) && seeds[v] <= cutoff) {
      d[v] = seeds[v];
      q.push({d[v], v});
    }
  while (!q.empty()) {
    auto [du, u] = q.top();
    q.pop();
    if (du > d[u]) continue;
    int i = int(u / (std::size_t(n.y) * n.z)), j = int(u / n.z % n.y), k = int(u % n.z);
    for (int a = -1; a <= 1; ++a)
      for (int b = -1; b <= 1; ++b)
        for (int c = -1; c <= 1; ++c) {
          int order = std::abs(a) + std::abs(b) + std::abs(c);
          if (order == 0 || (conn == 6 && order > 1) || (conn == 18 && order > 2)) continue;
          int x = i + a, y = j + b, z = k + c;
          if (x < 0 || y < 0 || z < 0 || x >= n.x || y >= n.y || z >= n.z) continue;
          std::size_t v = (std::size_t(x) * n.y + y) * n.z + z;
          if (!mask.empty() && !mask[v]) continue;
          double dv = du + std::sqrt(double(order)) * h * (double(sigma[u]) + sigma[v]) / 2;
          if (dv < d[v] && dv <= cutoff) {
            d[v] = dv;
            q.push({dv, v});
          }
        }
  }
  std::vector<float> out(count);
  for (std::size_t v = 0; v < count; ++v) out[v] = static_cast<float>(d[v]);
  return out;
}

// Relative difference with a floor under small values: 1e-3 is the bar of checks/glsl-parity. With
// negative seeds a path value near 0 is a difference of O(1) terms, so its float error is relative
// to the seeds' magnitude (floor 1): cancellation, not a solver error.
double rel(float a, float b, double floor = 1e-3) {
  return std::abs(double(a) - b) / std::max(std::abs(double(b)), floor);
}

struct Case {
  glm::ivec3 dims;
  int channels;
  std::vector<float> sigma, seeds;
  std::vector<std::uint8_t> mask;
};

Case random_case(glm::ivec3 dims, int channels, unsigned seed, bool negative_seeds) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  Case c{dims, channels, {}, {}, {}};
  std::size_t count = std::size_t(dims.x) * dims.y * dims.z;
  c.sigma.resize(count * channels);
  c.seeds.assign(count * channels, kInf);
  c.mask.resize(count);
  for (auto& s : c.sigma) s = 0.1f + 3.9f * u(rng);
  for (auto& m : c.mask) m = u(rng) < 0.9f;
  for (auto& q : c.seeds)
    if (u(rng) < 0.01f) q = negative_seeds ? -1.f + 3.f * u(rng) : 2.f * u(rng);
  return c;
}

TEST(GpuPaths, DeviceInfoNamesTheContext) {
  REQUIRE_GPU();
  std::string info = gpu::device_info();
  EXPECT_NE(info.find("4."), std::string::npos) << info;
}

// A straight line through a homogeneous slab: with 6-connectivity n(i) = n0 + i * h * sigma exactly.
TEST(GpuPaths, SlabIsLinearInDepth) {
  REQUIRE_GPU();
  glm::ivec3 n{37, 5, 6};  // not a multiple of the tile size on any axis
  std::size_t count = std::size_t(n.x) * n.y * n.z;
  std::vector<float> sigma(count, 2.5f), seeds(count, kInf), out(count);
  for (int j = 0; j < n.y; ++j)
    for (int k = 0; k < n.z; ++k) seeds[(std::size_t(0) * n.y + j) * n.z + k] = 0.25f;
  PathParams p;
  p.connectivity = 6;
  const double h = 0.01;
  gpu::shortest_paths(n, 1, sigma.data(), seeds.data(), nullptr, h, p, out.data());
  for (int i = 0; i < n.x; ++i)
    for (int j = 0; j < n.y; ++j)
      for (int k = 0; k < n.z; ++k)
        ASSERT_NEAR(out[(std::size_t(i) * n.y + j) * n.z + k], 0.25 + i * h * 2.5, 1e-5) << i << "," << j << "," << k;
}

// An L-shaped obstacle (masked out) forces the path around its corner.
TEST(GpuPaths, PathBendsAroundMaskedObstacle) {
  REQUIRE_GPU();
  glm::ivec3 n{20, 20, 3};
  std::size_t count = std::size_t(n.x) * n.y * n.z;
  std::vector<float> sigma(count, 1.f), seeds(count, kInf), out(count);
  std::vector<std::uint8_t> mask(count, 1);
  for (int i = 0; i < 15; ++i)
    for (int k = 0; k < n.z; ++k) mask[(std::size_t(i) * n.y + 10) * n.z + k] = 0;  // wall y=10, x<15
  seeds[(std::size_t(2) * n.y + 2) * n.z + 1] = 0.f;
  for (int conn : {6, 18, 26}) {
    PathParams p;
    p.connectivity = conn;
    gpu::shortest_paths(n, 1, sigma.data(), seeds.data(), mask.data(), 1.0, p, out.data());
    auto ref = dijkstra(n, sigma, seeds, mask, 1.0, conn, kInf);
    for (std::size_t v = 0; v < count; ++v) {
      if (!mask[v]) {
        ASSERT_EQ(out[v], kInf) << "masked voxel " << v << " was entered";
        continue;
      }
      ASSERT_LE(rel(out[v], ref[v]), 1e-5) << "conn " << conn << " voxel " << v << ": " << out[v] << " vs " << ref[v];
    }
    // Just past the wall the path must go around x = 15: longer than the straight line.
    float behind = out[(std::size_t(2) * n.y + 12) * n.z + 1];
    EXPECT_GT(behind, 10.f) << "conn " << conn;
  }
}

TEST(GpuPaths, MatchesDijkstraAllConnectivitiesCutoffNegativeSeeds) {
  REQUIRE_GPU();
  for (int conn : {6, 18, 26})
    for (float cutoff : {kInf, 0.9f}) {
      Case c = random_case({19, 23, 17}, 1, 100 + conn, /*negative_seeds=*/true);
      PathParams p;
      p.connectivity = conn;
      p.cutoff = cutoff;
      std::vector<float> out(c.seeds.size());
      gpu::shortest_paths(c.dims, 1, c.sigma.data(), c.seeds.data(), c.mask.data(), 0.05, p, out.data());
      auto ref = dijkstra(c.dims, c.sigma, c.seeds, c.mask, 0.05, conn, cutoff);
      std::size_t finite = 0, boundary = 0;
      double worst = 0;
      for (std::size_t v = 0; v < out.size(); ++v) {
        if (std::isfinite(ref[v]) != std::isfinite(out[v])) {
          // Only a value within float rounding of the cutoff may land on the other side of it.
          float value = std::isfinite(ref[v]) ? ref[v] : out[v];
          ASSERT_LE(std::abs(value - cutoff), 1e-5f * std::max(1.f, std::abs(cutoff)))
              << "reachability differs at " << v << " conn " << conn << ": " << out[v] << " vs " << ref[v];
          ++boundary;
          continue;
        }
        if (!std::isfinite(ref[v])) continue;
        ++finite;
        worst = std::max(worst, rel(out[v], ref[v], 1.0));
      }
      EXPECT_LE(worst, 1e-5) << "conn " << conn << " cutoff " << cutoff;
      EXPECT_GT(finite, out.size() / 20) << "the case reaches too little to test anything";
      EXPECT_LE(boundary, 2u);
      if (std::isfinite(cutoff))
        for (float x : out) ASSERT_TRUE(!std::isfinite(x) || x <= cutoff);
    }
}

TEST(GpuPaths, MatchesCpuSolverMultiChannel) {
  REQUIRE_GPU();
  Case c = random_case({25, 18, 21}, 3, 7, false);
  PathParams p;
  std::vector<float> g(c.seeds.size()), cpu(c.seeds.size());
  gpu::shortest_paths(c.dims, 3, c.sigma.data(), c.seeds.data(), c.mask.data(), 0.02, p, g.data());
  try {
    lucent::shortest_paths(c.dims, 3, c.sigma.data(), c.seeds.data(), c.mask.data(), 0.02, p, cpu.data());
  } catch (const Error& e) {
    GTEST_SKIP() << "CPU solver not available yet: " << e.what();
  }
  double worst = 0;
  for (std::size_t v = 0; v < g.size(); ++v) {
    ASSERT_EQ(std::isfinite(g[v]), std::isfinite(cpu[v])) << "reachability differs at " << v;
    if (std::isfinite(cpu[v])) worst = std::max(worst, rel(g[v], cpu[v]));
  }
  EXPECT_LE(worst, 1e-5);
}

// The fixed point is unique whatever the order of updates (paths_relax.comp), so runs are bitwise equal.
TEST(GpuPaths, BitwiseDeterministic) {
  REQUIRE_GPU();
  Case c = random_case({28, 30, 27}, 1, 3, false);
  PathParams p;
  std::vector<float> a(c.seeds.size()), b(c.seeds.size());
  gpu::shortest_paths(c.dims, 1, c.sigma.data(), c.seeds.data(), c.mask.data(), 0.02, p, a.data());
  gpu::shortest_paths(c.dims, 1, c.sigma.data(), c.seeds.data(), c.mask.data(), 0.02, p, b.data());
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size() * sizeof(float)));
}

TEST(GpuPaths, NoSeedsGivesInfinity) {
  REQUIRE_GPU();
  glm::ivec3 n{9, 9, 9};
  std::vector<float> sigma(729, 1.f), seeds(729, kInf), out(729, 0.f);
  gpu::shortest_paths(n, 1, sigma.data(), seeds.data(), nullptr, 1.0, PathParams{}, out.data());
  for (float x : out) ASSERT_EQ(x, kInf);
}

TEST(GpuPaths, RejectsBadInput) {
  glm::ivec3 n{4, 4, 4};
  std::vector<float> sigma(64, 1.f), seeds(64, 0.f), out(64);
  PathParams p;
  p.connectivity = 8;
  EXPECT_THROW(gpu::shortest_paths(n, 1, sigma.data(), seeds.data(), nullptr, 1.0, p, out.data()), InvalidArgument);
  p.connectivity = 26;
  EXPECT_THROW(gpu::shortest_paths(n, 1, sigma.data(), seeds.data(), nullptr, 0.0, p, out.data()), InvalidArgument);
  sigma[5] = -1.f;
  EXPECT_THROW(gpu::shortest_paths(n, 1, sigma.data(), seeds.data(), nullptr, 1.0, p, out.data()), InvalidArgument);
  sigma[5] = 1.f;
  seeds[3] = std::nanf("");
  EXPECT_THROW(gpu::shortest_paths(n, 1, sigma.data(), seeds.data(), nullptr, 1.0, p, out.data()), InvalidArgument);
}

// Cancels at its n-th poll (1-based).
struct CancelAt : Interrupter {
  explicit CancelAt(int n) : at(n) {}
  int at, calls = 0;
  bool poll(double) override { return ++calls >= at; }
};

TEST(GpuPaths, CancelStopsAndThrows) {
  REQUIRE_GPU();
  Case c = random_case({48, 48, 48}, 3, 5, false);
  std::vector<float> out(c.seeds.size());
  CancelAt before(1);
  EXPECT_THROW(gpu::shortest_paths(c.dims, 3, c.sigma.data(), c.seeds.data(), c.mask.data(), 0.02, PathParams{},
                                   out.data(), &before),
               Cancelled);
  // Mid-job: the job stops at its next pass boundary. A device fast enough to finish a 48^3
  // three-channel solve before the first 20 ms poll returns a result instead, which is also correct.
  CancelAt during(2);
  try {
    gpu::shortest_paths(c.dims, 3, c.sigma.data(), c.seeds.data(), c.mask.data(), 0.02, PathParams{}, out.data(),
                        &during);
    EXPECT_LT(during.calls, 2) << "polled twice yet not cancelled";
  } catch (const Cancelled&) {
    EXPECT_GE(during.calls, 2);
  }
  // The worker is still usable afterwards.
  Case s = random_case({10, 10, 10}, 1, 9, false);
  std::vector<float> o(s.seeds.size());
  EXPECT_NO_THROW(
      gpu::shortest_paths(s.dims, 1, s.sigma.data(), s.seeds.data(), s.mask.data(), 0.1, PathParams{}, o.data()));
}

}  // namespace
}  // namespace lucent
