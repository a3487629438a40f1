// The voxel grid convention shared by every grid the core takes or returns.
//
// Voxel (i,j,k) spans origin + [i, i+1) * voxel_size on each axis; its centre is
// origin + (i + 0.5) * voxel_size. Storage is C order over [x][y][z] (z fastest), with channels
// last when there are several: value(i,j,k,c) = data[((i*ny + j)*nz + k)*C + c]. This is exactly a
// C-contiguous numpy array of shape (nx,ny,nz) or (nx,ny,nz,C).
#pragma once

#include <cstddef>
#include <cstdint>

#include <glm/glm.hpp>

namespace lucent {

struct GridSpec {
  glm::dvec3 origin{0.0};   // world-space corner of voxel (0,0,0), metres
  double voxel_size = 1.0;  // edge length of a cubic voxel, metres
  glm::ivec3 dims{0};       // nx, ny, nz

  std::size_t count() const {
    return static_cast<std::size_t>(dims.x) * static_cast<std::size_t>(dims.y) * static_cast<std::size_t>(dims.z);
  }
  std::size_t index(int i, int j, int k) const { return (static_cast<std::size_t>(i) * dims.y + j) * dims.z + k; }
  glm::dvec3 centre(int i, int j, int k) const { return origin + (glm::dvec3(i, j, k) + 0.5) * voxel_size; }
  bool contains(int i, int j, int k) const {
    return i >= 0 && j >= 0 && k >= 0 && i < dims.x && j < dims.y && k < dims.z;
  }
};

}  // namespace lucent
