// Padding a grid outward from its medium (grid_pad.h).
#include "lucent/grid_pad.h"

#include <cstdint>
#include <cstring>

#include "lucent/errors.h"

namespace lucent {

namespace {

// Grids smaller than this are padded on one thread: a parallel region costs more than the work
// (a 64^3 preview grid pads in well under a millisecond; issue 16 keeps small loops serial).
constexpr std::size_t kParallelVoxels = std::size_t(1) << 21;

// out = in dilated by one voxel along axis (0 = x, 1 = y, 2 = z): the max over offsets -1, 0, +1.
// Along x and y a line of the result is the OR of up to three contiguous lines of the input (an
// x line spans ny*nz bytes, a y line nz bytes), which the compiler vectorizes; along z it is the
// OR of the line shifted by -1, 0 and +1.
void dilate_1d(const GridSpec& spec, const std::vector<std::uint8_t>& in, std::vector<std::uint8_t>& out, int axis) {
  const int nx = spec.dims.x, ny = spec.dims.y, nz = spec.dims.z;
  const std::size_t stride = axis == 0 ? std::size_t(ny) * nz : axis == 1 ? std::size_t(nz) : 1;
  const int len = spec.dims[axis];
  const std::uint8_t* src = in.data();
  std::uint8_t* dst = out.data();
  if (axis == 2) {
#pragma omp parallel for schedule(static) if (spec.count() >= kParallelVoxels)
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j) {
        const std::size_t row = spec.index(i, j, 0);
        const std::uint8_t* a = src + row;
        std::uint8_t* o = dst + row;
        o[0] = a[0] | (nz > 1 ? a[1] : 0);
        for (int k = 1; k + 1 < nz; ++k) o[k] = a[k - 1] | a[k] | a[k + 1];
        if (nz > 1) o[nz - 1] = a[nz - 2] | a[nz - 1];
      }
    return;
  }
  // Lines of `stride` bytes along the axis: outer index `o` runs over what lies above the axis.
  const int outer = axis == 0 ? 1 : nx;
#pragma omp parallel for schedule(static) if (spec.count() >= kParallelVoxels)
  for (int o = 0; o < outer; ++o)
    for (int a = 0; a < len; ++a) {
      const std::size_t line = (std::size_t(o) * len + a) * stride;
      const std::uint8_t* mid = src + line;
      const std::uint8_t* lo = a > 0 ? mid - stride : mid;
      const std::uint8_t* hi = a + 1 < len ? mid + stride : mid;
      std::uint8_t* d = dst + line;
      for (std::size_t t = 0; t < stride; ++t) d[t] = lo[t] | mid[t] | hi[t];
    }
}

void check_inputs(const GridSpec& spec, int channels, const float* data, const std::uint8_t* mask, int rings) {
  if (spec.dims.x < 1 || spec.dims.y < 1 || spec.dims.z < 1) throw InvalidArgument("pad_grid: grid has no voxels");
  if (channels < 1) throw InvalidArgument("pad_grid: channels must be >= 1");
  if (rings < 0) throw InvalidArgument("pad_grid: rings must be >= 0");
  if (!data || !mask) throw InvalidArgument("pad_grid: null array");
}

}  // namespace

void pad_grid_into(const GridSpec& spec, int channels, const float* data, const std::uint8_t* mask, int rings,
                   float* out, std::vector<std::uint8_t>* filled_mask) {
  check_inputs(spec, channels, data, mask, rings);
  if (!out) throw InvalidArgument("pad_grid: null array");
  const std::size_t n = spec.count();
  const std::size_t C = static_cast<std::size_t>(channels);
  if (out != data) std::memcpy(out, data, n * C * sizeof(float));
  std::vector<std::uint8_t> filled(n), next(n);
  for (std::size_t v = 0; v < n; ++v) filled[v] = mask[v] ? 1 : 0;
  const int nx = spec.dims.x, ny = spec.dims.y, nz = spec.dims.z;
  const bool parallel = n >= kParallelVoxels;
  std::vector<std::uint8_t> near(n), tmp(n);
  for (int ring = 0; ring < rings; ++ring) {
    // near = filled dilated by the 3x3x3 block, as three 1D passes (z, y, x): only voxels near the
    // filled set need the 26-neighbour search below, which keeps a ring's cost to the shell.
    dilate_1d(spec, filled, tmp, 2);
    dilate_1d(spec, tmp, near, 1);
    dilate_1d(spec, near, tmp, 0);
    near.swap(tmp);
    std::memcpy(next.data(), filled.data(), n);
    bool any = false;
    // A voxel filled in this ring takes its value from one filled in the previous ring (`filled`
    // does not change during the ring), and only unfilled voxels are written: reads and writes never
    // meet, so values go straight into out, in any order and on any thread.
#pragma omp parallel for schedule(static) reduction(|| : any) if (parallel)
    for (int i = 0; i < nx; ++i) {
      for (int j = 0; j < ny; ++j)
        for (int k = 0; k < nz; ++k) {
          const std::size_t v = spec.index(i, j, k);
          if (filled[v] || !near[v]) continue;
          int best_d2 = 4;
          std::size_t best = 0;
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
                  best = u;
                }
              }
          if (best_d2 == 4) continue;  // not reached: near[v] means a filled voxel in the 3x3x3 block
          for (std::size_t ch = 0; ch < C; ++ch) out[v * C + ch] = out[best * C + ch];
          next[v] = 1;
          any = true;
        }
    }
    if (!any) break;
    filled.swap(next);
  }
  if (filled_mask) *filled_mask = std::move(filled);
}

std::vector<float> pad_grid(const GridSpec& spec, int channels, const float* data, const std::uint8_t* mask, int rings,
                            std::vector<std::uint8_t>* filled_mask) {
  check_inputs(spec, channels, data, mask, rings);  // before the copy is allocated
  std::vector<float> out(spec.count() * static_cast<std::size_t>(channels));
  pad_grid_into(spec, channels, data, mask, rings, out.data(), filled_mask);
  return out;
}

}  // namespace lucent
