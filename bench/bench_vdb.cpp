// The voxelizer against OpenVDB's meshToVolume at the same voxel size (issue 16): lucent::voxelize
// (solid and surface flags) and openvdb::tools::meshToLevelSet (a narrow band of 3 voxels) followed
// by sdfInteriorMask (the filled interior), on one mesh at one resolution. Prints one JSON line:
//   build/native/lucent_bench_vdb MESH.ply RESOLUTION [REPEATS]
// Times are the best of REPEATS after one warm-up, in ms; the thread count is OpenMP's for lucent and
// TBB's default for OpenVDB (both use every core the process may use).
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetUtil.h>
#include <openvdb/tools/MeshToVolume.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "lucent/voxelize.h"
#include "voxel_test_meshes.h"

namespace {

template <class F>
double best_ms(int repeats, F&& f) {
  f();  // warm-up: thread pools and first-touch pages are not part of the figure
  double best = 1e30;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    best = std::min(best, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s MESH.ply RESOLUTION [REPEATS]\n", argv[0]);
    return 2;
  }
  lucent::testing::TestMesh mesh;
  if (!lucent::testing::read_ply(argv[1], mesh)) {
    std::fprintf(stderr, "cannot read %s\n", argv[1]);
    return 2;
  }
  const int resolution = std::atoi(argv[2]), repeats = argc > 3 ? std::atoi(argv[3]) : 5;
  lucent::VoxelizeParams vp;
  vp.resolution = resolution;
  const lucent::MeshView view = mesh.view();
  lucent::SolidGrid grid;
  const double lucent_ms = best_ms(repeats, [&] { grid = lucent::voxelize(view, vp); });
  const double h = grid.spec.voxel_size;
  std::size_t solid = 0;
  for (std::uint8_t s : grid.solid) solid += s;

  openvdb::initialize();
  std::vector<openvdb::Vec3s> points(mesh.vertices.size() / 3);
  for (std::size_t i = 0; i < points.size(); ++i)
    points[i] = {mesh.vertices[3 * i], mesh.vertices[3 * i + 1], mesh.vertices[3 * i + 2]};
  std::vector<openvdb::Vec3I> tris(mesh.triangles.size() / 3);
  for (std::size_t i = 0; i < tris.size(); ++i)
    tris[i] = openvdb::Vec3I(mesh.triangles[3 * i], mesh.triangles[3 * i + 1], mesh.triangles[3 * i + 2]);
  const auto xform = openvdb::math::Transform::createLinearTransform(h);
  std::size_t interior = 0;
  const double vdb_ms = best_ms(repeats, [&] {
    auto sdf = openvdb::tools::meshToLevelSet<openvdb::FloatGrid>(*xform, points, tris, 3.0f);
    auto mask = openvdb::tools::sdfInteriorMask(*sdf);
    interior = mask->activeVoxelCount();
  });
  std::printf(
      "{\"resolution\": %d, \"voxel_size\": %.9g, \"lucent_ms\": %.4f, \"vdb_ms\": %.4f, \"lucent_solid\": %zu, "
      "\"vdb_interior\": %zu}\n",
      resolution, h, lucent_ms, vdb_ms, solid, interior);
  return 0;
}
