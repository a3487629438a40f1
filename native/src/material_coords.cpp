// Rest-pose material coordinates through each voxel's surface triangle frame (see material_coords.h).
#include "lucent/material_coords.h"

#include <cmath>
#include <string>

#include <omp.h>

#include "lucent/errors.h"
#include "lucent/resources.h"

namespace lucent {

namespace {
// Columns e1, e2, n with the UNIT normal n: the depth w below the surface is kept in metres, so
// skin that stretches or compresses in its plane (the inside and outside of a bend) keeps its
// thickness. Object-level scale is not a deformation: the caller places the rest pose with the
// object's current transform first (addon/media.py), so it never reaches this frame.
bool frame(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c, glm::dmat3& m) {
  glm::dvec3 e1 = b - a, e2 = c - a, n = glm::cross(e1, e2);
  double len = glm::length(n);
  if (!(len > 0) || !std::isfinite(len)) return false;
  m = glm::dmat3(e1, e2, n / len);
  // Reject near-degenerate frames whose inverse would amplify rounding: det = |e1 x e2|.
  return std::fabs(glm::determinant(m)) > 1e-24;
}
}  // namespace

std::vector<float> material_coords(const MeshView& deformed, const float* rest_vertices, const SurfaceMap& map,
                                   const GridSpec& spec, Interrupter* interrupter, std::size_t memory_budget) {
  if (!rest_vertices) throw InvalidArgument("material_coords: no rest positions");
  validate_grid_spec(spec, "material_coords");
  const std::size_t count = spec.count();
  check_budget(double(count) * 3 * sizeof(float), memory_budget, "material_coords");
  if (map.triangle.size() != count) throw InvalidArgument("material_coords: the surface map was made on another grid");
  for (std::int64_t i = 0; i < 3 * deformed.num_vertices; ++i)
    if (!std::isfinite(rest_vertices[i]))
      throw InvalidArgument("rest position of vertex " + std::to_string(i / 3) + " is NaN or infinite");
  MeshView rest = deformed;
  rest.vertices = rest_vertices;
  std::vector<float> out(count * 3, 0.f);
  const std::int64_t n = static_cast<std::int64_t>(count);
  const std::int64_t syz = std::int64_t(spec.dims.y) * spec.dims.z;
  constexpr std::int64_t kChunk = 1 << 14;
  RegionGuard guard(interrupter);
#pragma omp parallel for schedule(dynamic, 1) if (n > (1 << 15))
  for (std::int64_t v0 = 0; v0 < n; v0 += kChunk) {
    if (omp_get_thread_num() == 0) guard.poll(double(v0) / double(n));
    guard.run([&] {
      for (std::int64_t v = v0; v < std::min(n, v0 + kChunk); ++v) {
        std::int32_t f = map.triangle[v];
        if (f < 0) continue;
        const std::int32_t* t = deformed.triangles + 3 * std::int64_t(f);
        glm::dvec3 p = spec.centre(int(v / syz), int((v / spec.dims.z) % spec.dims.y), int(v % spec.dims.z));
        glm::dvec3 a = deformed.vertex(t[0]), a0 = rest.vertex(t[0]);
        glm::dmat3 md, mr;
        glm::dvec3 q;
        if (frame(a, deformed.vertex(t[1]), deformed.vertex(t[2]), md) &&
            frame(a0, rest.vertex(t[1]), rest.vertex(t[2]), mr)) {
          q = a0 + mr * (glm::inverse(md) * (p - a));
        } else {
          // Degenerate frame: translate with the nearest of the three vertices.
          int best = 0;
          double bd = 1e300;
          for (int c = 0; c < 3; ++c) {
            double d = glm::length(p - deformed.vertex(t[c]));
            if (d < bd) bd = d, best = c;
          }
          q = rest.vertex(t[best]) + (p - deformed.vertex(t[best]));
        }
        for (int c = 0; c < 3; ++c) out[3 * v + c] = static_cast<float>(q[c]);
      }
    });
  }
  guard.rethrow();
  return out;
}

}  // namespace lucent
