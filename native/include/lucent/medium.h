// The medium of a bake (issue 2 step 3; issues 5 and 9): the optical properties of each medium, the
// heterogeneous source the engine evaluates on the bake's own grid, and the per-voxel extinction
// built from them (one medium, or one medium per triangle carried inward, times a density).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "lucent/grid.h"
#include "lucent/grid_sample.h"
#include "lucent/interrupt.h"
#include "lucent/mesh.h"

namespace lucent {

// Optical properties of one medium, per channel.
struct Medium {
  std::array<float, 3> sigma_t{100.f, 100.f, 100.f};  // extinction, 1/m
  std::array<float, 3> albedo{0.f, 0.f, 0.f};         // single-scattering albedo in [0,1]
  float anisotropy = 0.f;                             // Henyey-Greenstein g
  float ior = 1.4f;                                   // relative index of refraction (eta)
  // How light crosses the boundary into it. true: through a subsurface BSDF, whose walk Cycles
  // starts in a cosine-distributed direction (subsurface_random_walk.h); false: a volume's null
  // boundary, which light crosses unrefracted. Used by the diffusion model's sources (diffusion.h).
  bool diffuse_entry = true;
};

// A per-voxel density multiplier on the bake grid (what evaluate_density makes of a MediumSource,
// medium_source.h). data: spec.count() * channels (1 or 3), finite and >= 0.
struct DensityField {
  GridSpec spec;
  int channels = 1;
  const float* data = nullptr;
};

enum class MediumSourceKind {
  None,         // density 1 everywhere (inclusions may still apply)
  WorldGrid,    // a dense grid placed in world space, sampled at each medium voxel's centre
  RestField,    // a grid in rest-pose world space, sampled at each voxel's rest-pose material point
  VertexField,  // per-vertex values carried inward from the surface
};

// A closed mesh voxelized on the bake grid: inside it (solid & medium) the density is ratio.
struct Inclusion {
  MeshView mesh;                        // world metres
  std::array<float, 3> ratio{1, 1, 1};  // the inclusion's extinction over the host's, per channel
};

// The heterogeneous medium of one bake, evaluated by the engine on the bake's grid (medium_source.h).
// Arrays are the caller's (as MeshView).
struct MediumSource {
  MediumSourceKind kind = MediumSourceKind::None;
  // WorldGrid, RestField: 1 or 3 channels; index_to_world maps a sample index to world metres (to
  // rest-pose world metres for RestField). background: the value more than half a sample outside.
  AffineGrid field;
  float background = 1.f;
  const float* rest_vertices = nullptr;  // RestField: mesh.num_vertices by 3, rest pose in world metres
  const float* vertex_values = nullptr;  // VertexField: mesh.num_vertices by vertex_channels
  int vertex_channels = 1;               // 1 or 3
  float strength = 1.f;                  // >= 0, multiplies the sampled density after clamping it to >= 0
  std::vector<Inclusion> inclusions;
};

// Throws InvalidArgument unless sigma_t is finite and >= 0, albedo in [0,1], g in (-1,1), ior in [1,4].
void validate_medium(const Medium& m, std::size_t index);

// Medium id of every voxel in mask (spec.count() flags), -1 elsewhere. Each surface-touching voxel
// takes the medium of the nearest triangle through it (by the distance from the voxel centre to the
// triangle's plane, ties to the lower triangle index), found by sampling every triangle at a pitch
// of half a voxel; the ids are then carried inward by a breadth-first search over 6-neighbours in
// index order, so every medium voxel takes the id of its nearest (in BFS steps) surface voxel.
// Voxels no surface voxel reaches take medium 0. Deterministic for any thread count.
// triangle_media: num_triangles ids in [0, num_media), checked by the caller (the bake plan).
std::vector<std::int32_t> assign_media(const MeshView& mesh, const std::int32_t* triangle_media, int num_media,
                                       const GridSpec& spec, const std::uint8_t* mask,
                                       Interrupter* interrupter = nullptr);

// sigma (spec.count()*channels, 1/m): media[id].sigma_t per voxel (voxel_media or nullptr for
// media[0]), times density (on this grid, voxel for voxel; nullptr: 1); 0 outside mask. channels = 1 takes the Rec. 709
// luminance of the RGB extinction (a grey approximation: exp(-mean sigma d) is not the mean of exp(-sigma d), see
// docs/model.md).
void build_sigma(const std::vector<Medium>& media, const std::int32_t* voxel_media, const DensityField* density,
                 const GridSpec& spec, const std::uint8_t* mask, int channels, float* sigma);

}  // namespace lucent
