// Limits as errors (issue 17): the memory budget, the thread clamp, grid placement checks, an
// interrupter that throws, and the regressions the fuzz campaign found in the core.
#include "lucent/resources.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>
#include <vector>

#include "lucent/errors.h"
#include "lucent/interrupt.h"
#include "lucent/material_coords.h"
#include "lucent/model.h"
#include "lucent/radiance.h"
#include "lucent/rsm.h"
#include "lucent/shortest_paths.h"
#include "lucent/surface_field.h"
#include "lucent/voxelize.h"
#include "voxel_test_meshes.h"

namespace lucent {
namespace {

using testing::box_mesh;
using testing::TestMesh;

TEST(Resources, ThreadsAreClampedToTheHardware) {
  EXPECT_EQ(clamp_threads(0), 0);
  EXPECT_EQ(clamp_threads(1), 1);
  EXPECT_EQ(clamp_threads(100000), hardware_threads());  // 40,000 made libgomp exit the process
  EXPECT_THROW(clamp_threads(-1), InvalidArgument);
}

TEST(Resources, ByteCountsSaturateInsteadOfWrapping) {
  EXPECT_EQ(bytes_from_double(1e30, "memory_budget"), std::numeric_limits<std::size_t>::max());  // was 0
  EXPECT_EQ(bytes_from_double(4096.0, "memory_budget"), 4096u);
  EXPECT_THROW(bytes_from_double(std::nan(""), "memory_budget"), InvalidArgument);
  EXPECT_THROW(bytes_from_double(-1.0, "memory_budget"), InvalidArgument);
  EXPECT_THROW(bytes_from_double(INFINITY, "memory_budget"), InvalidArgument);
}

TEST(Resources, TheBudgetNeverExceedsTheMachine) {
  const std::size_t avail = available_memory();
  EXPECT_GT(avail, 0u);
  EXPECT_LE(effective_budget(std::numeric_limits<std::size_t>::max()), avail);
  EXPECT_EQ(effective_budget(1024), std::min<std::size_t>(1024, avail));
  EXPECT_NO_THROW(check_budget(1024.0, 0, "a test"));
  EXPECT_THROW(check_budget(1e30, 0, "a test"), BudgetExceeded);
  EXPECT_THROW(check_budget(2048.0, 1024, "a test"), BudgetExceeded);
  EXPECT_THROW(check_budget(std::nan(""), 0, "a test"), BudgetExceeded);
  try {
    check_budget(1e30, 0, "shortest_paths");
  } catch (const BudgetExceeded& e) {
    EXPECT_NE(std::string(e.what()).find("shortest_paths"), std::string::npos) << e.what();
  }
}

TEST(Resources, GridPlacementMustBeFinite) {
  GridSpec g;
  g.dims = {4, 4, 4};
  g.voxel_size = 0.1;
  EXPECT_NO_THROW(validate_grid_spec(g, "t"));
  g.origin.y = std::nan("");
  EXPECT_THROW(validate_grid_spec(g, "t"), InvalidArgument);
  g.origin.y = INFINITY;
  EXPECT_THROW(validate_grid_spec(g, "t"), InvalidArgument);
  g.origin.y = 1e308;
  g.voxel_size = 1e307;
  EXPECT_THROW(validate_grid_spec(g, "t"), InvalidArgument);
}

// A progress callback that throws (a Python callback that raised, or returned a non-bool) while
// guard.poll() runs OUTSIDE guard.run(), as the winding-number and vote stages call it: the exception
// used to leave the OpenMP region, and std::terminate ended the process (SIGABRT).
struct Throws : Interrupter {
  bool poll(double) override { throw std::runtime_error("callback raised"); }
};
TEST(Resources, AnInterrupterThatThrowsIsRethrownAfterTheRegion) {
  Throws bad;
  {
    RegionGuard guard(&bad);
    // Each iteration takes a while, so the calling thread (0) gets some of them: with trivial ones
    // on a busy machine another thread can take all 64 before thread 0 starts.
#pragma omp parallel for schedule(static, 1)
    for (int i = 0; i < 64; ++i) {
      if (omp_get_thread_num() == 0) guard.poll(double(i) / 64);
      guard.run([&] { std::this_thread::sleep_for(std::chrono::microseconds(200)); });
    }
    EXPECT_THROW(guard.rethrow(), std::runtime_error);
  }
  RegionGuard serial(&bad);
  serial.poll(0.5);  // outside any region and any run(): kept, not thrown
  EXPECT_TRUE(serial.stopped());
  EXPECT_THROW(serial.rethrow(), std::runtime_error);
}

// The winding-number stage polls inside its parallel region at fractions in (0.4, 1): a callback
// that throws there (and only there, past the serial checks) must come back as its exception.
struct ThrowsInRegion : Interrupter {
  bool poll(double f) override {
    if (f > 0.4 && f < 1.0) throw std::runtime_error("callback raised");
    return false;
  }
};
TEST(Resources, VoxelizeWithAThrowingCallbackRaisesInsteadOfAborting) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  TestMesh open = box_mesh(lo, hi, true);
  VoxelizeParams p;
  p.resolution = 24;
  p.inside = InsideTest::WindingNumber;
  ThrowsInRegion bad;
  EXPECT_THROW(voxelize(open.view(), p, &bad), std::runtime_error);
}

// shortest_paths called again from its own progress callback, on the same thread: the inner call
// took the thread's kept workspace and resized it under the outer one (SIGSEGV at 200^3; at 20^3
// 14,240 wrong +inf voxels). Now the inner call gets a workspace of its own.
struct Nested : Interrupter {
  glm::ivec3 dims{20};
  std::vector<float> sigma, seeds, out;
  int calls = 0;
  bool poll(double) override {
    if (calls++ > 3) return false;
    PathParams p;
    shortest_paths(dims, 1, sigma.data(), seeds.data(), nullptr, 0.05, p, out.data(), nullptr);
    return false;
  }
};
TEST(Resources, ShortestPathsIsReentrantFromItsCallback) {
  const glm::ivec3 dims(96);
  const std::size_t n = std::size_t(dims.x) * dims.y * dims.z;
  std::vector<float> sigma(n, 2.f), seeds(n, INFINITY), ref(n), got(n);
  seeds[0] = 0.f;
  PathParams p;
  p.connectivity = 6;
  shortest_paths(dims, 1, sigma.data(), seeds.data(), nullptr, 0.01, p, ref.data());
  Nested nested;
  const std::size_t m = 20 * 20 * 20;
  nested.sigma.assign(m, 1.f);
  nested.seeds.assign(m, INFINITY);
  nested.seeds[m / 2] = 0.f;
  nested.out.assign(m, 0.f);
  shortest_paths(dims, 1, sigma.data(), seeds.data(), nullptr, 0.01, p, got.data(), &nested);
  EXPECT_GT(nested.calls, 0);
  std::size_t wrong = 0;
  for (std::size_t v = 0; v < n; ++v) wrong += got[v] != ref[v];
  EXPECT_EQ(wrong, 0u);
}

TEST(Resources, ShortestPathsTakesAnyThreadCountAndABudget) {
  const glm::ivec3 dims(8);
  std::vector<float> sigma(512, 1.f), seeds(512, INFINITY), out(512);
  seeds[0] = 0;
  PathParams p;
  p.threads = 100000;  // clamped, not 100,000 OpenMP threads
  EXPECT_NO_THROW(shortest_paths(dims, 1, sigma.data(), seeds.data(), nullptr, 0.1, p, out.data()));
  p.threads = 0;
  p.memory_budget = 1000;  // 10^3 padded voxels * 28 bytes do not fit
  EXPECT_THROW(shortest_paths(dims, 1, sigma.data(), seeds.data(), nullptr, 0.1, p, out.data()), BudgetExceeded);
}

TEST(Resources, MeanChordLengthValidatesItsMesh) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  TestMesh m = box_mesh(lo, hi);
  m.triangles[5] = 1000;  // outside the 8 vertices: was read past the array
  EXPECT_THROW(mean_chord_length(m.view()), InvalidArgument);
  m = box_mesh(lo, hi);
  m.vertices[4] = std::nanf("");
  EXPECT_THROW(mean_chord_length(m.view()), InvalidArgument);
}

