// The batched shadow maps (rsm_batch.h) against render_rsm light by light: bit for bit, for any thread
// count and any batch memory, with render_rsm's errors. render_rsm is a batch of one light, so these
// show that batching lights together changes nothing; what the texels are, rasterizer and gather,
// is shown by test_rsm.cpp and, for the clipped path, by the floor's solid angle below.
#include "lucent/rsm_batch.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "lucent/errors.h"
#include "voxel_test_meshes.h"

namespace lucent {

namespace {

using testing::TestMesh;  // voxel_test_meshes.h

// A UV sphere of radius r (rings x 2 rings quads, two triangles each, poles included).
TestMesh uv_sphere(double r, int rings) {
  TestMesh s;
  const int seg = 2 * rings;
  for (int i = 0; i <= rings; ++i)
    for (int j = 0; j < seg; ++j) {
      double th = M_PI * i / rings, ph = 2 * M_PI * j / seg;
      s.vertices.insert(s.vertices.end(), {float(r * std::sin(th) * std::cos(ph)),
                                           float(r * std::sin(th) * std::sin(ph)), float(r * std::cos(th))});
    }
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < seg; ++j) {
      int a = i * seg + j, b = i * seg + (j + 1) % seg, c = a + seg, d = b + seg;
      s.triangles.insert(s.triangles.end(), {a, c, b, b, c, d});
    }
  return s;
}

GridSpec grid_around(double r, double h) {
  GridSpec g;
  g.voxel_size = h;
  g.origin = glm::dvec3(-r - h);
  g.dims = glm::ivec3(int(std::ceil(2 * r / h)) + 2);
  return g;
}

// Suns from a spiral over the sphere of directions, then a point, a spot (with a blended edge) and an
// area light, the last two close enough that some triangles reach behind their eyes (clipping).
std::vector<Light> many_lights(int suns) {
  std::vector<Light> ls;
  for (int k = 0; k < suns; ++k) {
    double z = 1 - (2 * k + 1.0) / suns, phi = k * 2.39996322972865332;
    Light l;
    l.direction = -glm::dvec3(std::sqrt(1 - z * z) * std::cos(phi), std::sqrt(1 - z * z) * std::sin(phi), z);
    l.strength = 1.0 + k;
    l.color = {1.0, 0.5, 0.25};
    ls.push_back(l);
  }
  Light p;
  p.type = LightType::Point;
  p.position = {0.09, 0.02, 0.0};
  ls.push_back(p);
  Light s;
  s.type = LightType::Spot;
  s.position = {0.0, 0.052, 0.01};
  s.direction = {0.0, -1.0, 0.0};
  s.spot_angle = 1.2;
  s.spot_blend = 0.4;
  ls.push_back(s);
  Light a;
  a.type = LightType::Area;
  a.position = {0.0, 0.0, 0.06};
  a.area_u = {0.03, 0.0, 0.0};
  a.area_v = {0.0, 0.03, 0.0};
  a.area_samples = 2;
  ls.push_back(a);
  return ls;
}

bool same_bits(const std::vector<RsmTexel>& x, const std::vector<RsmTexel>& y) {
  if (x.size() != y.size()) return false;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const RsmTexel &a = x[i], &b = y[i];
    if (std::memcmp(&a.position, &b.position, sizeof a.position) ||
        std::memcmp(&a.normal, &b.normal, sizeof a.normal) || std::memcmp(&a.flux, &b.flux, sizeof a.flux) ||
        std::memcmp(&a.cos_theta, &b.cos_theta, sizeof a.cos_theta) || a.triangle != b.triangle)
      return false;
  }
  return true;
}

}  // namespace

TEST(RsmBatch, EveryLightsTexelsAreRenderRsmsBitForBit) {
  TestMesh m = uv_sphere(0.05, 24);
  GridSpec g = grid_around(0.05, 0.1 / 40);
  std::vector<Light> lights = many_lights(24);
  for (int threads : {1, 2}) {
    RsmParams p;
    p.threads = threads;
    std::vector<std::vector<RsmTexel>> batch = render_rsm_batch(m.view(), lights, g, p);
    ASSERT_EQ(batch.size(), lights.size());
    std::size_t lit = 0;
    for (std::size_t l = 0; l < lights.size(); ++l) {
      std::vector<RsmTexel> one = render_rsm(m.view(), lights[l], g, p);
      EXPECT_TRUE(same_bits(one, batch[l])) << "light " << l << " threads " << threads;
      lit += one.size();
    }
    EXPECT_GT(lit, 10000u);  // the comparison is over real maps, not empty ones
  }
}

