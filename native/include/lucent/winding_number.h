// Generalized winding numbers of a triangle soup (Jacobson, Kavan & Sorkine-Hornung, SIGGRAPH 2013),
// exact and tree-accelerated (the first-order "dipole" far field of Barill et al., SIGGRAPH 2018).
//
// w(q) = sum over triangles of Omega_t(q) / (4 pi), Omega_t the signed solid angle of t seen from q
// (Eq. 6 of Jacobson et al., after Van Oosterom & Strackee 1983). For a closed, outward-oriented mesh
// w is 1 inside and 0 outside; across a hole it falls smoothly from 1 to 0, so w >= 0.5 is a robust
// inside test for open, non-manifold and self-intersecting meshes. The orientation of the triangles
// matters (a flipped mesh gives -1 inside), the connectivity does not.
#pragma once

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "lucent/interrupt.h"
#include "lucent/mesh.h"

namespace lucent {

// Signed solid angle (steradians) of triangle (a,b,c) seen from q; positive when q is on the side
// opposite the normal (b-a)x(c-a), i.e. inside a closed outward-oriented mesh. Zero for degenerate
// triangles and for q in the triangle's plane.
double solid_angle(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c, const glm::dvec3& q);

// Exact w(q) by summing every triangle: O(T) per query. The reference for the tree.
double winding_number_exact(const MeshView& mesh, const glm::dvec3& q);

struct WindingTreeParams {
  // A node farther than beta * its radius is replaced by its dipole (first-order) term. Barill et
  // al. use beta = 2 with second-order terms; first order with beta = 2.5 keeps |error| well below
  // the 0.5 threshold away from the surface (test_winding_number.cpp measures it).
  double beta = 2.5;
  int leaf_size = 8;  // triangles per leaf (>= 1)
};

// A bounding-volume hierarchy over the non-degenerate triangles of a mesh, each node holding its
// area-weighted normal sum N = sum_t area_t * n_t and its area-weighted centroid p. Far from a node,
// its solid angle is approximately N . (p - q) / |p - q|^3 (Eq. 9 of Barill et al. to first order);
// near nodes are summed exactly. Queries are const and thread-safe; results do not depend on which
// thread asks. The mesh must be validated (validate_mesh) and must outlive nothing: the tree copies it.
class WindingNumberTree {
 public:
  WindingNumberTree(const MeshView& mesh, const WindingTreeParams& params = {});
  double operator()(const glm::dvec3& q) const;
  std::size_t num_triangles() const { return a_.size(); }

 private:
  struct Node {
    glm::dvec3 centre{0.0};       // area-weighted centroid, metres
    glm::dvec3 area_normal{0.0};  // sum of area * unit normal, m^2
    double radius = 0.0;          // every vertex of the node lies within radius of centre
    int first = 0, count = 0;     // triangle range (leaves)
    int left = -1, right = -1;    // children (inner nodes)
  };
  int build(int first, int count, std::vector<glm::dvec3>& centroids, std::vector<int>& order);

  WindingTreeParams params_;
  std::vector<Node> nodes_;
  std::vector<glm::dvec3> a_, b_, c_;  // triangle corners in leaf order
};

// inside[i] = w(points[i]) >= 0.5 for the n points (the voxelizers' tie-break, CPU and GPU alike).
// Few points are summed exactly (winding_number_exact, O(T) each: no tree to build, about 250 ms on
// the dragon's 200k triangles); once n * T passes kExactWindingWork the tree pays for its build and
// decides them. Each point is one serial evaluation, so the result does not depend on the threads.
// Parallel over the points; guard polls from the calling thread, between progress_from and
// progress_to. The mesh must be validated.
constexpr double kExactWindingWork = double(1 << 23);
void winding_inside(const MeshView& mesh, const std::vector<glm::dvec3>& points, std::uint8_t* inside,
                    RegionGuard& guard, double progress_from = 0.0, double progress_to = 1.0);

}  // namespace lucent
