// The calibrated model and the scene-driven settings (model.h; docs/model.md, docs/fidelity.md).
#include "lucent/model.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "lucent/errors.h"
#include "lucent/fresnel.h"

namespace lucent {

CalibratedParams fitted_calibrated_params() {
  // bench/fidelity/fit_slabs.py on 15 Cycles 3.4.1 slabs (thickness 2-16 mm, Subsurface Color
  // 0.5/0.7/0.9, Radius (0.02, 0.01, 0.005) m, Random Walk); numbers in docs/model.md.
  CalibratedParams p;
  p.scale = 0.98614;
  p.absorption_floor = 0.0044555;  // ~1/224: close to the 1/256 of Cycles' 256-bounce walk limit
  p.norm_scale = 0.78398;
  p.norm_power = 0.50772;
  return p;
}

double calibrated_edge_sigma(double sigma_t, double albedo, double g, const CalibratedParams& p) {
  if (!(sigma_t > 0)) return 0.0;
  const double a = std::clamp(albedo, 0.0, 1.0);
  // Diffusion's sigma_tr = sigma_t sqrt(3 (1 - alpha)(1 - g alpha)) (sigma_a = (1 - alpha) sigma_t,
  // reduced sigma_t' = (1 - g alpha) sigma_t), with the fitted absorption floor b added to 1 - alpha.
  const double absorb = std::max(1.0 - a + p.absorption_floor, 0.0);
  const double reduce = std::max(1.0 - g * a, 0.0);
  return p.scale * sigma_t * std::sqrt(3.0 * absorb * reduce);
}

std::vector<Medium> calibrated_edge_media(const std::vector<Medium>& media, const CalibratedParams& p) {
  std::vector<Medium> out = media;
  for (Medium& m : out)
    for (int c = 0; c < 3; ++c)
      m.sigma_t[c] = static_cast<float>(calibrated_edge_sigma(m.sigma_t[c], m.albedo[c], m.anisotropy, p));
  return out;
}

std::array<double, 3> calibrated_normalization(const Medium& m, const CalibratedParams& p) {
  std::array<double, 3> n{};
  for (int c = 0; c < 3; ++c) {
    const double a = std::clamp(double(m.albedo[c]), 0.0, 1.0);
    const double x =
        std::sqrt(3.0 * std::max(1.0 - a + p.absorption_floor, 1e-12) * std::max(1.0 - m.anisotropy * a, 1e-12));
    n[c] = p.norm_scale * std::pow(x, p.norm_power);
  }
  return n;
}

int auto_resolution(double extent, const std::vector<Medium>& media, double mean_chord, double voxels_per_length,
                    double voxels_per_chord, int min_res, int max_res, const CalibratedParams& p) {
  if (!(extent > 0) || !std::isfinite(extent)) throw InvalidArgument("auto_resolution: extent must be finite and > 0");
  if (media.empty()) throw InvalidArgument("auto_resolution: no media");
  if (!(voxels_per_length > 0) || !(voxels_per_chord >= 0) || !(mean_chord >= 0) || min_res < 4 || max_res < min_res)
    throw InvalidArgument(
        "auto_resolution: need voxels_per_length > 0, voxels_per_chord >= 0, mean_chord >= 0 "
        "and 4 <= min_res <= max_res");
  // The most transmissive channel of any medium sets the scale of the visible gradients.
  double s = std::numeric_limits<double>::infinity();
  for (const Medium& m : media)
    for (int c = 0; c < 3; ++c) s = std::min(s, calibrated_edge_sigma(m.sigma_t[c], m.albedo[c], m.anisotropy, p));
  double want = s > 0 ? std::ceil(extent * voxels_per_length * s) : 0.0;
  if (mean_chord > 0 && voxels_per_chord > 0) want = std::max(want, std::ceil(extent * voxels_per_chord / mean_chord));
  return static_cast<int>(std::clamp(want, double(min_res), double(max_res)));
}

double mean_chord_length(const MeshView& mesh) {
  if (mesh.num_triangles == 0) return 0.0;
  validate_mesh(mesh);  // out-of-range indices were read past the vertex array (issue 17)
  // V = (1/6) sum p0 . (p1 x p2) (divergence theorem), A = (1/2) sum |(p1 - p0) x (p2 - p0)|.
  double V = 0, A = 0;
  for (std::int64_t f = 0; f < mesh.num_triangles; ++f) {
    const glm::dvec3 a = mesh.vertex(mesh.triangles[3 * f]), b = mesh.vertex(mesh.triangles[3 * f + 1]),
                     c = mesh.vertex(mesh.triangles[3 * f + 2]);
    V += glm::dot(a, glm::cross(b, c)) / 6.0;
    A += 0.5 * glm::length(glm::cross(b - a, c - a));
  }
  return A > 0 ? 4.0 * std::abs(V) / A : 0.0;
}

double display_cutoff(double max_irradiance, double eta, int bits, double normalization) {
  if (!(max_irradiance > 0) || !std::isfinite(max_irradiance))
    throw InvalidArgument("display_cutoff: irradiance must be > 0");
  if (bits < 1 || bits > 32) throw InvalidArgument("display_cutoff: bits must be in [1, 32]");
  if (!(normalization > 0)) throw InvalidArgument("display_cutoff: normalization must be > 0");
  const double n_min = -std::log(normalization * fresnel_transmittance(eta, 1.0) * max_irradiance);
  return n_min + std::log(2.0 * (std::ldexp(1.0, bits) - 1.0));
}

}  // namespace lucent
