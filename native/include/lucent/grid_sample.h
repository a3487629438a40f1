// Trilinear sampling of a dense grid placed by an affine transform (a Volume object's grid: the
// VDB's own index-to-local map times the object's matrix_world), at arbitrary points (issue 5).
#pragma once

#include <cstddef>
#include <vector>

#include <glm/glm.hpp>

namespace lucent {

// A dense channels-last grid (grid.h storage order) whose sample (i,j,k) sits at the point
// index_to_world * (i, j, k, 1): OpenVDB's convention, where integer index coordinates are voxel
// centres. Column-major glm matrix, so index_to_world[3] is the translation.
struct AffineGrid {
  glm::ivec3 dims{0};
  int channels = 1;
  const float* data = nullptr;  // dims.x*dims.y*dims.z*channels
  glm::dmat4 index_to_world{1.0};
};

// Throws InvalidArgument for empty dims, channels < 1, no data, or a singular or non-finite transform.
void validate_affine_grid(const AffineGrid& g);

// Samples channel-interleaved values at num_points points (num_points by 3, world units) into out
// (num_points*channels). Trilinear between samples; outside the grid's sample lattice by more than
// half a voxel the value is `background` (a VDB's inactive value), within that band it is clamped
// to the border (a fog volume's last voxel covers half a voxel beyond its centre). Parallel, deterministic.
void sample_affine_grid(const AffineGrid& g, const float* points, std::size_t num_points, float background, float* out);

}  // namespace lucent