TEST(RsmBatch, TrianglesClippedBehindTheEyeAreRenderRsms) {
  // Two triangles of a 1 m floor under lights 2 cm above it: the side faces of each cube map see the
  // floor through triangles that reach behind their eye, the clipped path of the rasterizer.
  TestMesh m;
  m.vertices = {-0.5f, -0.5f, 0.f, 0.5f, -0.5f, 0.f, 0.5f, 0.5f, 0.f, -0.5f, 0.5f, 0.f};
  m.triangles = {0, 1, 2, 0, 2, 3};
  GridSpec g;
  g.voxel_size = 1.0 / 32;
  g.origin = {-0.55, -0.55, -0.05};
  g.dims = {36, 36, 4};
  std::vector<Light> lights = many_lights(2);
  for (Light& l : lights) {
    l.position.z = 0.02;
    if (l.type != LightType::Sun) l.direction = glm::normalize(glm::dvec3(0.3, 0.0, -1.0));
  }
  RsmParams p;
  auto batch = render_rsm_batch(m.view(), lights, g, p);
  for (std::size_t l = 0; l < lights.size(); ++l) {
    std::vector<RsmTexel> one = render_rsm(m.view(), lights[l], g, p);
    EXPECT_TRUE(same_bits(one, batch[l])) << "light " << l;
    EXPECT_GT(one.size(), 100u);
  }
  // A point light 2 cm above the floor's centre: its texels carry I dOmega, so their flux sums to I
  // times the floor's solid angle, 4 atan(a b / (h sqrt(a^2 + b^2 + h^2))) = 6.057 sr for a = b =
  // 0.5, h = 0.02. Almost all of it is seen by the cube's side faces, through clipped triangles.
  Light point;
  point.type = LightType::Point;
  point.position = {0.0, 0.0, 0.02};
  double sum = 0;
  for (const RsmTexel& t : render_rsm(m.view(), point, g, p)) sum += t.flux.x;
  const double a = 0.5, h = 0.02;
  const double omega = 4 * std::atan(a * a / (h * std::sqrt(2 * a * a + h * h)));
  EXPECT_NEAR(sum / (point.color.x * point.strength), omega, 0.02 * omega);
}

TEST(RsmBatch, BatchMemoryAndOrderOfSinkCallsDoNotChangeTheTexels) {
  TestMesh m = uv_sphere(0.05, 16);
  GridSpec g = grid_around(0.05, 0.1 / 32);
  std::vector<Light> lights = many_lights(10);
  RsmParams p;
  auto whole = render_rsm_batch(m.view(), lights, g, p);
  RsmBatchParams small;
  small.max_bytes = 1;  // one light per batch
  std::vector<std::size_t> order;
  std::vector<std::vector<RsmTexel>> got(lights.size());
  render_rsm_batch(
      m.view(), lights, g, p,
      [&](std::size_t l, std::vector<RsmTexel>& t) {
        order.push_back(l);
        got[l] = std::move(t);
      },
      nullptr, small);
  ASSERT_EQ(order.size(), lights.size());
  for (std::size_t l = 0; l < lights.size(); ++l) {
    EXPECT_EQ(order[l], l);
    EXPECT_TRUE(same_bits(whole[l], got[l])) << "light " << l;
  }
}

TEST(RsmBatch, RefusesWhatRenderRsmRefusesBeforeAnySinkCall) {
  TestMesh m = uv_sphere(0.05, 8);
  GridSpec g = grid_around(0.05, 0.1 / 32);
  std::vector<Light> lights = many_lights(3);
  int calls = 0;
  RsmSink count = [&](std::size_t, std::vector<RsmTexel>&) { ++calls; };
  RsmParams p;
  p.max_texels = 100;  // every sun is over budget
  EXPECT_THROW(render_rsm_batch(m.view(), lights, g, p, count), BudgetExceeded);
  p = RsmParams();
  p.factor = 17;
  EXPECT_THROW(render_rsm_batch(m.view(), lights, g, p, count), InvalidArgument);
  EXPECT_EQ(calls, 0);
  EXPECT_THROW(render_rsm_batch(m.view(), lights, g, RsmParams(), RsmSink()), InvalidArgument);
  EXPECT_TRUE(render_rsm_batch(m.view(), {}, g, RsmParams()).empty());
}

}  // namespace lucent
