// Padding a grid outward from its medium (grid_pad.h).
#include "lucent/grid_pad.h"

#include <cstdint>

#include "lucent/errors.h"

namespace lucent {

std::vector<float> pad_grid(const GridSpec& spec, int channels, const float* data, const std::uint8_t* mask, int rings,
                            std::vector<std::uint8_t>* filled_mask) {
  if (spec.dims.x < 1 || spec.dims.y < 1 || spec.dims.z < 1) throw InvalidArgument("pad_grid: grid has no voxels");
  if (channels < 1) throw InvalidArgument("pad_grid: channels must be >= 1");
  if (rings < 0) throw InvalidArgument("pad_grid: rings must be >= 0");
  if (!data || !mask) throw InvalidArgument("pad_grid: null array");
  const std::size_t n = spec.count();
  const std::size_t C = static_cast<std::size_t>(channels);
  std::vector<float> out(data, data + n * C);
  std::vector<std::uint8_t> filled(n), next(n);
  for (std::size_t v = 0; v < n; ++v) filled[v] = mask[v] ? 1 : 0;
  // The source of each newly filled voxel, chosen from `filled` of the previous ring only.
  std::vector<std::int64_t> source(n, -1);
  const int nx = spec.dims.x, ny = spec.dims.y, nz = spec.dims.z;
  for (int ring = 0; ring < rings; ++ring) {
    bool any = false;
#pragma omp parallel for schedule(static) reduction(|| : any)
    for (int i = 0; i < nx; ++i) {
      for (int j = 0; j < ny; ++j)
        for (int k = 0; k < nz; ++k) {
          const std::size_t v = spec.index(i, j, k);
          source[v] = -1;
          if (filled[v]) continue;
          int best_d2 = 4;
          std::int64_t best = -1;
          // Visiting neighbours in increasing linear index and keeping strictly smaller distances
          // makes ties go to the lowest index.
          for (int di = -1; di <= 1; ++di)
            for (int dj = -1; dj <= 1; ++dj)
              for (int dk = -1; dk <= 1; ++dk) {
                const int a = i + di, b = j + dj, c = k + dk;
                if (!spec.contains(a, b, c)) continue;
                const std::size_t u = spec.index(a, b, c);
                if (!filled[u]) continue;
                const int d2 = di * di + dj * dj + dk * dk;
                if (d2 < best_d2) {
                  best_d2 = d2;
                  best = static_cast<std::int64_t>(u);
                }
              }
          source[v] = best;
          any = any || best >= 0;
        }
    }
    if (!any) break;
#pragma omp parallel for schedule(static)
    for (std::int64_t v = 0; v < static_cast<std::int64_t>(n); ++v) {
      next[v] = filled[v];
      if (source[v] < 0) continue;
      const std::size_t s = static_cast<std::size_t>(source[v]);
      for (std::size_t c = 0; c < C; ++c) out[v * C + c] = out[s * C + c];
      next[v] = 1;
    }
    filled.swap(next);
  }
  if (filled_mask) *filled_mask = std::move(filled);
  return out;
}

}  // namespace lucent
