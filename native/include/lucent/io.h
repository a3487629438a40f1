// File output behind small functions: OpenVDB volumes and OpenEXR images (native/src/io).
#pragma once

#include <string>
#include <vector>

#include "lucent/grid.h"

namespace lucent::io {

// Writes float grids (one per name; channels-last data of spec.count()*channels[i]) to one .vdb
// file, with the voxel-to-world transform of spec so Blender places the volume where it was baked.
// Vector grids (3 channels) become Vec3f grids. Throws IoError.
struct VdbGrid {
  std::string name;
  int channels = 1;
  const float* data = nullptr;
};
void write_vdb(const std::string& path, const GridSpec& spec, const std::vector<VdbGrid>& grids,
               float background = 0.f);

// Writes a width x height RGBA float32 image (row 0 at the bottom, as Blender stores pixels).
void write_exr(const std::string& path, int width, int height, const float* rgba);

}  // namespace lucent::io
