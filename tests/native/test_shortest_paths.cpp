#include "lucent/shortest_paths.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <queue>
#include <random>
#include <vector>

#include "lucent/errors.h"

namespace lucent {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

struct Problem {
  glm::ivec3 dims;
  int channels = 1;
  std::vector<float> sigma, seeds;
  std::vector<std::uint8_t> mask;
  std::size_t count() const { return std::size_t(dims.x) * dims.y * dims.z; }
  std::size_t at(int i, int j, int k) const { return (std::size_t(i) * dims.y + j) * dims.z + k; }
  Problem(glm::ivec3 d, float s, int c = 1) : dims(d), channels(c) {
    sigma.assign(count() * c, s);
    seeds.assign(count() * c, kInf);
    mask.assign(count(), 1);
  }
  std::vector<float> solve(double h, PathParams p = {}) const {
    std::vector<float> out(count() * channels);
    shortest_paths(dims, channels, sigma.data(), seeds.data(), mask.data(), h, p, out.data());
    return out;
  }
};

// Textbook Dijkstra on the explicit graph (binary heap, double), the reference for any field.
std::vector<double> reference(const Problem& q, double h, int connectivity) {
  std::vector<double> d(q.count(), std::numeric_limits<double>::infinity());
  using E = std::pair<double, std::size_t>;
  std::priority_queue<E, std::vector<E>, std::greater<E>> heap;
  for (std::size_t v = 0; v < q.count(); ++v)
    if (q.mask[v] && std::isfinite(q.seeds[v])) {
      d[v] = q.seeds[v];
      heap.push({d[v], v});
    }
  while (!heap.empty()) {
    auto [du, u] = heap.top();
    heap.pop();
    if (du > d[u]) continue;
    int i = int(u / (std::size_t(q.dims.y) * q.dims.z)), j = int(u / q.dims.z % q.dims.y), k = int(u % q.dims.z);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          int order = std::abs(dx) + std::abs(dy) + std::abs(dz);
          if (!order || (connectivity == 6 && order > 1) || (connectivity == 18 && order > 2)) continue;
          int a = i + dx, b = j + dy, c = k + dz;
          if (a < 0 || b < 0 || c < 0 || a >= q.dims.x || b >= q.dims.y || c >= q.dims.z) continue;
          std::size_t v = q.at(a, b, c);
          if (!q.mask[v]) continue;
          double w = std::sqrt(double(order)) * h * 0.5 * (double(q.sigma[u]) + double(q.sigma[v]));
          if (du + w < d[v]) {
            d[v] = du + w;
            heap.push({d[v], v});
          }
        }
  }
  return d;
}

void expect_matches_reference(const Problem& q, double h, int connectivity) {
  PathParams p;
  p.connectivity = connectivity;
  auto got = q.solve(h, p);
  auto ref = reference(q, h, connectivity);
  for (std::size_t v = 0; v < q.count(); ++v) {
    if (!std::isfinite(ref[v])) {
      ASSERT_TRUE(std::isinf(got[v])) << "voxel " << v << " should be unreachable";
      continue;
    }
    ASSERT_NEAR(got[v], ref[v], 1e-5 * std::max(1.0, std::abs(ref[v]))) << "voxel " << v << " conn " << connectivity;
  }
}

TEST(ShortestPaths, SlabTransmissionIsExpOfSigmaTimesThickness) {
  // Seeds on the x = 0 face: the optical depth at depth t is sigma * t, so exp(-n) = exp(-sigma t).
  const double h = 0.002, sigma = 150.0;
  Problem q({40, 6, 5}, float(sigma));
  for (int j = 0; j < 6; ++j)
    for (int k = 0; k < 5; ++k) q.seeds[q.at(0, j, k)] = 0.f;
  for (int conn : {6, 18, 26}) {
    PathParams p;
    p.connectivity = conn;
    auto n = q.solve(h, p);
    for (int i = 0; i < 40; ++i) {
      double t = i * h;
      EXPECT_NEAR(n[q.at(i, 3, 2)], sigma * t, 1e-5 * std::max(1.0, sigma * t)) << "conn " << conn;
      EXPECT_NEAR(std::exp(-n[q.at(i, 3, 2)]), std::exp(-sigma * t), 1e-5);
    }
  }
}

