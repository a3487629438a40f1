// Reflective shadow maps (step 2 of Ozawa et al. 2016; the RSM itself is Dachsbacher & Stamminger
// 2005): the gather of one rasterized view into lit texels, and render_rsm.
//
// Every view is a grid of texels, each one ray: parallel rays for the sun, rays from the light's
// position for the faces of a cube map (point, spot, area samples). rsm_batch.cpp scatters the
// triangles over the texels their projection covers and each covered texel keeps the nearest hit:
// an atomic minimum of the key (float bits of t) << 32 | triangle, a total order, so the winner of
// every texel is the same whatever order the threads visit the triangles in, and the map is
// deterministic for any thread count. This file turns the winners into texels with their flux.
#include "lucent/rsm.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "lucent/errors.h"
#include "lucent/resources.h"
#include "lucent/rsm_batch.h"
#include "lucent/rsm_views.h"
#include "rsm_gather.h"

namespace lucent {

namespace {

// Loops shorter than this run on the calling thread: a parallel region costs a barrier, which on a
// busy machine (a descheduled worker) can cost more than the loop. Results never depend on it.
constexpr std::int64_t kParallelMin = 1 << 16;

// RsmView::solid_angle with each corner's F computed once: the rows of corners below and above
// the current texel row, filled when first asked (NaN = not yet). Moving to the next row keeps the
// shared one. A texel needs four atan2 alone; in a lit run of texels this is one per texel, and the
// values are the same bits, since a corner's F depends only on its lattice coordinates.
class CornerRows {
 public:
  explicit CornerRows(const RsmView& v) : v_(v) {}
  double solid_angle(int a, int b) {
    if (lo_.empty()) {
      lo_.assign(static_cast<std::size_t>(v_.w) + 1, kUnset);
      hi_.assign(lo_.size(), kUnset);
    } else if (b == row_ + 1) {
      lo_.swap(hi_);
      std::fill(hi_.begin(), hi_.end(), kUnset);
    } else if (b != row_) {
      std::fill(lo_.begin(), lo_.end(), kUnset);
      std::fill(hi_.begin(), hi_.end(), kUnset);
    }
    row_ = b;
    const double ya = v_.y0 + b * v_.dy, yb = v_.y0 + (b + 1) * v_.dy;
    return at(hi_, a + 1, yb) - at(hi_, a, yb) - at(lo_, a + 1, ya) + at(lo_, a, ya);
  }

