#include "lucent/rsm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "lucent/errors.h"

namespace lucent {

namespace {

struct TestMesh {
  std::vector<float> v;
  std::vector<std::int32_t> t;
  MeshView view() const {
    MeshView m;
    m.vertices = v.data();
    m.num_vertices = std::int64_t(v.size() / 3);
    m.triangles = t.data();
    m.num_triangles = std::int64_t(t.size() / 3);
    return m;
  }
};

// Axis-aligned box [lo, hi], 12 outward-facing triangles.
TestMesh box(glm::dvec3 lo, glm::dvec3 hi) {
  TestMesh m;
  for (int i = 0; i < 8; ++i) {
    m.v.push_back(float((i & 1) ? hi.x : lo.x));
    m.v.push_back(float((i & 2) ? hi.y : lo.y));
    m.v.push_back(float((i & 4) ? hi.z : lo.z));
  }
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (auto& f : q) {
    m.t.insert(m.t.end(), {f[0], f[1], f[2]});
    m.t.insert(m.t.end(), {f[0], f[2], f[3]});
  }
  return m;
}

// Square [-s, s]^2 at height z.
TestMesh square(double s, double z) {
  TestMesh m;
  m.v = {float(-s), float(-s), float(z), float(s),  float(-s), float(z),
         float(s),  float(s),  float(z), float(-s), float(s),  float(z)};
  m.t = {0, 1, 2, 0, 2, 3};
  return m;
}

GridSpec grid_over(glm::dvec3 lo, glm::dvec3 hi, double h) {
  GridSpec g;
  g.voxel_size = h;
  g.origin = lo - h;
  g.dims = glm::ivec3(glm::ceil((hi - lo) / h)) + 2;
  return g;
}

glm::dvec3 total_flux(const std::vector<RsmTexel>& tx) {
  glm::dvec3 s(0.0);
  for (auto& t : tx) s += glm::dvec3(t.flux);
  return s;
}

}  // namespace

TEST(Rsm, SunOverUnitSquareCarriesIrradianceTimesArea) {
  TestMesh m = square(0.5, 0.0);
  GridSpec g = grid_over({-0.5, -0.5, -0.1}, {0.5, 0.5, 0.1}, 1.0 / 32);
  Light sun;
  sun.direction = {0, 0, -1};
  sun.strength = 3.0;
  sun.color = {1, 0.5, 0.25};
  RsmParams p;
  p.factor = 2;
  auto tx = render_rsm(m.view(), sun, g, p);
  glm::dvec3 f = total_flux(tx);
  // Perimeter error of the texel coverage: at most half a texel along each edge.
  double tol = 3.0 * 4.0 * (g.voxel_size / p.factor) * 0.5;
  EXPECT_NEAR(f.x, 3.0, tol);
  EXPECT_NEAR(f.y, 1.5, tol * 0.5);
  EXPECT_NEAR(f.z, 0.75, tol * 0.25);
  for (auto& t : tx) {
    EXPECT_NEAR(t.normal.z, 1.0f, 1e-6);  // faces the light, which travels -z
    EXPECT_NEAR(t.cos_theta, 1.0f, 1e-6);
    EXPECT_NEAR(t.position.z, 0.0f, 1e-6);
  }
  // Oblique sun: the square intercepts E cos(theta) per unit area.
  sun.direction = glm::normalize(glm::dvec3(1, 0, -1));
  f = total_flux(render_rsm(m.view(), sun, g, p));
  EXPECT_NEAR(f.x, 3.0 * std::sqrt(0.5), tol * 2);
}

TEST(Rsm, SunLightsOnlyTheFacingSideOfACube) {
  TestMesh m = box({-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5});
  GridSpec g = grid_over({-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5}, 1.0 / 16);
  Light sun;
  sun.direction = {-1, 0, 0};  // travels -x: lights the +x face
  auto tx = render_rsm(m.view(), sun, g, RsmParams{});
  ASSERT_FALSE(tx.empty());
  for (auto& t : tx) {
    EXPECT_NEAR(t.position.x, 0.5f, 1e-5) << "a texel off the lit face";
    EXPECT_NEAR(t.normal.x, 1.0f, 1e-6);
  }
  EXPECT_NEAR(total_flux(tx).x, 1.0, 0.1);
  // Oblique: two faces lit, never the far ones.
  sun.direction = glm::normalize(glm::dvec3(-1, -1, 0));
  tx = render_rsm(m.view(), sun, g, RsmParams{});
  for (auto& t : tx)
    EXPECT_TRUE(t.position.x > 0.4999f || t.position.y > 0.4999f) << t.position.x << " " << t.position.y;
  EXPECT_NEAR(total_flux(tx).x, std::sqrt(2.0), 0.15);  // projected area of the cube along (1,1,0)
}

TEST(Rsm, PointLightInsideAClosedBoxEmitsFourPiTimesIntensity) {
  TestMesh m = box({-1, -1, -1}, {1, 1, 1});
  GridSpec g = grid_over({-1, -1, -1}, {1, 1, 1}, 1.0 / 8);
  Light l;
  l.type = LightType::Point;
  l.position = {0.1, -0.2, 0.3};
  l.strength = 2.0;
  auto tx = render_rsm(m.view(), l, g, RsmParams{});
  EXPECT_NEAR(total_flux(tx).x, 4 * M_PI * 2.0, 1e-3 * 4 * M_PI * 2.0);
  for (auto& t : tx) EXPECT_GE(t.cos_theta, 0.f);
}

TEST(Rsm, PointLightFluxFallsOffWithDistance) {
  // A small square at distance d receives I * (solid angle) ~ I A / d^2.
  TestMesh m = square(0.05, 0.0);
  GridSpec g = grid_over({-0.05, -0.05, -0.01}, {0.05, 0.05, 0.01}, 0.005);
  Light l;
  l.type = LightType::Point;
  l.strength = 1.0;
  RsmParams p;
  p.factor = 4;
  for (double d : {1.0, 2.0, 4.0}) {
    l.position = {0, 0, d};
    double omega = 4 * std::atan(0.05 * 0.05 / (d * std::sqrt(2 * 0.05 * 0.05 + d * d)));
    // Coverage quantization: at most one texel footprint (the pitch) along each side of 0.1 m.
    double tol = 4 * (g.voxel_size / p.factor) / 0.1;
    EXPECT_NEAR(total_flux(render_rsm(m.view(), l, g, p)).x, omega, tol * omega) << d;
  }
}

TEST(Rsm, SpotConeEdgeAndPower) {
  TestMesh m = square(5.0, 0.0);
  GridSpec g = grid_over({-5, -5, -0.2}, {5, 5, 0.2}, 0.2);
  Light l;
  l.type = LightType::Spot;
  l.position = {0, 0, 1};
  l.direction = {0, 0, -1};
  l.spot_angle = M_PI / 3;  // 60 degree cone: radius tan(30) on the plane
  l.strength = 1.0;
  auto tx = render_rsm(m.view(), l, g, RsmParams{});
  double r_edge = std::tan(M_PI / 6);
  double rmax = 0;
  for (auto& t : tx) rmax = std::max(rmax, double(glm::length(glm::vec2(t.position))));
  EXPECT_LE(rmax, r_edge + 1e-6);
  EXPECT_GE(rmax, r_edge - 0.05);
  // Cycles' spot falls off as cos(angle to the axis): the flux in a cone of half angle a is
  // the integral of cos over it, pi sin^2 a.
  double cone = M_PI * std::pow(std::sin(M_PI / 6), 2);
  EXPECT_NEAR(total_flux(tx).x, cone, 0.02 * cone);
  // Blend softens the edge: less power, same outer radius.
  l.spot_blend = 0.5;
  auto soft = render_rsm(m.view(), l, g, RsmParams{});
  EXPECT_LT(total_flux(soft).x, total_flux(tx).x);
  EXPECT_GT(total_flux(soft).x, 0.5 * total_flux(tx).x);
  // A wide spot (full 180 degrees) uses more than the front face.
  l.spot_angle = M_PI;
  l.spot_blend = 0;
  l.position = {0, 0, 0.1};
  double half = total_flux(render_rsm(m.view(), l, g, RsmParams{})).x;
  // Flux on the square through a cos-weighted intensity: the integral of h^2 / r^4 over it,
  // by the midpoint rule.
  double plane = 0, hh = 0.1, step = 10.0 / 2000;
  for (int i = 0; i < 2000; ++i)
    for (int j = 0; j < 2000; ++j) {
      double x = -5 + (i + 0.5) * step, y = -5 + (j + 0.5) * step, r2 = x * x + y * y + hh * hh;
      plane += hh * hh / (r2 * r2) * step * step;
    }
  EXPECT_NEAR(half, plane, 0.02 * plane);
}

TEST(Rsm, AreaLightInsideABoxEmitsPiTimesIntensity) {
  TestMesh m = box({-1, -1, -1}, {1, 1, 1});
  GridSpec g = grid_over({-1, -1, -1}, {1, 1, 1}, 1.0 / 6);
  Light l;
  l.type = LightType::Area;
  l.position = {0, 0, 0.5};
  l.direction = {0, 0, -1};
  l.area_u = {0.2, 0, 0};
  l.area_v = {0, 0.1, 0};
  l.area_samples = 3;
  l.strength = 1.5;
  auto tx = render_rsm(m.view(), l, g, RsmParams{});
  // A cosine emitter of intensity I0 along its normal has power pi I0.
  EXPECT_NEAR(total_flux(tx).x, M_PI * 1.5, 0.01 * M_PI * 1.5);
  for (auto& t : tx) EXPECT_LT(t.position.z, 0.5f + 1e-5f) << "light behind the emitter";
}

TEST(Rsm, DeterministicForAnyThreadCount) {
  TestMesh m = box({-0.5, -0.3, -0.2}, {0.5, 0.3, 0.2});
  GridSpec g = grid_over({-0.5, -0.3, -0.2}, {0.5, 0.3, 0.2}, 1.0 / 40);
  Light l;
  l.type = LightType::Point;
  l.position = {0.7, 0.9, 1.1};
  RsmParams a, b;
  a.threads = 1;
  b.threads = 2;
  auto x = render_rsm(m.view(), l, g, a), y = render_rsm(m.view(), l, g, b);
  ASSERT_EQ(x.size(), y.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    EXPECT_EQ(x[i].triangle, y[i].triangle);
    EXPECT_EQ(x[i].flux.x, y[i].flux.x);
    EXPECT_EQ(x[i].position.x, y[i].position.x);
  }
}

TEST(Rsm, SunOverBudgetIsRefused) {
  TestMesh m = square(0.5, 0.0);
  GridSpec g = grid_over({-0.5, -0.5, -0.1}, {0.5, 0.5, 0.1}, 1.0 / 32);
  RsmParams p;
  p.max_texels = 100;
  EXPECT_THROW(render_rsm(m.view(), Light{}, g, p), BudgetExceeded);
  p.max_texels = 1 << 20;
  p.factor = 0;
  EXPECT_THROW(render_rsm(m.view(), Light{}, g, p), InvalidArgument);
}

}  // namespace lucent
