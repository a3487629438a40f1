// Per-corner values rasterized over a UV layout (uv_raster.h).
#include "lucent/uv_raster.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "lucent/errors.h"

namespace lucent {

UvImage rasterize_uv(const float* uv, const float* corner_values, std::size_t num_triangles, int channels, int size) {
  if (size < 1) throw InvalidArgument("rasterize_uv: size must be >= 1");
  if (channels < 1) throw InvalidArgument("rasterize_uv: channels must be >= 1");
  if (num_triangles > 0 && (!uv || !corner_values)) throw InvalidArgument("rasterize_uv: null array");
  for (std::size_t i = 0; i < num_triangles * 6; ++i)
    if (!std::isfinite(uv[i]))
      throw InvalidArgument("rasterize_uv: non-finite UV at triangle " + std::to_string(i / 6));
  const std::size_t C = std::size_t(channels), S = std::size_t(size);
  UvImage img;
  img.size = size;
  img.channels = channels;
  img.values.assign(S * S * C, 0.f);
  img.covered.assign(S * S, 0);
  // In texel-centre coordinates (the centre of texel x sits at x), as double: a UV of 1e-7 must not
  // move a texel in or out of a 16384-texel image.
  for (std::size_t t = 0; t < num_triangles; ++t) {
    double px[3], py[3];
    for (int c = 0; c < 3; ++c) {
      px[c] = double(uv[t * 6 + c * 2]) * size - 0.5;
      py[c] = double(uv[t * 6 + c * 2 + 1]) * size - 0.5;
    }
    const double det = (px[1] - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (py[1] - py[0]);
    if (std::abs(det) < 1e-12) continue;
    const int x0 = std::max(0, int(std::floor(std::min({px[0], px[1], px[2]}))));
    const int y0 = std::max(0, int(std::floor(std::min({py[0], py[1], py[2]}))));
    const int x1 = std::min(size - 1, int(std::ceil(std::max({px[0], px[1], px[2]}))));
    const int y1 = std::min(size - 1, int(std::ceil(std::max({py[0], py[1], py[2]}))));
    const float* v = corner_values + t * 3 * C;
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        // Barycentric weights of the texel centre (w1 for corner 1, w2 for corner 2).
        const double w1 = ((x - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (y - py[0])) / det;
        const double w2 = ((px[1] - px[0]) * (y - py[0]) - (x - px[0]) * (py[1] - py[0])) / det;
        const double w0 = 1.0 - w1 - w2;
        constexpr double eps = -1e-9;  // edges belong to both triangles: no cracks between them
        if (w0 < eps || w1 < eps || w2 < eps) continue;
        const std::size_t p = std::size_t(y) * S + std::size_t(x);
        for (std::size_t c = 0; c < C; ++c)
          img.values[p * C + c] = float(w0 * v[c] + w1 * v[C + c] + w2 * v[2 * C + c]);
        img.covered[p] = 1;
      }
  }
  return img;
}

void fill_seams(UvImage& img, int rings) {
  if (rings < 0) throw InvalidArgument("fill_seams: rings must be >= 0");
  const int S = img.size;
  const std::size_t C = std::size_t(img.channels);
  std::vector<std::uint8_t> filled = img.covered, next;
  std::vector<float> sum(C);
  constexpr int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
  for (int r = 0; r < rings; ++r) {
    next = filled;
    for (int y = 0; y < S; ++y)
      for (int x = 0; x < S; ++x) {
        const std::size_t p = std::size_t(y) * S + x;
        if (filled[p]) continue;
        int n = 0;
        std::fill(sum.begin(), sum.end(), 0.f);
        for (int k = 0; k < 4; ++k) {
          const int xx = x + dx[k], yy = y + dy[k];
          if (xx < 0 || yy < 0 || xx >= S || yy >= S) continue;
          const std::size_t q = std::size_t(yy) * S + xx;
          if (!filled[q]) continue;
          for (std::size_t c = 0; c < C; ++c) sum[c] += img.values[q * C + c];
          ++n;
        }
        if (n == 0) continue;
        for (std::size_t c = 0; c < C; ++c) img.values[p * C + c] = sum[c] / float(n);
        next[p] = 1;
      }
    filled.swap(next);
  }
}

}  // namespace lucent
