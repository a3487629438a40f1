// Seeding, emitted radiance and surface sampling (Eqs. 1-3 of Ozawa et al. 2016).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "lucent/grid.h"
#include "lucent/rsm.h"

namespace lucent {

// Eq. 2-3: n0(v) = -ln(P_v), P_v = (1/N^2) sum_i Ft(eta, cos_i) A_i over the texels i that land in
// solid voxel v, with A_i = flux_i / (voxel_size/N)^2 the texel's power per unit area.
// seeds: spec.count()*channels, +inf where no texel landed. A texel that lands in an empty voxel is
// moved to the nearest solid voxel along -normal (at most two voxels). channels is 1 (luminance) or 3.
// solid is the medium mask (solid | surface), spec.count() flags. Throws InvalidArgument for a bad
// factor, channel count or eta.
void inject_seeds(const std::vector<RsmTexel>& texels, const GridSpec& spec, const std::uint8_t* solid, int rsm_factor,
                  double eta, int channels, float* seeds);

// The two halves of inject_seeds, for several lights: accumulate_irradiance adds one light's
// texels to P (spec.count()*channels doubles, W/m^2), serially in texel order so the sum is
// deterministic; triangle_eta (num_triangles IORs, indexed by RsmTexel::triangle) or nullptr for
// eta everywhere. seeds_from_irradiance writes n0 = -ln(P), +inf where P == 0.
void accumulate_irradiance(const std::vector<RsmTexel>& texels, const GridSpec& spec, const std::uint8_t* solid,
                           int rsm_factor, double eta, const float* triangle_eta, std::size_t num_triangles,
                           int channels, double* P);
void seeds_from_irradiance(const double* P, std::size_t n, float* seeds);

// The same in sparse form, which touches memory only where light lands (a dense double P is the
// size of the grid, and fresh pages are expensive): collect_irradiance appends one entry per texel
// and channel, reduce_irradiance sorts them stably by index (so each voxel sums in light and texel
// order: deterministic) and sums duplicates in double, and seeds_from_irradiance fills seeds
// (n entries) with -ln P there and +inf elsewhere.
struct IrradianceEntry {
  std::uint64_t index;  // voxel * channels + channel
  double value;         // W/m^2
};
void collect_irradiance(const std::vector<RsmTexel>& texels, const GridSpec& spec, const std::uint8_t* solid,
                        int rsm_factor, double eta, const float* triangle_eta, std::size_t num_triangles, int channels,
                        std::vector<IrradianceEntry>& out);
void reduce_irradiance(std::vector<IrradianceEntry>& entries);
void seeds_from_irradiance(const std::vector<IrradianceEntry>& reduced, std::size_t n, float* seeds);

// Eq. 1: L = ft * exp(-n) per voxel and channel, in float32 with no NaN, Inf or denormal: n above
// the float32 normal range gives 0, very negative n is clamped to the float maximum.
void emit_radiance(const float* paths, std::size_t n, double ft, float* radiance);

// Trilinear interpolation of a channels-last voxel field at world points, drawing only on voxels
// with valid[v] != 0 (solid voxels near the surface): weights are renormalized over valid corners;
// a point with no valid corner takes the nearest valid voxel within two voxels, else 0.
// points: num_points by 3, metres. out: num_points*channels.
void sample_points(const GridSpec& spec, int channels, const float* field, const std::uint8_t* valid,
                   const float* points, std::size_t num_points, float* out);

}  // namespace lucent
