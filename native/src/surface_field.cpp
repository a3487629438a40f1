// Surface map and carried per-vertex fields (see surface_field.h).
#include "lucent/surface_field.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include <omp.h>

#include "lucent/errors.h"
#include "lucent/resources.h"

namespace lucent {

namespace {
constexpr std::uint64_t kNone = ~std::uint64_t(0);

inline void atomic_min(std::uint64_t* slot, std::uint64_t key) {
  std::uint64_t cur = __atomic_load_n(slot, __ATOMIC_RELAXED);
  while (key < cur && !__atomic_compare_exchange_n(slot, &cur, key, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
}
}  // namespace

glm::dvec3 closest_barycentric(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
  // Voronoi-region walk of Ericson 2005, 5.1.5, returning weights instead of the point.
  glm::dvec3 ab = b - a, ac = c - a, ap = p - a;
  double d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
  glm::dvec3 bp = p - b;
  double d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
  double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    double den = d1 - d3;
    double v = den > 0 ? d1 / den : 0;
    return {1 - v, v, 0};
  }
  glm::dvec3 cp = p - c;
  double d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
  double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    double den = d2 - d6;
    double w = den > 0 ? d2 / den : 0;
    return {1 - w, 0, w};
  }
  double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    double den = (d4 - d3) + (d5 - d6);
    double w = den > 0 ? (d4 - d3) / den : 0;
    return {0, 1 - w, w};
  }
  double sum = va + vb + vc;
  if (!(sum > 0)) return {1, 0, 0};  // degenerate
  double v = vb / sum, w = vc / sum;
  return {1 - v - w, v, w};
}

