// OpenVDB output (libopenvdb 10, the library Blender 3.4 itself links), behind io::write_vdb.
#include <openvdb/openvdb.h>

#include <cmath>
#include <cstdio>
#include <mutex>

#include "lucent/errors.h"
#include "lucent/io.h"
#include "lucent/resources.h"

namespace lucent::io {
namespace {

// OpenVDB places index (i,j,k) at the voxel centre, so the transform is scale by voxel_size then
// translate to the centre of voxel (0,0,0): origin + voxel_size/2 (the convention of grid.h).
openvdb::math::Transform::Ptr transform_of(const GridSpec& spec) {
  auto t = openvdb::math::Transform::createLinearTransform(spec.voxel_size);
  t->postTranslate(openvdb::Vec3d(spec.origin.x, spec.origin.y, spec.origin.z) + 0.5 * spec.voxel_size);
  return t;
}

template <class GridT, class Value, class Fill>
typename GridT::Ptr make_grid(const GridSpec& spec, const std::string& name, Value background, Fill&& value_at) {
  auto grid = GridT::create(background);
  grid->setName(name);
  grid->setTransform(transform_of(spec));
  grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  auto acc = grid->getAccessor();
  for (int i = 0; i < spec.dims.x; ++i)
    for (int j = 0; j < spec.dims.y; ++j)
      for (int k = 0; k < spec.dims.z; ++k) {
        Value v = value_at(spec.index(i, j, k));
        if (v != background) acc.setValue(openvdb::Coord(i, j, k), v);  // sparse: only non-background voxels
      }
  grid->pruneGrid();
  return grid;
}

}  // namespace

void write_vdb(const std::string& path, const GridSpec& spec, const std::vector<VdbGrid>& grids, float background) {
  static std::once_flag init;
  std::call_once(init, [] { openvdb::initialize(); });
  validate_grid_spec(spec, "write_vdb");
  // OpenVDB refuses a transform whose scale matrix is nearly singular (determinant voxel_size^3
  // under about 1e-30: voxel_size 1e-30 raised its ArithmeticError as a RuntimeError, issue 17),
  // and one that does not round-trip through float. Checked here so the error says what to change.
  if (spec.voxel_size < 1e-9 || spec.voxel_size > 1e9) {
    char msg[160];
    std::snprintf(msg, sizeof msg,
                  "write_vdb: voxel_size must be in [1e-9, 1e9] metres for an OpenVDB transform, got %g",
                  spec.voxel_size);
    throw InvalidArgument(msg);
  }
  if (!std::isfinite(background)) throw InvalidArgument("write_vdb: the background must be finite");
  // OpenVDB's own test is tighter than the range above (measured: 2e-5 m passes, 1.1e-5 m raises
  // "Non-zero scale values required"), so ask it, once, before any grid is built.
  try {
    transform_of(spec);
  } catch (const openvdb::Exception& e) {
    char msg[256];
    std::snprintf(msg, sizeof msg,
                  "write_vdb: OpenVDB cannot place voxels of %g m (%s); use a voxel_size of 2e-5 m or more",
                  spec.voxel_size, e.what());
    throw InvalidArgument(msg);
  }
  openvdb::GridPtrVec out;
  for (const VdbGrid& g : grids) {
    if (!g.data || (g.channels != 1 && g.channels != 3))
      throw InvalidArgument("a VDB grid needs data with 1 or 3 channels: " + g.name);
    if (g.channels == 1) {
      out.push_back(make_grid<openvdb::FloatGrid>(spec, g.name, background, [&](std::size_t v) {
        float x = g.data[v];
        return std::isfinite(x) ? x : background;
      }));
    } else {
      openvdb::Vec3f bg(background);
      out.push_back(make_grid<openvdb::Vec3SGrid>(spec, g.name, bg, [&](std::size_t v) {
        const float* p = g.data + 3 * v;
        openvdb::Vec3f x(p[0], p[1], p[2]);
        for (int c = 0; c < 3; ++c)
          if (!std::isfinite(x[c])) x[c] = background;
        return x;
      }));
    }
  }
  try {
    openvdb::io::File file(path);
    file.write(out);
    file.close();
  } catch (const openvdb::Exception& e) {
    throw IoError("could not write " + path + ": " + e.what());
  } catch (const std::exception& e) {
    throw IoError("could not write " + path + ": " + e.what());
  }
}

}  // namespace lucent::io
