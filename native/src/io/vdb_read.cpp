// OpenVDB input behind io::read_vdb_grid / io::list_vdb_grids (issue 5, source 1): Blender 3.4 has
// no Python voxel access and no pyopenvdb, so a Volume object's grid is read here from its file.
#include <openvdb/openvdb.h>

#include <cmath>
#include <mutex>

#include "lucent/errors.h"
#include "lucent/io.h"

namespace lucent::io {
namespace {

void init_once() {
  static std::once_flag init;
  std::call_once(init, [] { openvdb::initialize(); });
}

int channels_of(const openvdb::GridBase& g) {
  if (g.isType<openvdb::FloatGrid>() || g.isType<openvdb::DoubleGrid>()) return 1;
  if (g.isType<openvdb::Vec3SGrid>() || g.isType<openvdb::Vec3DGrid>()) return 3;
  return 0;
}

template <class GridT>
void copy_dense(const GridT& grid, const openvdb::CoordBBox& box, VdbDense& out) {
  auto acc = grid.getConstAccessor();
  const openvdb::Coord lo = box.min();
  std::size_t v = 0;
  for (int i = 0; i < out.dims.x; ++i)
    for (int j = 0; j < out.dims.y; ++j)
      for (int k = 0; k < out.dims.z; ++k, ++v) {
        auto x = acc.getValue(lo + openvdb::Coord(i, j, k));
        if constexpr (std::is_arithmetic_v<decltype(x)>) {
          out.data[v] = static_cast<float>(x);
        } else {
          for (int c = 0; c < 3; ++c) out.data[3 * v + c] = static_cast<float>(x[c]);
        }
      }
}

}  // namespace

std::vector<VdbGridInfo> list_vdb_grids(const std::string& path) {
  init_once();
  std::vector<VdbGridInfo> out;
  try {
    openvdb::io::File file(path);
    file.open(false);
    auto grids = file.readAllGridMetadata();
    for (auto& g : *grids) out.push_back({g->getName(), g->valueType(), channels_of(*g)});
    file.close();
  } catch (const openvdb::Exception& e) {
    throw IoError("could not read " + path + ": " + e.what());
  }
  return out;
}

VdbDense read_vdb_grid(const std::string& path, const std::string& name, std::size_t max_bytes) {
  init_once();
  openvdb::GridBase::Ptr grid;
  try {
    openvdb::io::File file(path);
    file.open(false);
    if (name.empty()) {
      auto metas = file.readAllGridMetadata();
      for (auto& g : *metas)
        if (channels_of(*g) > 0) {
          grid = file.readGrid(g->getName());
          break;
        }
      if (!grid) {
        file.close();
        throw InvalidArgument(path + " holds no float or vector grid");
      }
    } else {
      if (!file.hasGrid(name)) {
        std::string names;
        auto metas = file.readAllGridMetadata();
        for (auto& g : *metas) names += (names.empty() ? "" : ", ") + g->getName();
        file.close();
        throw InvalidArgument(path + " has no grid named '" + name + "' (it has: " + names + ")");
      }
      grid = file.readGrid(name);
    }
    file.close();
  } catch (const openvdb::Exception& e) {
    throw IoError("could not read " + path + ": " + e.what());
  }
  VdbDense out;
  out.name = grid->getName();
  out.channels = channels_of(*grid);
  if (out.channels == 0)
    throw InvalidArgument("grid '" + out.name + "' has value type " + grid->valueType() +
                          "; a density grid must be float, double or vec3");
  if (!grid->transform().isLinear())
    throw InvalidArgument("grid '" + out.name + "' has a non-linear (frustum) transform, which is not supported");
  openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
  if (box.empty()) throw InvalidArgument("grid '" + out.name + "' has no active voxels");
  openvdb::Coord d = box.dim();
  out.dims = glm::ivec3(d.x(), d.y(), d.z());
  double bytes = double(d.x()) * d.y() * d.z() * out.channels * sizeof(float);
  if (bytes > double(max_bytes))
    throw BudgetExceeded("grid '" + out.name + "' needs " + std::to_string(bytes / 1048576.0) +
                         " MiB dense, over the limit of " + std::to_string(max_bytes / 1048576.0) + " MiB");
  out.data.assign(std::size_t(d.x()) * d.y() * d.z() * out.channels, 0.f);
  // OpenVDB maps row vectors, world = [i j k 1] * M, so glm's column-major m[c][r] = M(c, r); then
  // shift so that dense index (0,0,0) is VDB index box.min().
  openvdb::math::Mat4d M = grid->transform().baseMap()->getAffineMap()->getMat4();
  glm::dmat4 m(1.0);
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) m[c][r] = M(c, r);
  glm::dmat4 shift(1.0);
  shift[3] = glm::dvec4(box.min().x(), box.min().y(), box.min().z(), 1.0);
  out.index_to_local = m * shift;
  if (grid->isType<openvdb::FloatGrid>()) {
    auto& g = static_cast<const openvdb::FloatGrid&>(*grid);
    out.background = g.background();
    copy_dense(g, box, out);
  } else if (grid->isType<openvdb::DoubleGrid>()) {
    auto& g = static_cast<const openvdb::DoubleGrid&>(*grid);
    out.background = static_cast<float>(g.background());
    copy_dense(g, box, out);
  } else if (grid->isType<openvdb::Vec3SGrid>()) {
    auto& g = static_cast<const openvdb::Vec3SGrid&>(*grid);
    out.background = g.background()[0];
    copy_dense(g, box, out);
  } else {
    auto& g = static_cast<const openvdb::Vec3DGrid&>(*grid);
    out.background = static_cast<float>(g.background()[0]);
    copy_dense(g, box, out);
  }
  for (float x : out.data)
    if (!std::isfinite(x)) throw InvalidArgument("grid '" + out.name + "' holds NaN or infinite values");
  return out;
}

}  // namespace lucent::io
