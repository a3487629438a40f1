#include "lucent/workspace.h"

#include <gtest/gtest.h>

#include "voxel_test_meshes.h"

#include <cstring>
#include <vector>

#include "lucent/bake.h"

namespace lucent {

namespace {

// One frame of a back-lit sphere of a coloured medium (three channels solved, the solver's
// scratch used by one channel per thread), its volume and paths kept for comparison.
struct Frame {
  testing::TestMesh mesh;
  std::vector<float> points;
  BakeParams params;
};

Frame sphere_frame(double radius, int resolution, Model model = Model::Paper) {
  Frame f{testing::uv_sphere(radius, 48, 24), {}, {}};
  for (int i = 0; i < 9; ++i) f.points.insert(f.points.end(), {float(-0.4 * radius + 0.1 * radius * i), 0.f, 0.f});
  f.params.model = model;
  f.params.voxelize.resolution = resolution;
  f.params.return_volume = true;
  return f;
}

BakeResult bake_frame(const Frame& f, BakeWorkspace* ws) {
  Light sun;
  sun.direction = {0, 1, 0};
  sun.strength = 5.0;
  Medium m;
  m.sigma_t = {20.f, 40.f, 80.f};
  return cpu::bake(f.mesh.view(), {sun}, {m}, nullptr, nullptr, f.points.data(), f.points.size() / 3, f.params, nullptr,
                   ws);
}

// Bitwise equality of two float arrays (NaN-safe, +inf equal to +inf).
bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

void expect_same(const BakeResult& a, const BakeResult& b) {
  EXPECT_TRUE(same_bits(a.point_radiance, b.point_radiance));
  EXPECT_TRUE(same_bits(a.volume, b.volume));
  EXPECT_TRUE(same_bits(a.paths, b.paths));
  EXPECT_EQ(a.grid.spec.dims, b.grid.spec.dims);
}

}  // namespace

TEST(Workspace, ReusedFrameToFrameWithNothingMapped) {
  BakeWorkspace ws;
  const Frame f = sphere_frame(0.5, 32);
  bake_frame(f, &ws);
  const std::int64_t maps = ws.stats().maps;
  EXPECT_GT(maps, 0);
  EXPECT_GT(ws.bytes(), 0u);
  for (int frame = 0; frame < 3; ++frame) bake_frame(f, &ws);
  EXPECT_EQ(ws.stats().maps, maps) << "a frame of the same size mapped new buffers";
  EXPECT_EQ(ws.stats().releases, 0);
  EXPECT_EQ(ws.stats().bakes, 4);
}

TEST(Workspace, BitIdenticalToAFreshBakeWhateverTheBuffersHeld) {
  // The second shape reuses buffers full of the first one's values: a stage that relied on zeroed
  // memory would differ from the fresh bake.
  const Frame a = sphere_frame(0.5, 32), b = sphere_frame(0.45, 32);
  const BakeResult fresh_a = bake_frame(a, nullptr), fresh_b = bake_frame(b, nullptr);
  BakeWorkspace ws;
  expect_same(bake_frame(a, &ws), fresh_a);
  expect_same(bake_frame(b, &ws), fresh_b);
  expect_same(bake_frame(a, &ws), fresh_a);
  EXPECT_EQ(ws.stats().releases, 0);
}

TEST(Workspace, BitIdenticalUnderTheDiffusionModel) {
  const Frame f = sphere_frame(0.5, 24, Model::Diffusion);
  const BakeResult fresh = bake_frame(f, nullptr);
  BakeWorkspace ws;
  bake_frame(sphere_frame(0.45, 24, Model::Diffusion), &ws);
  expect_same(bake_frame(f, &ws), fresh);
}

TEST(Workspace, ReleasedOnAResolutionChange) {
  BakeWorkspace ws;
  bake_frame(sphere_frame(0.5, 32), &ws);
  const std::size_t at32 = ws.bytes();
  const BakeResult r48 = bake_frame(sphere_frame(0.5, 48), &ws);
  EXPECT_EQ(ws.stats().releases, 1);
  EXPECT_GT(ws.bytes(), at32);
  expect_same(r48, bake_frame(sphere_frame(0.5, 48), nullptr));
  ws.release();
  EXPECT_EQ(ws.bytes(), 0u);
  EXPECT_EQ(ws.stats().releases, 2);
}

TEST(Workspace, GivesMemoryBackOverItsCapOrTheBudget) {
  BakeWorkspace capped(1);
  bake_frame(sphere_frame(0.5, 32), &capped);
  EXPECT_EQ(capped.bytes(), 0u);
  BakeWorkspace budgeted;
  Frame f = sphere_frame(0.5, 32);
  f.params.voxelize.memory_budget = std::size_t(8) << 20;  // the bake fits; holding its buffers does not
  const BakeResult r = bake_frame(f, &budgeted);
  EXPECT_EQ(budgeted.bytes(), 0u);
  expect_same(r, bake_frame(f, nullptr));
}

}  // namespace lucent
