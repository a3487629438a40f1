// Per-corner values rasterized over a UV layout (uv_raster.h).
#include "lucent/uv_raster.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

#include "lucent/errors.h"

namespace lucent {

UvImage rasterize_uv(const float* uv, const float* corner_values, std::size_t num_triangles, int channels, int size,
                     Interrupter* interrupter) {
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
  std::uint64_t visited = 0, next_poll = 0;
  // In texel-centre coordinates (the centre of texel x sits at x), as double: a UV of 1e-7 must not
  // move a texel in or out of a 16384-texel image.
  for (std::size_t t = 0; t < num_triangles; ++t) {
    double px[3], py[3];
    for (int c = 0; c < 3; ++c) {
      px[c] = double(uv[t * 6 + c * 2]) * size - 0.5;
      py[c] = double(uv[t * 6 + c * 2 + 1]) * size - 0.5;
    }
    const double det = (px[1] - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (py[1] - py[0]);
    if (!(std::abs(det) >= 1e-12) || !std::isfinite(det)) continue;  // degenerate, or 1e38 UVs overflow
    // The bounding box clamped to the image in double before the cast: a UV of 1e30 times size is past
    // int (UBSan float-cast-overflow, issue 17).
    const double hi = double(size - 1);
    const int x0 = int(std::clamp(std::floor(std::min({px[0], px[1], px[2]})), 0.0, hi + 1));
    const int y0 = int(std::clamp(std::floor(std::min({py[0], py[1], py[2]})), 0.0, hi + 1));
    const int x1 = int(std::clamp(std::ceil(std::max({px[0], px[1], px[2]})), -1.0, hi));
    const int y1 = int(std::clamp(std::ceil(std::max({py[0], py[1], py[2]})), -1.0, hi));
    if (interrupter && x1 >= x0 && y1 >= y0) {
      visited += std::uint64_t(x1 - x0 + 1) * std::uint64_t(y1 - y0 + 1);
      if (visited >= next_poll) {
        check_interrupt(interrupter, double(t) / double(num_triangles));
        next_poll = visited + (1u << 20);
      }
    }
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
  const std::size_t C = std::size_t(img.channels), N = std::size_t(S < 0 ? 0 : S) * std::size_t(S < 0 ? 0 : S);
  if (S < 0 || (N > 0 && img.channels < 1) || img.covered.size() != N || img.values.size() != N * C)
    throw InvalidArgument("fill_seams: the image's arrays do not match its size and channels");
  constexpr int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
  // filled: 1 once a texel has a value (covered, or filled by an earlier ring). Each ring reads only
  // texels filled before it (as the ring-by-ring definition says), so the order within a ring does
  // not matter. front: the unfilled texels with a filled 4-neighbour, the only ones a ring can fill;
  // keeping it (not scanning the image each ring) makes rings = 2^31 - 1 cost what 2 * size do.
  std::vector<std::uint8_t> filled = img.covered, queued(N, 0);
  std::vector<std::size_t> front, grown;
  auto enqueue_neighbours = [&](std::size_t p) {
    const int x = int(p % std::size_t(S)), y = int(p / std::size_t(S));
    for (int k = 0; k < 4; ++k) {
      const int xx = x + dx[k], yy = y + dy[k];
      if (xx < 0 || yy < 0 || xx >= S || yy >= S) continue;
      const std::size_t q = std::size_t(yy) * S + xx;
      if (!filled[q] && !queued[q]) {
        queued[q] = 1;
        front.push_back(q);
      }
    }
  };
  for (std::size_t p = 0; p < N; ++p)
    if (filled[p]) enqueue_neighbours(p);
  std::vector<float> sum(C);
  for (int r = 0; r < rings && !front.empty(); ++r) {
    grown.clear();
    for (std::size_t p : front) {
      const int x = int(p % std::size_t(S)), y = int(p / std::size_t(S));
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
      // Every texel of the front has a neighbour filled before this ring, so n >= 1.
      for (std::size_t c = 0; c < C; ++c) img.values[p * C + c] = sum[c] / float(n);
      grown.push_back(p);
    }
    for (std::size_t p : grown) filled[p] = 1;  // after the ring: its texels read the old state
    front.clear();
    for (std::size_t p : grown) enqueue_neighbours(p);
  }
}

}  // namespace lucent
