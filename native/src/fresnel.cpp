#include "lucent/fresnel.h"

#include <algorithm>
#include <cmath>

namespace lucent {

double fresnel_transmittance(double eta, double cos_i) {
  cos_i = std::clamp(cos_i, 0.0, 1.0);
  if (eta == 1.0) return 1.0;
  // Snell: sin_t = sin_i / eta. Light enters from index 1, so with eta >= 1 there is no total
  // internal reflection; for eta < 1 (leaving a denser medium) there can be.
  double sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
  if (sin2_t >= 1.0) return 0.0;
  double cos_t = std::sqrt(1.0 - sin2_t);
  // Fresnel equations for s and p polarization, averaged (unpolarized light).
  double rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
  double rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
  double r = 0.5 * (rs * rs + rp * rp);
  return std::clamp(1.0 - r, 0.0, 1.0);
}

double diffuse_transmittance(double eta) {
  // Egan & Hilgeman 1973 fit of the diffuse Fresnel reflectance, as in Cycles' bssrdf.h.
  double f_dr = -1.440 / (eta * eta) + 0.710 / eta + 0.668 + 0.0636 * eta;
  return std::clamp(1.0 - f_dr, 0.0, 1.0);
}

}  // namespace lucent