 private:
  static constexpr double kUnset = std::numeric_limits<double>::quiet_NaN();
  double at(std::vector<double>& r, int a, double y) {
    double& s = r[static_cast<std::size_t>(a)];
    if (std::isnan(s)) s = RsmView::corner_integral(v_.x0 + a * v_.dx, y);
    return s;
  }
  const RsmView& v_;
  int row_ = -2;
  std::vector<double> lo_, hi_;
};

// Turns the winners of one view into texels; weight(dir, a, b, corners) gives the RGB flux of
// texel (a, b) whose ray travels along dir (0 drops it), drawing its solid angle from corners. Rows
// are gathered in parallel chunks and concatenated in row order.
template <class Weight>
void gather(const MeshView& mesh, const RsmView& view, const detail::RsmKeyBuffer& keys, int threads, Weight&& weight,
            std::vector<RsmTexel>& out) {
  const int chunk_rows = 16;
  const int chunks = (view.h + chunk_rows - 1) / chunk_rows;
  std::vector<std::vector<RsmTexel>> parts(chunks);
  RegionGuard guard(nullptr);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) if (double(view.w) * view.h > kParallelMin)
  for (int c = 0; c < chunks; ++c) {
    guard.run([&] {
      CornerRows corners(view);
      for (int b = c * chunk_rows; b < std::min(view.h, (c + 1) * chunk_rows); ++b)
        for (int a = 0; a < view.w; ++a) {
          std::uint64_t key = keys[static_cast<std::size_t>(b) * view.w + a];
          if (key == detail::kNoHit) continue;
          auto f = static_cast<std::int64_t>(key & 0xffffffffu);
          const std::int32_t* tri = mesh.triangles + 3 * f;
          glm::dvec3 v0 = mesh.vertex(tri[0]), v1 = mesh.vertex(tri[1]), v2 = mesh.vertex(tri[2]);
          glm::dvec3 n = glm::normalize(glm::cross(v1 - v0, v2 - v0));
          glm::dvec3 ro = view.ray_origin(a, b), rd = view.ray_dir(a, b);
          double dn = glm::dot(n, rd);
          if (dn > 0) {
            n = -n;
            dn = -dn;
          }                         // the normal faces the light
          if (!(dn < 0)) continue;  // a ray in the triangle's plane carries no flux
          glm::dvec3 flux = weight(rd, a, b, corners);
          if (!(flux.x > 0 || flux.y > 0 || flux.z > 0)) continue;
          double t = glm::dot(n, v0 - ro) / dn;  // exact plane hit, not the float key
          const glm::dvec3 hit = ro + t * rd;
          // Texels are float32: a flux or a position past its range (a scene a trillion times too
          // large, an absurd power) is refused here rather than turned into inf, then NaN.
          const double largest = std::max({std::abs(hit.x), std::abs(hit.y), std::abs(hit.z), flux.x, flux.y, flux.z});
          if (!(largest <= double(std::numeric_limits<float>::max())))
            throw InvalidArgument(
                "a shadow-map texel's flux or position does not fit float32: the scene's scale "
                "or the light's power is out of range");
          RsmTexel tx;
          tx.position = glm::vec3(hit);
          tx.normal = glm::vec3(n);
          tx.flux = glm::vec3(flux);
          tx.cos_theta = static_cast<float>(-dn);
          tx.triangle = static_cast<std::int32_t>(f);
          parts[c].push_back(tx);
        }
    });
  }
  guard.rethrow();
  std::size_t total = out.size();
  for (auto& p : parts) total += p.size();
  if (total > out.capacity()) out.reserve(std::max(total, 2 * out.capacity()));  // geometric: many views
  for (auto& p : parts) out.insert(out.end(), p.begin(), p.end());
}

}  // namespace

// The texels of one rasterized view (rsm_gather.h): the flux each lit texel carries.
void detail::gather_rsm_view(const MeshView& mesh, const Light& light, const RsmView& v, const RsmKeyBuffer& keys,
                             int threads, std::vector<RsmTexel>& out) {
  gather(
      mesh, v, keys, threads,
      [&](const glm::dvec3& dir, int a, int b, CornerRows& corners) {
        if (v.ortho) return v.flux;  // E * texel cross-section, W
        // The cone or the emitter's cosine first: a texel outside it costs no solid angle.
        double w = 1.0;
        if (light.type == LightType::Spot) w = v.cone(dir);
        if (light.type == LightType::Area) w = std::max(0.0, glm::dot(dir, v.axis));  // Lambert emitter
        if (!(w > 0)) return glm::dvec3(0.0);
        return v.flux * (corners.solid_angle(a, b) * w);  // I * dOmega, W (flux holds I per eye)
      },
      out);
}

// One light is a batch of one (rsm_batch.cpp rasterizes every view, this file gathers them): one
// rasterizer for both entry points, so a single map and a world's K maps cannot drift apart.
std::vector<RsmTexel> render_rsm(const MeshView& mesh, const Light& light, const GridSpec& grid,
                                 const RsmParams& params, Interrupter* interrupter) {
  std::vector<RsmTexel> out;
  render_rsm_batch(
      mesh, {light}, grid, params, [&](std::size_t, std::vector<RsmTexel>& texels) { out = std::move(texels); },
      interrupter);
  return out;
}

}  // namespace lucent