// Big triangles over a tiny grid: each was sampled at half a voxel (up to 4096^2/2 points) though
// almost every sample missed the grid; 1,000 of them took 3.5 minutes with no way to stop.
struct StopNow : Interrupter {
  bool poll(double) override { return true; }
};
TEST(Resources, SurfaceMapWorkIsBoundedByTheGrid) {
  TestMesh m;
  for (int t = 0; t < 1000; ++t) {
    float z = 0.0005f + 1e-7f * float(t);
    float tri[9] = {-1, -1, z, 1, -1, z, 0, 1, z};
    for (float x : tri) m.vertices.push_back(x);
    for (int c = 0; c < 3; ++c) m.triangles.push_back(3 * t + c);
  }
  GridSpec g;
  g.dims = {4, 4, 4};
  g.voxel_size = 0.00025;
  g.origin = {0, 0, 0};
  std::vector<std::uint8_t> mask(g.count(), 1);
  SurfaceMap map = map_to_surface(m.view(), g, mask.data());
  // Unclipped, each triangle took (s + 1)(s + 2) / 2 samples with s = 4096 (edge / half a voxel,
  // capped): 8.4e9 in all. Clipped to the grid's box grown by a voxel (6 voxels, 12 half-voxel
  // steps a side), a row keeps at most about 14 samples and only rows crossing the box remain.
  EXPECT_GT(map.samples, 0u);
  EXPECT_LT(map.samples, std::uint64_t(1000) * 16 * 4097);
  std::size_t hit = 0;
  for (auto f : map.triangle) hit += f >= 0;
  EXPECT_EQ(hit, g.count());  // every voxel still finds its triangle
  StopNow stop;
  EXPECT_THROW(map_to_surface(m.view(), g, mask.data(), &stop), Cancelled);
  std::vector<float> rest(m.vertices);
  EXPECT_THROW(material_coords(m.view(), rest.data(), map, g, &stop), Cancelled);
  std::vector<float> vals(m.vertices.size() / 3, 1.f);
  EXPECT_THROW(carry_vertex_field(m.view(), map, g, vals.data(), 1, 0.f, &stop), Cancelled);
}

