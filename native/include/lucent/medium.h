// Per-voxel extinction for a bake (issue 2 step 3; issue 5): one medium, or one medium per
// triangle carried inward from the surface, times an optional density field.
#pragma once

#include <cstdint>
#include <vector>

#include "lucent/bake.h"
#include "lucent/grid.h"
#include "lucent/interrupt.h"
#include "lucent/mesh.h"

namespace lucent {

// Throws InvalidArgument unless sigma_t is finite and >= 0, albedo in [0,1], g in (-1,1), ior in [1,4].
void validate_medium(const Medium& m, std::size_t index);

// Throws InvalidArgument for a density field with a bad grid, channel count, or a NaN, Inf or
// negative value.
void validate_density(const DensityField& d);

// Density channel c (0 when the field has one channel) at world point p: trilinear between voxel
// centres, clamped to the field's edge outside it (a field that ends at its bounds keeps its border
// value rather than dropping to 0, which would open a hole in the medium).
double sample_density(const DensityField& d, const glm::dvec3& p, int c);

// Medium id of every voxel in mask (spec.count() flags), -1 elsewhere. Each surface-touching voxel
// takes the medium of the nearest triangle through it (by the distance from the voxel centre to the
// triangle's plane, ties to the lower triangle index), found by sampling every triangle at a pitch
// of half a voxel; the ids are then carried inward by a breadth-first search over 6-neighbours in
// index order, so every medium voxel takes the id of its nearest (in BFS steps) surface voxel.
// Voxels no surface voxel reaches take medium 0. Deterministic for any thread count.
// triangle_media: num_triangles ids in [0, num_media).
std::vector<std::int32_t> assign_media(const MeshView& mesh, const std::int32_t* triangle_media, int num_media,
                                       const GridSpec& spec, const std::uint8_t* mask,
                                       Interrupter* interrupter = nullptr);

// sigma (spec.count()*channels, 1/m): media[id].sigma_t per voxel (voxel_media or nullptr for
// media[0]), times density sampled at the voxel centre; 0 outside mask. channels = 1 takes the
// Rec. 709 luminance of the RGB extinction (a grey approximation: exp(-mean sigma d) is not the
// mean of exp(-sigma d), see docs/model.md).
void build_sigma(const std::vector<Medium>& media, const std::int32_t* voxel_media, const DensityField* density,
                 const GridSpec& spec, const std::uint8_t* mask, int channels, float* sigma);

}  // namespace lucent
