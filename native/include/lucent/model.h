// The calibrated model (issue 4; derivation and fit in docs/model.md, "Calibrated model"), and the
// "model only what the scene needs" helpers: resolution from the scattering length, cutoff from
// display precision.
//
// Model::Paper charges an edge length * sigma_t (Eqs. 1-3 of Ozawa et al. 2016). Light that goes
// through a highly scattering medium does not decay at sigma_t, though: it diffuses, and deep in the
// medium diffusion theory gives exp(-sigma_tr d) with sigma_tr = sqrt(3 sigma_a sigma_t'). Cycles'
// random walk decays faster than sigma_tr because every walk ends after 256 bounces (an absorption
// floor of about 1/256 per event for albedos near 1). The calibrated model keeps the diffusion
// form and fits two constants to Cycles 3.4 on back-lit slabs:
//   sigma_edge = a * sigma_t * sqrt(3 (1 - alpha + b) (1 - g alpha))                 (per channel)
// and a radiometric normalization N = c x^p with x = sqrt(3 (1 - alpha + b) (1 - g alpha)) (the ratio of
// the mean free path to the diffusion length: a medium that scatters more reflects more of what
// enters back out of the lit side), a factor on the seed irradiance P of Eq. 2 so that the exit
// radiance L = N Ft P exp(-path) of a slab matches Cycles' pixel values.
#pragma once

#include <array>
#include <vector>

#include "lucent/medium.h"
#include "lucent/mesh.h"

namespace lucent {

// Constants of the calibrated model, fitted by bench/fidelity/fit_slabs.py on the slabs only.
struct CalibratedParams {
  double scale = 1.0;             // a: multiplies the diffusion coefficient
  double absorption_floor = 0.0;  // b: extra absorption per scattering event (Cycles' bounce limit)
  double norm_scale = 1.0;        // c: N = c x^p
  double norm_power = 0.0;        // p
};

// The defaults fitted to Cycles 3.4.1 (docs/model.md gives the fit and its residuals).
CalibratedParams fitted_calibrated_params();

// sigma_edge of one channel, 1/m: a sigma_t sqrt(3 (1 - alpha + b) (1 - g alpha)). sigma_t >= 0 in
// 1/m, alpha in [0,1], g in (-1,1). Never NaN; 0 for sigma_t = 0.
double calibrated_edge_sigma(double sigma_t, double albedo, double g, const CalibratedParams& p);

// The media the solver sees under Model::Calibrated: each medium with sigma_t replaced by
// calibrated_edge_sigma per channel (albedo, g and ior kept). Density fields multiply the result
// exactly as they multiply sigma_t, because sigma_edge is linear in sigma_t.
std::vector<Medium> calibrated_edge_media(const std::vector<Medium>& media, const CalibratedParams& p);

// Radiometric normalization N = c x^p of the seed irradiance for one medium, per channel (> 0).
std::array<double, 3> calibrated_normalization(const Medium& m, const CalibratedParams& p);

// Model only what the scene needs (docs/fidelity.md).
//
// Resolution (voxels on the longest axis) from the scattering length and the object's thickness:
// the larger of ceil(extent * voxels_per_length * min_c sigma_edge_c) (resolve the attenuation
// length of the most transmissive channel, which carries most of the light) and
// ceil(extent * voxels_per_chord / mean_chord) (keep thin parts several voxels thick: a 2 mm slab
// on 2.5 mm voxels has no inside), clamped to [min_res, max_res]. extent: longest axis of the
// object, metres; mean_chord: its mean chord length 4V/A (mean_chord_length), 0 to ignore it.
// The edge sigma is the calibrated one (what the light actually does), whatever model is baked.
int auto_resolution(double extent, const std::vector<Medium>& media, double mean_chord = 0.0,
                    double voxels_per_length = 2.0, double voxels_per_chord = 6.0, int min_res = 16, int max_res = 256,
                    const CalibratedParams& p = fitted_calibrated_params());

// Mean chord length of a closed mesh, 4 V / A (Cauchy's formula for convex bodies; for a slab of
// thickness T it is about 2T, for a sphere of radius R 4R/3). Metres; 0 for an empty or flat mesh.
// Open or inconsistently oriented meshes give |V| from the signed divergence sum, an estimate.
// Throws InvalidArgument (validate_mesh) for NaN/Inf vertices or out-of-range indices.
double mean_chord_length(const MeshView& mesh);

// Cutoff tau_max from display precision: the brightest seed is n_min = -ln(N Ft(1) E_max) (normal
// incidence, E_max the largest irradiance on the object, W/m^2); a voxel whose path exceeds
// n_min + ln(2 (2^bits - 1)) emits less than half a step of a bits-deep display scaled to the
// brightest seed, so the solve can stop there. normalization = 1 for Model::Paper.
double display_cutoff(double max_irradiance, double eta, int bits, double normalization = 1.0);

}  // namespace lucent
