// Triangle / axis-aligned box overlap, for marking the voxels a triangle passes through.
//
// Two equivalent exact tests on closed boxes: the separating-axis reference of Akenine-Moller
// ("Fast 3D triangle-box overlap testing", JGT 2001: 3 box normals, the triangle normal and 9 edge
// cross products), and the set-up-once form of Schwarz & Seidel ("Fast parallel surface and solid
// voxelization on GPUs", TOG 2010, Sec. 3.1): the box overlaps the triangle's plane, and its three
// axis projections overlap the triangle's projections. The second costs about 30 flops per box
// after a per-triangle set-up, which is what a voxelizer wants; test_triangle_box.cpp checks that
// the two agree.
#pragma once

#include <algorithm>
#include <cmath>

#include <glm/glm.hpp>

namespace lucent {

// Reference: does the triangle (a, b, c) overlap the closed box centre +- half (all axes)?
bool triangle_box_overlap(const glm::dvec3& centre, const glm::dvec3& half, const glm::dvec3& a, const glm::dvec3& b,
                          const glm::dvec3& c);

// Overlap of one triangle with unit boxes [p, p + 1] (voxels in voxel units), set up once.
class TriangleUnitBoxTest {
 public:
  TriangleUnitBoxTest(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
    const glm::dvec3 v[3] = {a, b, c};
    n_ = glm::cross(b - a, c - a);
    // Plane: the box corners farthest along -n and +n (the "critical point" c) bracket the plane.
    glm::dvec3 crit(n_.x > 0 ? 1.0 : 0.0, n_.y > 0 ? 1.0 : 0.0, n_.z > 0 ? 1.0 : 0.0);
    d1_ = glm::dot(n_, crit - a);
    d2_ = glm::dot(n_, glm::dvec3(1.0) - crit - a);
    // Projections onto xy, yz, zx: each edge's inward normal, offset so the test is >= 0 when the
    // box's most inward corner is inside the edge's half-plane (Eq. 4-5 of Schwarz & Seidel).
    const double sz = n_.z < 0 ? -1.0 : 1.0, sx = n_.x < 0 ? -1.0 : 1.0, sy = n_.y < 0 ? -1.0 : 1.0;
    for (int i = 0; i < 3; ++i) {
      glm::dvec3 e = v[(i + 1) % 3] - v[i];
      set_edge(xy_[i], -e.y * sz, e.x * sz, v[i].x, v[i].y);
      set_edge(yz_[i], -e.z * sx, e.y * sx, v[i].y, v[i].z);
      set_edge(zx_[i], -e.x * sy, e.z * sy, v[i].z, v[i].x);
    }
  }

  // Voxel [p, p + 1] overlaps the triangle (p = voxel index as doubles).
  bool overlaps(const glm::dvec3& p) const { return plane(p) && projections(p); }
  // For a triangle known to lie inside one slab along `axis` (0, 1, 2): the projection onto the
  // other two axes decides alone.
  bool overlaps_in_slab(const glm::dvec3& p, int axis) const {
    return axis == 2 ? edges(xy_, p.x, p.y) : axis == 0 ? edges(yz_, p.y, p.z) : edges(zx_, p.z, p.x);
  }

 private:
  struct Edge {
    double nu = 0, nv = 0, d = 0;
  };
  static void set_edge(Edge& e, double nu, double nv, double u, double v) {
    e.nu = nu;
    e.nv = nv;
    e.d = -(nu * u + nv * v) + std::max(0.0, nu) + std::max(0.0, nv);
  }
  static bool edges(const Edge* e, double u, double v) {
    return e[0].nu * u + e[0].nv * v + e[0].d >= 0 && e[1].nu * u + e[1].nv * v + e[1].d >= 0 &&
           e[2].nu * u + e[2].nv * v + e[2].d >= 0;
  }
  bool plane(const glm::dvec3& p) const {
    double np = glm::dot(n_, p);
    return (np + d1_) * (np + d2_) <= 0;
  }
  bool projections(const glm::dvec3& p) const {
    return edges(xy_, p.x, p.y) && edges(yz_, p.y, p.z) && edges(zx_, p.z, p.x);
  }

  glm::dvec3 n_;
  double d1_, d2_;
  Edge xy_[3], yz_[3], zx_[3];
};

}  // namespace lucent