SurfaceMap map_to_surface(const MeshView& mesh, const GridSpec& spec, const std::uint8_t* mask,
                          Interrupter* interrupter, std::size_t memory_budget) {
  validate_mesh(mesh);
  validate_grid_spec(spec, "map_to_surface");
  if (!mask) throw InvalidArgument("map_to_surface: no mask");
  if (mesh.num_triangles >= (std::int64_t(1) << 32)) throw InvalidArgument("map_to_surface: too many triangles");
  const std::size_t count = spec.count();
  // triangle (4) + source (8) + best key (8) + the BFS queue (8) per voxel.
  check_budget(double(spec.dims.x) * spec.dims.y * spec.dims.z * 28.0, memory_budget, "map_to_surface");
  SurfaceMap out;
  out.triangle.assign(count, -1);
  out.source.assign(count, -1);
  // 1. Surface voxels: atomic minimum of (float bits of the distance) << 32 | triangle. Non-negative
  //    floats order like their bit patterns, so the key is a total order: deterministic.
  std::vector<std::uint64_t> best(count, kNone);
  const double h = spec.voxel_size;
  // The grid's box grown by one voxel: samples outside it cannot reach a voxel, so each row of
  // samples is clipped to it first. Without that, a big triangle on a small grid walked up to
  // 4096^2 / 2 samples to mark none (1,000 of them took 3.5 minutes; issue 17).
  const glm::dvec3 box_lo = spec.origin - h, box_hi = spec.origin + glm::dvec3(spec.dims + 1) * h;
  RegionGuard guard(interrupter);
  std::int64_t done = 0;  // triangles finished by the calling thread, for its progress
#pragma omp parallel for schedule(dynamic, 64) if (mesh.num_triangles > 4096)
  for (std::int64_t f = 0; f < mesh.num_triangles; ++f) {
    if (omp_get_thread_num() == 0 && (++done & 63) == 0) guard.poll(0.5 * double(f) / double(mesh.num_triangles));
    guard.run([&] {
      const std::int32_t* t = mesh.triangles + 3 * f;
      glm::dvec3 a = mesh.vertex(t[0]), b = mesh.vertex(t[1]), c = mesh.vertex(t[2]);
      if (!(glm::length(glm::cross(b - a, c - a)) > 0)) return;
      if (glm::any(glm::lessThan(glm::max(glm::max(a, b), c), box_lo)) ||
          glm::any(glm::greaterThan(glm::min(glm::min(a, b), c), box_hi)))
        return;  // wholly outside the grid
      double edge = std::max({glm::length(b - a), glm::length(c - b), glm::length(a - c)});
      int s = std::max(1, static_cast<int>(std::min(4096.0, std::ceil(edge / (0.5 * h)))));
      const glm::dvec3 step = (c - a) / double(s);
      for (int i = 0; i <= s; ++i) {
        if (guard.stopped()) return;
        // Row i: p(j) = base + j * step for j in [0, s - i]; keep the j whose p is in the box.
        const glm::dvec3 base = a + (b - a) * (double(i) / s);
        double j0 = 0, j1 = s - i;
        for (int ax = 0; ax < 3 && j0 <= j1; ++ax) {
          if (step[ax] == 0) {
            if (base[ax] < box_lo[ax] || base[ax] > box_hi[ax]) j1 = -1;
            continue;
          }
          double ta = (box_lo[ax] - base[ax]) / step[ax], tb = (box_hi[ax] - base[ax]) / step[ax];
          j0 = std::max(j0, std::floor(std::min(ta, tb)));
          j1 = std::min(j1, std::ceil(std::max(ta, tb)));
        }
        if (!(j0 <= j1)) continue;
        __atomic_fetch_add(&out.samples, std::uint64_t(j1 - j0 + 1), __ATOMIC_RELAXED);
        // Neighbouring samples of a row mostly land in the same voxel, whose distance to this
        // triangle does not depend on the sample: measured once per run of samples in one voxel.
        glm::ivec3 last_lo(std::numeric_limits<int>::min()), last_hi(std::numeric_limits<int>::min());
        for (int j = int(j0); j <= int(j1); ++j) {
          glm::dvec3 p = a + (b - a) * (double(i) / s) + (c - a) * (double(j) / s);
          // Every voxel whose CLOSED box holds the sample: a face lying exactly on a voxel
          // boundary (a box mesh fitted with a whole-voxel margin) then seeds the voxels on both
          // sides, not only the one above, which may be outside the mask.
          // Clamped before the cast: a sample just outside the box must not overflow int.
          glm::dvec3 u = glm::clamp((p - spec.origin) / h, glm::dvec3(-2.0), glm::dvec3(spec.dims + 2));
          glm::ivec3 lo(glm::floor(u - 1e-7)), hi(glm::floor(u + 1e-7));
          if (lo == last_lo && hi == last_hi) continue;
          last_lo = lo;
          last_hi = hi;
          for (int x = lo.x; x <= hi.x; ++x)
            for (int y = lo.y; y <= hi.y; ++y)
              for (int z = lo.z; z <= hi.z; ++z) {
                if (!spec.contains(x, y, z)) continue;
                std::size_t v = spec.index(x, y, z);
                if (!mask[v]) continue;
                glm::dvec3 q = spec.centre(x, y, z);
                glm::dvec3 w = closest_barycentric(q, a, b, c);
                float dist = static_cast<float>(glm::length(q - (w.x * a + w.y * b + w.z * c)));
                std::uint32_t bits;
                std::memcpy(&bits, &dist, sizeof bits);
                atomic_min(&best[v], (std::uint64_t(bits) << 32) | std::uint64_t(f));
              }
        }
      }
    });
  }
  guard.rethrow();
  check_interrupt(interrupter, 0.5);
  // 2. Breadth-first search inward, serial and in index order (deterministic).
  std::vector<std::size_t> queue;
  queue.reserve(count / 4 + 16);
  for (std::size_t v = 0; v < count; ++v)
    if (best[v] != kNone) {
      out.triangle[v] = static_cast<std::int32_t>(best[v] & 0xffffffffu);
      out.source[v] = static_cast<std::int64_t>(v);
      queue.push_back(v);
    }
  const std::size_t sy = spec.dims.z, sx = std::size_t(spec.dims.y) * spec.dims.z;
  const int off[6][3] = {{-1, 0, 0}, {1, 0, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, -1}, {0, 0, 1}};
  for (std::size_t head = 0; head < queue.size(); ++head) {
    if ((head & 0xfffff) == 0xfffff) check_interrupt(interrupter, 0.5 + 0.5 * double(head) / double(count));
    std::size_t v = queue[head];
    int i = int(v / sx), j = int((v / sy) % spec.dims.y), k = int(v % sy);
    for (auto& o : off) {
      int a = i + o[0], b = j + o[1], c = k + o[2];
      if (!spec.contains(a, b, c)) continue;
      std::size_t u = spec.index(a, b, c);
      if (!mask[u] || out.triangle[u] >= 0) continue;
      out.triangle[u] = out.triangle[v];
      out.source[u] = out.source[v];
      queue.push_back(u);
    }
  }
  return out;
}

