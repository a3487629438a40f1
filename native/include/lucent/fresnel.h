// Fresnel transmittance of a smooth dielectric boundary (Ft in Eq. 1-2 of Ozawa et al. 2016).
#pragma once

namespace lucent {

// Unpolarized Fresnel transmittance 1 - R(eta, cos_i) for light arriving from outside (index 1)
// onto a medium of relative index eta, at incidence cosine cos_i in [0,1]. Exact Fresnel equations;
// 0 at grazing incidence, (1 - ((eta-1)/(eta+1))^2) at normal incidence.
double fresnel_transmittance(double eta, double cos_i);

// Hemispherically averaged diffuse transmittance 1 - F_dr(eta), with the polynomial fit
// F_dr = -1.440/eta^2 + 0.710/eta + 0.668 + 0.0636 eta (Egan & Hilgeman 1973; the same fit Cycles uses).
double diffuse_transmittance(double eta);

}  // namespace lucent
