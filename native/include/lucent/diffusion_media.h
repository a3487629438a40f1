// The diffusion model's per-voxel coefficients from the bake's media (issue 11): the same grid, the
// same medium assignment and density as the other models, turned into absorption and reduced
// scattering:
//   sigma_a  = sigma_t (1 - albedo + b)      b: optional absorption floor (Cycles' walk cap, docs/model.md)
//   sigma_s' = sigma_t albedo (1 - g)
// Both are linear in sigma_t, so a density field scales them exactly as it scales sigma_t.
#pragma once

#include <cstdint>
#include <vector>

#include "lucent/grid.h"
#include "lucent/medium.h"

namespace lucent {

// voxel_media: spec.count() ids into media (-1 takes media[0], as build_sigma does; ids outside the
// mask are ignored), or nullptr for media[0] everywhere. sigma_a, sigma_s: spec.count()*channels (channels 1: Rec. 709
// luminance, as build_sigma); eta: spec.count() IORs of each voxel's medium (1 outside the mask) or nullptr.
// absorption_floor >= 0. 0 outside the mask.
void diffusion_coefficients(const std::vector<Medium>& media, const std::int32_t* voxel_media,
                            const DensityField* density, const GridSpec& spec, const std::uint8_t* mask, int channels,
                            double absorption_floor, float* sigma_a, float* sigma_s, float* eta);

}  // namespace lucent