TEST(ShortestPaths, LayeredSlabIntegratesSigmaByTheTrapezoidRule) {
  const double h = 0.01;
  Problem q({12, 1, 1}, 1.f);
  for (int i = 0; i < 12; ++i) q.sigma[q.at(i, 0, 0)] = float(1 + i * i);
  q.seeds[q.at(0, 0, 0)] = 0.f;
  auto n = q.solve(h);
  double expect = 0;
  for (int i = 1; i < 12; ++i) {
    expect += h * 0.5 * (q.sigma[q.at(i - 1, 0, 0)] + q.sigma[q.at(i, 0, 0)]);
    EXPECT_NEAR(n[q.at(i, 0, 0)], expect, 1e-6 * expect);
  }
}

TEST(ShortestPaths, LShapedObstacleIsWalkedAround) {
  // A wall at x = 5 for y in [0, 8) in a 10 x 10 x 1 plane: from (0,0) to (9,0) a 6-connected
  // path must climb to y = 8, cross and come back: 8 + 9 + 8 = 25 steps.
  const double h = 1.0;
  Problem q({10, 10, 1}, 1.f);
  for (int j = 0; j < 8; ++j) q.mask[q.at(5, j, 0)] = 0;
  for (int i = 5; i < 8; ++i) q.mask[q.at(i, 7, 0)] = 0;  // the L's foot
  q.seeds[q.at(0, 0, 0)] = 0.f;
  PathParams p;
  p.connectivity = 6;
  auto n = q.solve(h, p);
  EXPECT_FLOAT_EQ(n[q.at(9, 0, 0)], 25.f);
  EXPECT_TRUE(std::isinf(n[q.at(5, 3, 0)]));  // inside the wall
  for (int conn : {6, 18, 26}) expect_matches_reference(q, h, conn);
}

TEST(ShortestPaths, HollowSphereIsCrossedThroughTheShellNotTheCavity) {
  // A shell between radii 9 and 13 voxels; a source at one pole. The far pole is reached around the
  // shell (about pi * r_mid), never straight through the empty cavity (2 * r).
  const int n = 31;
  const double h = 1.0, c = 15.0, r0 = 9.0, r1 = 13.0;
  Problem q({n, n, n}, 1.f);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        double r = std::sqrt((i - c) * (i - c) + (j - c) * (j - c) + (k - c) * (k - c));
        q.mask[q.at(i, j, k)] = r >= r0 && r <= r1;
      }
  q.seeds[q.at(15, 15, 4)] = 0.f;  // r = 11 below the centre
  auto d = q.solve(h);
  double far = d[q.at(15, 15, 26)];
  double around = M_PI * 11.0;
  EXPECT_GT(far, 22.0 * 1.2);                    // much longer than the straight line (22)
  EXPECT_NEAR(far, around, 0.13 * around);       // the geodesic, within the 26-metric's bias
  EXPECT_TRUE(std::isinf(d[q.at(15, 15, 15)]));  // the cavity is not part of the medium
  expect_matches_reference(q, h, 26);
}

TEST(ShortestPaths, EachConnectivityHasItsMetric) {
  // One source in a homogeneous cube (sigma = 1, h = 1): the distance to offset (a,b,c), sorted
  // a >= b >= c >= 0, is the cheapest chain of unit, sqrt2 and sqrt3 steps.
  const int n = 13, o = 6;
  Problem q({n, n, n}, 1.f);
  q.seeds[q.at(o, o, o)] = 0.f;
  std::vector<float> d6, d18, d26;
  for (int conn : {6, 18, 26}) {
    PathParams p;
    p.connectivity = conn;
    (conn == 6 ? d6 : conn == 18 ? d18 : d26) = q.solve(1.0, p);
  }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        int v[3] = {std::abs(i - o), std::abs(j - o), std::abs(k - o)};
        std::sort(v, v + 3, std::greater<int>());
        double a = v[0], b = v[1], c = v[2];
        double l1 = a + b + c;
        double m26 = std::sqrt(3.0) * c + std::sqrt(2.0) * (b - c) + (a - b);
        // 18: sqrt2 steps change two coordinates; when a >= b + c they pair a with b and c, else
        // they pair the coordinates among themselves, with one unit step if the sum is odd.
        double m18 = a >= b + c ? std::sqrt(2.0) * (b + c) + (a - b - c)
                                : std::sqrt(2.0) * std::floor(l1 / 2) + std::fmod(l1, 2.0);
        std::size_t at = q.at(i, j, k);
        EXPECT_NEAR(d6[at], l1, 1e-5 * std::max(1.0, l1));
        EXPECT_NEAR(d18[at], m18, 1e-5 * std::max(1.0, m18)) << a << " " << b << " " << c;
        EXPECT_NEAR(d26[at], m26, 1e-5 * std::max(1.0, m26));
        EXPECT_LE(d26[at], d18[at] + 1e-5);
        EXPECT_LE(d18[at], d6[at] + 1e-5);
      }
}

