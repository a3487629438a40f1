// File output behind small functions: OpenVDB volumes and OpenEXR images (native/src/io).
#pragma once

#include <string>
#include <vector>

#include "lucent/grid.h"
#include "lucent/interrupt.h"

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

// Reading a grid back (issue 5: a Volume object's grid as a density source; native/src/io/vdb_read.cpp).
struct VdbGridInfo {
  std::string name;
  std::string value_type;  // OpenVDB's name: "float", "vec3s", ...
  int channels = 0;        // 1 or 3 for a grid read_vdb_grid accepts, 0 otherwise
};
// The grids in a .vdb file, in file order. Throws IoError (unreadable or damaged file, or the
// deadline passed), BudgetExceeded (reading needed more memory than the reader may take), Cancelled.
//
// Reading is isolated (vdb_read.cpp): OpenVDB runs only in the executable lucent_vdb_reader, found
// beside the binary this is linked into (or at $LUCENT_VDB_READER), in a process of its own with an
// address-space limit (512 MiB + 2 * max_bytes over its loaded libraries) and a deadline of timeout_s
// (0: vdb_read_deadline below), so a hostile file cannot corrupt the caller's memory (Blender's),
// hold it for minutes or take its memory. One reader is kept started ahead of the next read (it
// waits, loaded, for a request; none exists before the first read). The interrupter is polled every
// 50 ms while the reader works; cancelling kills it. Safe to call from several threads.
std::vector<VdbGridInfo> list_vdb_grids(const std::string& path, Interrupter* interrupter = nullptr,
                                        double timeout_s = 0);

// The default deadline (timeout_s = 0) of a read of path with max_bytes (0 for list_vdb_grids), in
// seconds: 4 + file size / 20 MB (x3 under ASan) + min(max_bytes, 1 GB) / 250 MB.
double vdb_read_deadline(const std::string& path, std::size_t max_bytes);

// One grid's active bounding box as a dense channels-last array (grid.h storage order).
struct VdbDense {
  std::string name;
  int channels = 1;
  glm::ivec3 dims{0};
  std::vector<float> data;         // dims.x*dims.y*dims.z*channels; inactive voxels hold the background
  glm::dmat4 index_to_local{1.0};  // dense index (i,j,k) = voxel centre -> the grid's space (column-major)
  float background = 0.f;
};
// Reads grid `name` (the first float/vector grid when empty). Throws IoError (unreadable file),
// InvalidArgument (no such grid, wrong value type, frustum transform, no active voxels, NaN/Inf),
// BudgetExceeded (dense copy over max_bytes; nothing allocated), Cancelled. Isolated as above.
VdbDense read_vdb_grid(const std::string& path, const std::string& name = "",
                       std::size_t max_bytes = std::size_t(1) << 30, Interrupter* interrupter = nullptr,
                       double timeout_s = 0);

// Writes a width x height RGBA float32 image (row 0 at the bottom, as Blender stores pixels).
void write_exr(const std::string& path, int width, int height, const float* rgba);

// A compressed half-float RGBA image, for texture atlases that Blender reads back (issue 10: the
// per-frame radiance atlas of a baked sequence). Same row order as write_exr (row 0 at the bottom).
// Values are finite (else InvalidArgument) and clamped to half's range, +-65504, which is far above
// any radiance of an emission shader of strength 1. ZIP suits smooth fields; PIZ suits noisy ones.
enum class ExrCompression { None, Zip, Piz };
void write_exr_half(const std::string& path, int width, int height, const float* rgba,
                    ExrCompression compression = ExrCompression::Zip);

}  // namespace lucent::io
