#include "lucent/diffusion_media.h"

#include "lucent/errors.h"
#include "lucent/medium.h"

namespace lucent {

void diffusion_coefficients(const std::vector<Medium>& media, const std::int32_t* voxel_media,
                            const DensityField* density, const GridSpec& spec, const std::uint8_t* mask, int channels,
                            double absorption_floor, float* sigma_a, float* sigma_s, float* eta) {
  if (media.empty()) throw InvalidArgument("diffusion: at least one medium is needed");
  if (!(absorption_floor >= 0)) throw InvalidArgument("diffusion: absorption_floor must be >= 0");
  // Two media lists whose "extinction" is sigma_a and sigma_s', so build_sigma applies the medium
  // assignment, the density and the luminance rule exactly as it does for sigma_t.
  std::vector<Medium> absorbing = media, scattering = media;
  for (std::size_t m = 0; m < media.size(); ++m)
    for (int c = 0; c < 3; ++c) {
      const double st = media[m].sigma_t[c], a = media[m].albedo[c];
      absorbing[m].sigma_t[c] = static_cast<float>(st * (1.0 - a + absorption_floor));
      scattering[m].sigma_t[c] = static_cast<float>(st * a * (1.0 - media[m].anisotropy));
    }
  build_sigma(absorbing, voxel_media, density, spec, mask, channels, sigma_a);
  build_sigma(scattering, voxel_media, density, spec, mask, channels, sigma_s);
  if (eta) {
    for (std::size_t v = 0; v < spec.count(); ++v) {
      const std::int32_t id = voxel_media && voxel_media[v] >= 0 ? voxel_media[v] : 0;  // build_sigma's rule
      eta[v] = mask[v] && std::size_t(id) < media.size() ? media[id].ior : 1.f;
    }
  }
}

}  // namespace lucent