TEST(Resources, NonFiniteGridOriginsAreErrors) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  TestMesh m = box_mesh(lo, hi);
  GridSpec g;
  g.dims = {4, 4, 4};
  g.voxel_size = 0.3;
  std::vector<std::uint8_t> mask(g.count(), 1);
  std::vector<float> field(g.count(), 1.f), pts = {0.5f, 0.5f, 0.5f}, out(1);
  for (double bad : {double(NAN), double(INFINITY)}) {
    g.origin = {0, bad, 0};
    EXPECT_THROW(map_to_surface(m.view(), g, mask.data()), InvalidArgument);
    EXPECT_THROW(sample_points(g, 1, field.data(), mask.data(), pts.data(), 1, out.data()), InvalidArgument);
    SurfaceMap map;
    map.triangle.assign(g.count(), 0);
    map.source.assign(g.count(), 0);
    std::vector<float> vals(8, 1.f);
    EXPECT_THROW(carry_vertex_field(m.view(), map, g, vals.data(), 1), InvalidArgument);
    EXPECT_THROW(material_coords(m.view(), m.vertices.data(), map, g), InvalidArgument);
    EXPECT_THROW(voxelize_on(m.view(), g, InsideTest::Parity), InvalidArgument);
  }
}

// The functions the issue found without a budget (shortest_paths has its own test above): each
// refuses a grid over memory_budget before it allocates, with the machine's memory as the default.
TEST(Resources, SurfaceAndVoxelFunctionsCheckTheBudget) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  TestMesh m = box_mesh(lo, hi);
  GridSpec g;
  g.dims = {8, 8, 8};
  g.voxel_size = 0.15;
  g.origin = {-0.1, -0.1, -0.1};
  std::vector<std::uint8_t> mask(g.count(), 1);
  const std::size_t tiny = 64;  // bytes: under any of their estimates for 512 voxels
  EXPECT_THROW(voxelize_on(m.view(), g, InsideTest::Parity, nullptr, tiny), BudgetExceeded);
  EXPECT_THROW(map_to_surface(m.view(), g, mask.data(), nullptr, tiny), BudgetExceeded);
  SurfaceMap map = map_to_surface(m.view(), g, mask.data());
  EXPECT_THROW(material_coords(m.view(), m.vertices.data(), map, g, nullptr, tiny), BudgetExceeded);
  std::vector<float> vals(m.vertices.size() / 3, 1.f);
  EXPECT_THROW(carry_vertex_field(m.view(), map, g, vals.data(), 1, 0.f, nullptr, tiny), BudgetExceeded);
  // The default (0) is the machine's available memory: 4096^3 voxels of voxelize_on are past it.
  GridSpec huge = g;
  huge.dims = {4096, 4096, 4096};
  huge.voxel_size = 1e-3;
  EXPECT_THROW(voxelize_on(m.view(), huge, InsideTest::Parity), BudgetExceeded);
}

// Extreme voxel sizes and coordinates: texel bounds and face widths were converted to int unchecked
// (UBSan float-cast-overflow; faces silently dropped in release). Now a typed error or a result.
TEST(Resources, RsmAtExtremeScalesIsAnErrorOrAResult) {
  for (float scale : {1e-30f, 1e-20f, 1e20f, 1e30f}) {
    const float lo[3] = {0, 0, 0}, hi[3] = {scale, scale, scale};
    TestMesh m = box_mesh(lo, hi);
    for (LightType type : {LightType::Sun, LightType::Point, LightType::Spot}) {
      Light l;
      l.type = type;
      l.position = glm::dvec3(2.0 * scale, 0.5 * scale, 3.0 * scale);
      l.direction = glm::dvec3(0, 0, -1);
      GridSpec g;
      g.dims = {8, 8, 8};
      g.voxel_size = scale / 6.0;
      g.origin = glm::dvec3(-scale / 6.0);
      try {
        render_rsm(m.view(), l, g, RsmParams{});
      } catch (const BudgetExceeded&) {
      } catch (const InvalidArgument&) {
      }
    }
  }
}

}  // namespace
}  // namespace lucent