std::vector<float> carry_vertex_field(const MeshView& mesh, const SurfaceMap& map, const GridSpec& spec,
                                      const float* values, int channels, float outside, Interrupter* interrupter,
                                      std::size_t memory_budget) {
  if (channels < 1) throw InvalidArgument("carry_vertex_field: channels must be >= 1");
  if (!values) throw InvalidArgument("carry_vertex_field: no values");
  validate_grid_spec(spec, "carry_vertex_field");
  const std::size_t count = spec.count();
  check_budget(double(count) * channels * sizeof(float), memory_budget, "carry_vertex_field");
  if (map.triangle.size() != count || map.source.size() != count)
    throw InvalidArgument("carry_vertex_field: the surface map was made on another grid");
  for (std::int64_t i = 0; i < mesh.num_vertices * channels; ++i)
    if (!std::isfinite(values[i]))
      throw InvalidArgument("attribute value of vertex " + std::to_string(i / channels) + " is NaN or infinite");
  std::vector<float> out(count * channels, outside);
  auto blend = [&](std::size_t v, float* dst) {
    std::int32_t f = map.triangle[v];
    const std::int32_t* t = mesh.triangles + 3 * std::int64_t(f);
    int i = int(v / (std::size_t(spec.dims.y) * spec.dims.z)), j = int((v / spec.dims.z) % spec.dims.y),
        k = int(v % spec.dims.z);
    glm::dvec3 w = closest_barycentric(spec.centre(i, j, k), mesh.vertex(t[0]), mesh.vertex(t[1]), mesh.vertex(t[2]));
    for (int c = 0; c < channels; ++c)
      dst[c] = static_cast<float>(w.x * values[std::int64_t(t[0]) * channels + c] +
                                  w.y * values[std::int64_t(t[1]) * channels + c] +
                                  w.z * values[std::int64_t(t[2]) * channels + c]);
  };
  const std::int64_t n = static_cast<std::int64_t>(count);
  // Surface voxels first (their own source), then every other voxel copies its source.
  RegionGuard guard(interrupter);
#pragma omp parallel for schedule(dynamic, 1 << 14) if (n > (1 << 16))
  for (std::int64_t v0 = 0; v0 < n; v0 += 1 << 14) {
    if (omp_get_thread_num() == 0) guard.poll(double(v0) / double(n));
    guard.run([&] {
      for (std::int64_t v = v0; v < std::min<std::int64_t>(n, v0 + (1 << 14)); ++v)
        if (map.triangle[v] >= 0 && map.source[v] == v) blend(std::size_t(v), out.data() + v * channels);
    });
  }
  guard.rethrow();
#pragma omp parallel for schedule(static) if (n > (1 << 16))
  for (std::int64_t v = 0; v < n; ++v)
    if (map.triangle[v] >= 0 && map.source[v] != v)
      std::copy_n(out.data() + map.source[v] * channels, channels, out.data() + v * channels);
  return out;
}

}  // namespace lucent
