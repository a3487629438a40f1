// The shared bake plan (plan.h): one check per input, the grid, the memory estimate, and the media
// the solver sees under each model.
#include "lucent/plan.h"

#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

#include "lucent/errors.h"
#include "lucent/medium_source.h"
#include "lucent/model.h"
#include "lucent/voxelize.h"
#include "voxel_test_meshes.h"

namespace lucent {
namespace {

struct Box : testing::TestMesh {
  Box(glm::dvec3 lo, glm::dvec3 hi) : TestMesh(testing::box_mesh(lo, hi)) {}
};

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(Plan, DefaultsAreThePreviewPreset) {
  BakeParams p;
  EXPECT_EQ(p.voxelize.resolution, 64);
  EXPECT_EQ(p.connectivity, 18);
  EXPECT_EQ(p.rsm_factor, 2);
  EXPECT_EQ(p.model, Model::Diffusion);
  EXPECT_EQ(p.backend, Backend::Cpu);
}

TEST(Plan, GridIsTheVoxelizersAndTheMeshIsCheckedOnce) {
  Box box({0, 0, 0}, {1, 0.5, 0.25});
  BakeParams p;
  p.voxelize.resolution = 32;
  Medium m;
  BakePlan plan = plan_bake(box.view(), {Light{}}, {m}, nullptr, nullptr, nullptr, 0, p);
  GridSpec want = fit_grid(box.view(), p.voxelize);
  EXPECT_EQ(plan.spec.dims, want.dims);
  EXPECT_EQ(plan.spec.origin, want.origin);
  EXPECT_TRUE(plan.mesh.validated);
  EXPECT_FALSE(box.view().validated);
  // A grey scene solves one channel; the estimate is per voxel and grows with the channels.
  EXPECT_EQ(plan.solve_channels, 1);
  m.sigma_t = {1.f, 2.f, 3.f};
  BakePlan rgb = plan_bake(box.view(), {Light{}}, {m}, nullptr, nullptr, nullptr, 0, p);
  EXPECT_EQ(rgb.solve_channels, 3);
  EXPECT_GT(rgb.bytes, plan.bytes);
}

TEST(Plan, EachBadInputIsNamed) {
  Box box({0, 0, 0}, {1, 1, 1});
  const Medium m;
  auto plan_with = [&](BakeParams p, const std::int32_t* tm = nullptr) {
    return message_of([&] { plan_bake(box.view(), {Light{}}, {m, m}, tm, nullptr, nullptr, 0, p); });
  };
  BakeParams p;
  p.voxelize.resolution = 1025;
  EXPECT_NE(plan_with(p).find("resolution must be in [4, 1024]"), std::string::npos) << plan_with(p);
  p = BakeParams();
  p.connectivity = 7;
  EXPECT_NE(plan_with(p).find("connectivity"), std::string::npos);
  p = BakeParams();
  p.rsm_factor = 17;
  EXPECT_NE(plan_with(p).find("rsm_factor"), std::string::npos);
  p = BakeParams();
  std::vector<std::int32_t> ids(box.view().num_triangles, 0);
  ids[5] = 2;
  EXPECT_NE(plan_with(p, ids.data()).find("triangle_media[5]"), std::string::npos);
  p.voxelize.memory_budget = 1 << 20;
  p.voxelize.resolution = 256;
  EXPECT_THROW(plan_bake(box.view(), {Light{}}, {m}, nullptr, nullptr, nullptr, 0, p), BudgetExceeded);
}

TEST(Plan, SolverMediaArePerModel) {
  Medium m;
  m.sigma_t = {100.f, 200.f, 300.f};
  m.albedo = {0.9f, 0.8f, 0.5f};
  std::vector<Medium> paper = solver_media(Model::Paper, {m});
  EXPECT_EQ(paper[0].sigma_t, m.sigma_t);
  std::vector<Medium> cal = solver_media(Model::Calibrated, {m});
  std::vector<Medium> want = calibrated_edge_media({m}, fitted_calibrated_params());
  EXPECT_EQ(cal[0].sigma_t, want[0].sigma_t);
  EXPECT_NE(cal[0].sigma_t, m.sigma_t);  // the model changed the edge costs
  auto n_paper = seed_normalization(Model::Paper, {m});
  EXPECT_EQ(n_paper[0][0], 1.0);
  auto n_cal = seed_normalization(Model::Calibrated, {m});
  EXPECT_EQ(n_cal[0], calibrated_normalization(m, fitted_calibrated_params()));
}

TEST(Plan, MediumSourceIsCheckedInThePlan) {
  Box box({0, 0, 0}, {1, 1, 1});
  MediumSource s;
  s.strength = -1.f;
  EXPECT_THROW(plan_bake(box.view(), {Light{}}, {Medium{}}, nullptr, &s, nullptr, 0, BakeParams()), InvalidArgument);
  MediumSource open;
  Box inner({0.2, 0.2, 0.2}, {0.8, 0.8, 0.8});
  open.inclusions.push_back({inner.view(), {1, 1, 1}});
  open.inclusions.back().mesh.num_triangles = 0;
  EXPECT_NE(message_of([&] {
              plan_bake(box.view(), {Light{}}, {Medium{}}, nullptr, &open, nullptr, 0, BakeParams());
            }).find("inclusion 0"),
            std::string::npos);
}

}  // namespace
}  // namespace lucent
