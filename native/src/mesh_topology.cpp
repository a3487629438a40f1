#include "lucent/mesh_topology.h"

#include <algorithm>
#include <cstring>
#include <vector>

#include <omp.h>

namespace lucent {

EdgeCounts count_edges(const MeshView& mesh) {
  // Each thread owns a range of vertices and the edges (a < b) whose smaller vertex a is in it. It
  // buckets them under a (a counting sort, so no O(E log E) sort of 64-bit keys), sorts each
  // bucket's few b's and counts runs of equal b. The counts are sums, so they do not depend on the
  // thread count.
  const std::int64_t nv = mesh.num_vertices;
  std::int64_t edges = 0, boundary = 0, non_manifold = 0, odd = 0;
  // Every thread scans all triangles, so two threads only pay off on large meshes.
#pragma omp parallel reduction(+ : edges, boundary, non_manifold, odd) if (mesh.num_triangles > (1 << 18))
  {
    const int t = omp_get_thread_num(), n = omp_get_num_threads();
    const std::int64_t lo = nv * t / n, hi = nv * (t + 1) / n;
    std::vector<std::int32_t> start(static_cast<std::size_t>(hi - lo) + 1, 0);
    auto each_edge = [&](auto&& f) {
      for (std::int64_t tri = 0; tri < mesh.num_triangles; ++tri) {
        const std::int32_t* v = mesh.triangles + 3 * tri;
        if (v[0] == v[1] || v[1] == v[2] || v[2] == v[0]) continue;  // degenerate
        for (int e = 0; e < 3; ++e) {
          std::int32_t a = v[e], b = v[e == 2 ? 0 : e + 1];
          if (a > b) std::swap(a, b);
          if (a >= lo && a < hi) f(static_cast<std::int32_t>(a - lo), b);
        }
      }
    };
    each_edge([&](std::int32_t a, std::int32_t) { ++start[a + 1]; });
    for (std::int64_t i = 0; i < hi - lo; ++i) start[i + 1] += start[i];
    std::vector<std::int32_t> other(static_cast<std::size_t>(start[hi - lo]));
    std::vector<std::int32_t> fill(start.begin(), start.end() - 1);
    each_edge([&](std::int32_t a, std::int32_t b) { other[fill[a]++] = b; });
    for (std::int64_t a = 0; a < hi - lo; ++a) {
      std::int32_t* first = other.data() + start[a];
      std::int32_t* last = other.data() + start[a + 1];
      // Buckets hold about six entries: insertion sort beats std::sort's set-up there.
      for (std::int32_t* i = first + 1; i < last; ++i) {
        std::int32_t x = *i;
        std::int32_t* j = i;
        for (; j > first && *(j - 1) > x; --j) *j = *(j - 1);
        *j = x;
      }
      for (std::int32_t* it = first; it != last;) {
        std::int32_t* run_end = it + 1;
        while (run_end != last && *run_end == *it) ++run_end;
        auto count = run_end - it;
        ++edges;
        if (count == 1)
          ++boundary;
        else if (count > 2)
          ++non_manifold;
        if (count % 2 == 1) ++odd;
        it = run_end;
      }
    }
  }
  EdgeCounts out;
  out.edges = edges;
  out.boundary = boundary;
  out.non_manifold = non_manifold;
  out.odd = odd;
  return out;
}

EdgeCounts EdgeCountCache::operator()(const MeshView& mesh) {
  const std::size_t n = static_cast<std::size_t>(3 * mesh.num_triangles);
  if (num_vertices_ == mesh.num_vertices && triangles_.size() == n &&
      std::memcmp(triangles_.data(), mesh.triangles, n * sizeof(std::int32_t)) == 0)
    return counts_;
  counts_ = count_edges(mesh);
  triangles_.assign(mesh.triangles, mesh.triangles + n);
  num_vertices_ = mesh.num_vertices;
  return counts_;
}

void EdgeCountCache::clear() {
  std::vector<std::int32_t>().swap(triangles_);
  num_vertices_ = -1;
}

}  // namespace lucent
