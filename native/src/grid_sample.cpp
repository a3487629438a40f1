// Trilinear sampling of an affinely placed dense grid (see grid_sample.h).
#include "lucent/grid_sample.h"

#include <cmath>

#include "lucent/errors.h"

namespace lucent {

void validate_affine_grid(const AffineGrid& g) {
  if (g.dims.x < 1 || g.dims.y < 1 || g.dims.z < 1) throw InvalidArgument("grid has no voxels");
  if (g.channels < 1) throw InvalidArgument("grid needs channels >= 1");
  if (!g.data) throw InvalidArgument("grid has no data");
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (!std::isfinite(g.index_to_world[c][r])) throw InvalidArgument("grid transform is not finite");
  double det = glm::determinant(glm::dmat3(g.index_to_world));
  if (!(std::fabs(det) > 1e-300)) throw InvalidArgument("grid transform is singular");
}

void sample_affine_grid(const AffineGrid& g, const float* points, std::size_t num_points, float background,
                        float* out) {
  validate_affine_grid(g);
  const glm::dmat4 to_index = glm::inverse(g.index_to_world);
  const glm::dvec3 hi = glm::dvec3(g.dims - 1);
  const std::int64_t n = static_cast<std::int64_t>(num_points);
  const int C = g.channels;
  auto at = [&](const glm::ivec3& q, int c) {
    return g.data[((std::size_t(q.x) * g.dims.y + q.y) * g.dims.z + q.z) * C + c];
  };
#pragma omp parallel for schedule(static) if (n > (1 << 14))
  for (std::int64_t p = 0; p < n; ++p) {
    glm::dvec3 x(points[3 * p], points[3 * p + 1], points[3 * p + 2]);
    glm::dvec3 u = glm::dvec3(to_index * glm::dvec4(x, 1.0));
    float* dst = out + p * C;
    // Each sample covers its voxel [i-0.5, i+0.5]: beyond that band the point is outside the grid.
    if (!(u.x >= -0.5 && u.y >= -0.5 && u.z >= -0.5 && u.x <= hi.x + 0.5 && u.y <= hi.y + 0.5 && u.z <= hi.z + 0.5)) {
      for (int c = 0; c < C; ++c) dst[c] = background;
      continue;
    }
    u = glm::clamp(u, glm::dvec3(0.0), hi);
    glm::ivec3 b = glm::min(glm::ivec3(glm::floor(u)), g.dims - 1);
    glm::dvec3 t = u - glm::dvec3(b);
    for (int c = 0; c < C; ++c) {
      double acc = 0;
      for (int corner = 0; corner < 8; ++corner) {
        glm::ivec3 d(corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
        double w = (d.x ? t.x : 1 - t.x) * (d.y ? t.y : 1 - t.y) * (d.z ? t.z : 1 - t.z);
        if (w == 0) continue;
        acc += w * at(glm::min(b + d, g.dims - 1), c);
      }
      dst[c] = static_cast<float>(acc);
    }
  }
}

}  // namespace lucent
