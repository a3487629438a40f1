// Padding a grid outward from its medium (grid_pad.h).
#include "lucent/grid_pad.h"

#include <cstdint>

#include "lucent/errors.h"

namespace lucent {

namespace {

// out = in dilated by one voxel along axis (0 = x, 1 = y, 2 = z): the max over offsets -1, 0, +1.
void dilate_1d(const GridSpec& spec, const std::vector<std::uint8_t>& in, std::vector<std::uint8_t>& out, int axis) {
  const int nx = spec.dims.x, ny = spec.dims.y, nz = spec.dims.z;
  const std::size_t stride = axis == 0 ? std::size_t(ny) * nz : axis == 1 ? std::size_t(nz) : 1;
  const int len = spec.dims[axis];
#pragma omp parallel for schedule(static)
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k) {
        const std::size_t v = spec.index(i, j, k);
        const int a = axis == 0 ? i : axis == 1 ? j : k;
        std::uint8_t m = in[v];
        if (a > 0) m |= in[v - stride];
        if (a + 1 < len) m |= in[v + stride];
        out[v] = m;
      }
}

}  // namespace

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
  std::vector<std::uint8_t> near(n), tmp(n);
  for (int ring = 0; ring < rings; ++ring) {
    // near = filled dilated by the 3x3x3 block, as three 1D passes (z, y, x): only voxels near the
    // filled set need the 26-neighbour search below, which keeps a ring's cost to the shell.
    dilate_1d(spec, filled, tmp, 2);
    dilate_1d(spec, tmp, near, 1);
    dilate_1d(spec, near, tmp, 0);
    near.swap(tmp);
    bool any = false;
#pragma omp parallel for schedule(static) reduction(|| : any)
    for (int i = 0; i < nx; ++i) {
      for (int j = 0; j < ny; ++j)
        for (int k = 0; k < nz; ++k) {
          const std::size_t v = spec.index(i, j, k);
          source[v] = -1;
          if (filled[v] || !near[v]) continue;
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
