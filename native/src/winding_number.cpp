#include "lucent/winding_number.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "lucent/errors.h"

namespace lucent {

namespace {
constexpr double kInv4Pi = 0.07957747154594767;  // 1 / (4 pi)
}

double solid_angle(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c, const glm::dvec3& q) {
  // Van Oosterom & Strackee 1983: tan(Omega/2) = det[a b c] / (|a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|)
  // with a, b, c relative to q. atan2 keeps the right branch when the denominator is negative.
  glm::dvec3 x = a - q, y = b - q, z = c - q;
  double lx = glm::length(x), ly = glm::length(y), lz = glm::length(z);
  double det = glm::dot(x, glm::cross(y, z));
  double den = lx * ly * lz + glm::dot(x, y) * lz + glm::dot(y, z) * lx + glm::dot(z, x) * ly;
  if (det == 0.0 && den >= 0.0) return 0.0;  // in the plane (or degenerate), outside the triangle
  // Most triangles of a winding-number sum are far from q: den > 0 and |det| << den. There
  // atan2(det, den) = atan(x), x = det / den, whose odd series to x^17 leaves less than
  // x^19 / 19 < 1e-18 |x| for |x| < 1/8: the value to within rounding, at a fraction of atan2's
  // cost (it was half of a tied voxel's exact sum: 130 ties of Suzanne cost 6.5 ms of a 10 ms
  // voxelization, issue 16).
  if (den > 0.0) {
    const double x = det / den;
    if (std::fabs(x) < 0.125) {
      const double x2 = x * x;
      double s = 1.0 / 17;
      for (double n : {15.0, 13.0, 11.0, 9.0, 7.0, 5.0, 3.0, 1.0}) s = 1.0 / n - x2 * s;
      return 2.0 * x * s;
    }
  }
  return 2.0 * std::atan2(det, den);
}

double winding_number_exact(const MeshView& mesh, const glm::dvec3& q) {
  double sum = 0.0;
  for (std::int64_t t = 0; t < mesh.num_triangles; ++t) {
    const std::int32_t* f = mesh.triangles + 3 * t;
    sum += solid_angle(mesh.vertex(f[0]), mesh.vertex(f[1]), mesh.vertex(f[2]), q);
  }
  return sum * kInv4Pi;
}

WindingNumberTree::WindingNumberTree(const MeshView& mesh, const WindingTreeParams& params) : params_(params) {
  if (!(params_.beta > 1.0) || !std::isfinite(params_.beta))
    throw InvalidArgument("winding tree beta must be finite and > 1");
  if (params_.leaf_size < 1) throw InvalidArgument("winding tree leaf_size must be >= 1");
  std::vector<glm::dvec3> centroids;
  std::vector<int> order;
  a_.reserve(static_cast<std::size_t>(mesh.num_triangles));
  for (std::int64_t t = 0; t < mesh.num_triangles; ++t) {
    const std::int32_t* f = mesh.triangles + 3 * t;
    glm::dvec3 a = mesh.vertex(f[0]), b = mesh.vertex(f[1]), c = mesh.vertex(f[2]);
    if (glm::length(glm::cross(b - a, c - a)) == 0.0) continue;  // degenerate: no solid angle
    a_.push_back(a);
    b_.push_back(b);
    c_.push_back(c);
    centroids.push_back((a + b + c) / 3.0);
    order.push_back(static_cast<int>(order.size()));
  }
  if (a_.empty()) return;
  nodes_.reserve(2 * a_.size() / params_.leaf_size + 2);
  build(0, static_cast<int>(a_.size()), centroids, order);
  // Reorder the corners into leaf order so leaves read contiguous memory.
  std::vector<glm::dvec3> a(a_.size()), b(a_.size()), c(a_.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    a[i] = a_[order[i]];
    b[i] = b_[order[i]];
    c[i] = c_[order[i]];
  }
  a_.swap(a);
  b_.swap(b);
  c_.swap(c);
}

// Median split on the longest axis of the centroid bounds (deterministic: nth_element on a strict
// order with the triangle index as tie-break).
int WindingNumberTree::build(int first, int count, std::vector<glm::dvec3>& centroids, std::vector<int>& order) {
  int id = static_cast<int>(nodes_.size());
  nodes_.push_back(Node{});
  Node node;
  node.first = first;
  node.count = count;
  double area_sum = 0.0;
  glm::dvec3 weighted(0.0), lo(INFINITY), hi(-INFINITY);
  for (int i = first; i < first + count; ++i) {
    int t = order[i];
    glm::dvec3 n2 = glm::cross(b_[t] - a_[t], c_[t] - a_[t]);  // 2 * area * unit normal
    double area = 0.5 * glm::length(n2);
    node.area_normal += 0.5 * n2;
    weighted += area * centroids[t];
    area_sum += area;
    for (const glm::dvec3& p : {a_[t], b_[t], c_[t]}) {
      lo = glm::min(lo, p);
      hi = glm::max(hi, p);
    }
  }
  node.centre = area_sum > 0.0 ? weighted / area_sum : 0.5 * (lo + hi);
  for (int i = first; i < first + count; ++i) {
    int t = order[i];
    for (const glm::dvec3& p : {a_[t], b_[t], c_[t]}) node.radius = std::max(node.radius, glm::length(p - node.centre));
  }
  if (count > params_.leaf_size) {
    glm::dvec3 clo(INFINITY), chi(-INFINITY);
    for (int i = first; i < first + count; ++i) {
      clo = glm::min(clo, centroids[order[i]]);
      chi = glm::max(chi, centroids[order[i]]);
    }
    glm::dvec3 ext = chi - clo;
    int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
    int half = count / 2;
    std::nth_element(order.begin() + first, order.begin() + first + half, order.begin() + first + count,
                     [&](int l, int r) {
                       double cl = centroids[l][axis], cr = centroids[r][axis];
                       return cl < cr || (cl == cr && l < r);
                     });
    node.left = build(first, half, centroids, order);
    node.right = build(first + half, count - half, centroids, order);
  }
  nodes_[id] = node;
  return id;
}

double WindingNumberTree::operator()(const glm::dvec3& q) const {
  if (nodes_.empty()) return 0.0;
  double sum = 0.0;
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    glm::dvec3 d = n.centre - q;
    double dist2 = glm::dot(d, d);
    double reach = params_.beta * n.radius;
    if (dist2 > reach * reach) {
      // Dipole term: Omega ~ N . (p - q) / |p - q|^3 (first order of Barill et al. 2018, Eq. 9).
      sum += glm::dot(n.area_normal, d) / (dist2 * std::sqrt(dist2));
    } else if (n.left < 0 || top + 2 > 128) {
      for (int i = n.first; i < n.first + n.count; ++i) sum += solid_angle(a_[i], b_[i], c_[i], q);
    } else {
      stack[top++] = n.right;
      stack[top++] = n.left;
    }
  }
  return sum * kInv4Pi;
}

void winding_inside(const MeshView& mesh, const std::vector<glm::dvec3>& points, std::uint8_t* inside,
                    RegionGuard& guard, double progress_from, double progress_to) {
  const std::int64_t n = static_cast<std::int64_t>(points.size());
  if (n == 0) return;
  const bool exact = double(n) * double(mesh.num_triangles) <= kExactWindingWork;
  std::unique_ptr<WindingNumberTree> tree;
  if (!exact) tree = std::make_unique<WindingNumberTree>(mesh);
  const std::int64_t step = exact ? 1 : 256;
#pragma omp parallel for schedule(dynamic, 1) if (n > step)
  for (std::int64_t s = 0; s < n; s += step) {
    guard.run([&] {
      for (std::int64_t t = s; t < std::min(n, s + step); ++t)
        inside[t] = (exact ? winding_number_exact(mesh, points[t]) : (*tree)(points[t])) >= 0.5;
    });
    if (omp_get_thread_num() == 0) guard.poll(progress_from + (progress_to - progress_from) * double(s) / double(n));
  }
}

}  // namespace lucent
