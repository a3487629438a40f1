// The engine's own evaluation of a heterogeneous medium source on the bake grid (issue 9): what the
// add-on used to compute in Python (addon/media.py, density_for) before every bake, now done once,
// in the bake, on the grid the bake voxelized.
#pragma once

#include <cstdint>
#include <vector>

#include "lucent/grid.h"
#include "lucent/interrupt.h"
#include "lucent/medium.h"
#include "lucent/mesh.h"

namespace lucent {

// Throws InvalidArgument naming the first bad part of a source for a bake of `mesh`: field grids
// (1 or 3 channels, finite invertible transform), rest vertices or vertex values (finite; rest
// vertices need mesh.num_vertices rows), a negative or non-finite strength, and inclusions
// (validate_mesh, finite ratio >= 0), each named "inclusion i".
void validate_medium_source(const MeshView& mesh, const MediumSource& source);

// Channels of the density evaluate_density returns: 3 when the source has 3 channels or there are
// inclusions (their ratio is per channel), else 1.
int density_channels(const MediumSource& source);

// The density multiplier on the bake grid (spec.count() * density_channels(source) floats):
//   1. the source's value at every voxel of mask, 1 elsewhere: WorldGrid samples the field at the
//      voxel centre; RestField maps the centre through its nearest deformed triangle to the rest
//      pose (map_to_surface, material_coords) and samples the field there; VertexField carries the
//      per-vertex values inward (carry_vertex_field, 1 outside mask); None is 1 everywhere;
//   2. clamped to >= 0 and multiplied by strength;
//   3. each inclusion, voxelized on spec, sets ratio (per channel) in its solid voxels of mask.
// mesh: the bake's (deformed, world) mesh, validated. Throws InvalidArgument for an open inclusion
// or one without triangles, naming it, and Cancelled.
std::vector<float> evaluate_density(const MeshView& mesh, const MediumSource& source, const GridSpec& spec,
                                    const std::uint8_t* mask, Interrupter* interrupter = nullptr);

// A WorldGrid source that reads a DensityField (sample (i,j,k) at its voxel centre), with density
// 1 more than half a voxel outside it: the C++ tests' way to give a density on a grid of its own.
MediumSource world_grid_source(const DensityField& d);

}  // namespace lucent