TEST(ShortestPaths, RandomFieldsMatchTextbookDijkstra) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> s(0.05f, 5.f), u(0.f, 1.f), seed(-3.f, 3.f);
  for (int trial = 0; trial < 4; ++trial) {
    Problem q({9 + trial, 11, 7 + 2 * trial}, 1.f);
    for (auto& x : q.sigma) x = s(rng);
    for (auto& m : q.mask) m = u(rng) < 0.85f;
    for (auto& x : q.seeds)
      if (u(rng) < 0.03f) x = seed(rng);  // negative seeds too
    if (trial == 3)
      for (std::size_t v = 0; v < q.count(); v += 7) q.sigma[v] = 0.f;  // zero extinction: heap path
    for (int conn : {6, 18, 26}) expect_matches_reference(q, 0.01 + 0.02 * trial, conn);
  }
}

TEST(ShortestPaths, CutoffStopsPropagationAndChannelsAreIndependent) {
  Problem q({30, 1, 1}, 1.f, 2);
  for (int i = 0; i < 30; ++i) q.sigma[2 * q.at(i, 0, 0) + 1] = 3.f;  // channel 1 three times denser
  q.seeds[0] = q.seeds[1] = 0.f;
  PathParams p;
  p.cutoff = 10.f;
  auto n = q.solve(1.0, p);
  for (int i = 0; i < 30; ++i) {
    float c0 = n[2 * q.at(i, 0, 0)], c1 = n[2 * q.at(i, 0, 0) + 1];
    if (i <= 10)
      EXPECT_FLOAT_EQ(c0, float(i));
    else
      EXPECT_TRUE(std::isinf(c0)) << i;
    if (3 * i <= 10)
      EXPECT_FLOAT_EQ(c1, float(3 * i));
    else
      EXPECT_TRUE(std::isinf(c1)) << i;
  }
}

TEST(ShortestPaths, SameResultForAnyThreadCount) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> s(0.3f, 3.f), u(0.f, 1.f);
  // A 100 x 100 face of sources makes wavefronts of over 8192 voxels: those buckets are relaxed in
  // parallel, the rest serially, and both must give the same bits.
  Problem q({24, 100, 100}, 1.f);
  for (auto& x : q.sigma) x = s(rng);
  for (std::size_t v = 0; v < q.count(); ++v)
    if (u(rng) < 0.001f) q.seeds[v] = u(rng);
  for (int j = 0; j < 100; ++j)
    for (int k = 0; k < 100; ++k) q.seeds[q.at(0, j, k)] = 0.1f * u(rng);
  PathParams p;
  p.threads = 1;
  auto one = q.solve(0.01, p);
  for (int t : {2, 3, 8}) {
    p.threads = t;
    auto many = q.solve(0.01, p);
    ASSERT_EQ(0, std::memcmp(one.data(), many.data(), one.size() * sizeof(float))) << t << " threads";
  }
}

TEST(ShortestPaths, BadInputThrowsAndCancelStops) {
  Problem q({4, 4, 4}, 1.f);
  q.seeds[0] = 0.f;
  PathParams p;
  p.connectivity = 7;
  EXPECT_THROW(q.solve(1.0, p), InvalidArgument);
  EXPECT_THROW(q.solve(0.0), InvalidArgument);
  EXPECT_THROW(q.solve(std::numeric_limits<double>::infinity()), InvalidArgument);
  Problem bad = q;
  bad.sigma[5] = -1.f;
  EXPECT_THROW(bad.solve(1.0), InvalidArgument);
  bad = q;
  bad.sigma[5] = std::nanf("");
  EXPECT_THROW(bad.solve(1.0), InvalidArgument);
  bad = q;
  bad.seeds[3] = std::nanf("");
  EXPECT_THROW(bad.solve(1.0), InvalidArgument);

  struct Stop : Interrupter {
    int polls = 0;
    bool poll(double) override { return ++polls >= 1; }
  } stop;
  Problem big({96, 96, 96}, 1.f);
  for (int j = 0; j < 96; ++j)
    for (int k = 0; k < 96; ++k) big.seeds[big.at(0, j, k)] = 0.f;
  std::vector<float> out(big.count());
  EXPECT_THROW(
      shortest_paths(big.dims, 1, big.sigma.data(), big.seeds.data(), nullptr, 1.0, PathParams{}, out.data(), &stop),
      Cancelled);
  EXPECT_GE(stop.polls, 1);
}

}  // namespace
}  // namespace lucent
