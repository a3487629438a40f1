#include "lucent/voxelize.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <string>

#include "lucent/errors.h"
#include "lucent/triangle_box.h"
#include "voxel_test_meshes.h"

namespace lucent {
namespace {

using testing::box_mesh;
using testing::TestMesh;

std::size_t count(const std::vector<std::uint8_t>& flags) {
  std::size_t n = 0;
  for (auto f : flags) n += f != 0;
  return n;
}

SolidGrid vox(const TestMesh& m, int resolution, InsideTest inside = InsideTest::Auto, double margin = 1.0) {
  VoxelizeParams p;
  p.resolution = resolution;
  p.margin = margin;
  p.inside = inside;
  return voxelize(m.view(), p);
}

// --- analytic shapes -------------------------------------------------------------------------------

TEST(Voxelize, SphereVolumeWithinOnePercentAt128) {
  TestMesh s = testing::uv_sphere(1.0);
  double exact = testing::enclosed_volume(s);
  // 128: poles between column centres; 127: the poles and every meridian meet exactly on the centre
  // column, which the top-left rule must count once.
  for (int res : {128, 127}) {
    SolidGrid g = vox(s, res);
    EXPECT_TRUE(g.closed);
    EXPECT_EQ(g.used, InsideTest::Parity);
    double vol = count(g.solid) * std::pow(g.spec.voxel_size, 3);
    EXPECT_NEAR(vol / exact, 1.0, 0.01) << "resolution " << res << " volume " << vol << " exact " << exact;
    // The centre column of the odd grid runs through both poles: it must be filled pole to pole.
    if (g.spec.dims.x % 2 == 1) {
      int c = g.spec.dims.x / 2;
      std::size_t filled = 0;
      for (int k = 0; k < g.spec.dims.z; ++k) filled += g.solid[g.spec.index(c, c, k)];
      EXPECT_EQ(filled, 127u);
    }
  }
}

TEST(Voxelize, UnitCubeIsExact) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  SolidGrid g = vox(box_mesh(lo, hi), 10);
  ASSERT_EQ(g.spec.dims, glm::ivec3(12));
  EXPECT_EQ(count(g.solid), 1000u);
  for (int i = 0; i < 12; ++i)
    for (int j = 0; j < 12; ++j)
      for (int k = 0; k < 12; ++k) {
        bool inside = i >= 1 && i <= 10 && j >= 1 && j <= 10 && k >= 1 && k <= 10;
        ASSERT_EQ(g.solid[g.spec.index(i, j, k)], inside) << i << "," << j << "," << k;
      }
}

TEST(Voxelize, FacesOnVoxelCentresFollowTheTieRule) {
  // Faces and face diagonals lie exactly on voxel centres (h = 1/8, centres at (2i+1)/16). A
  // consistent rule keeps exactly one of each pair of opposite boundary layers, so the count is
  // the exact volume in voxels, (0.5 / 0.125)^3 = 64, along any axis.
  const float lo[3] = {0.3125f, 0.3125f, 0.3125f}, hi[3] = {0.8125f, 0.8125f, 0.8125f};
  TestMesh m = box_mesh(lo, hi);
  GridSpec spec;
  spec.origin = glm::dvec3(0.0);
  spec.voxel_size = 0.125;
  spec.dims = glm::ivec3(9);
  for (InsideTest t : {InsideTest::Parity, InsideTest::Vote}) {
    SolidGrid g = voxelize_on(m.view(), spec, t);
    EXPECT_EQ(count(g.solid), 64u) << "mode " << int(t);
  }
}

TEST(Voxelize, OpenCubeStillFills) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  TestMesh open = box_mesh(lo, hi, /*drop_top=*/true);
  SolidGrid g = vox(open, 10);
  EXPECT_FALSE(g.closed);
  EXPECT_EQ(g.used, InsideTest::Vote);
  // z columns cross once (odd) and abstain; x and y columns are even and agree.
  EXPECT_EQ(count(g.solid), 1000u);
  SolidGrid w = vox(open, 10, InsideTest::WindingNumber);
  EXPECT_EQ(w.solid, g.solid);
}

TEST(Voxelize, DegenerateTrianglesAreSkipped) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  TestMesh m = box_mesh(lo, hi);
  SolidGrid ref = vox(m, 10);
  TestMesh d = m;
  for (int v : {0, 0, 1, 2, 2, 2, 0, 7, 7}) d.triangles.push_back(v);  // repeated indices
  EXPECT_TRUE(vox(d, 10).closed) << "repeated-index triangles are ignored by the edge count";
  d.vertices.insert(d.vertices.end(), {0.5f, 0.5f, 0.5f, 0.6f, 0.6f, 0.6f, 0.7f, 0.7f, 0.7f});
  d.triangles.insert(d.triangles.end(), {8, 9, 10});  // collinear, zero area, inside the cube
  SolidGrid g = vox(d, 10);
  EXPECT_EQ(g.solid, ref.solid);
  EXPECT_EQ(g.surface, ref.surface);
  EXPECT_FALSE(g.closed) << "a zero-area triangle with three distinct indices has three boundary edges";
}

// --- grid fitting and budgets ----------------------------------------------------------------------

TEST(FitGrid, ResolutionMarginAndCentring) {
  const float lo[3] = {-1, 0, 2}, hi[3] = {1, 1, 2.5f};
  TestMesh m = box_mesh(lo, hi);
  VoxelizeParams p;
  p.resolution = 8;
  p.margin = 1;
  GridSpec s = fit_grid(m.view(), p);
  EXPECT_DOUBLE_EQ(s.voxel_size, 0.25);
  EXPECT_EQ(s.dims, glm::ivec3(10, 6, 4));
  EXPECT_DOUBLE_EQ(s.origin.x, -1.25);
  EXPECT_DOUBLE_EQ(s.origin.y, -0.25);
  EXPECT_DOUBLE_EQ(s.origin.z, 2.25 - 0.5);
  p.margin = 0;
  EXPECT_EQ(fit_grid(m.view(), p).dims, glm::ivec3(8, 4, 2));
  p.voxel_size = 0.5;  // overrides resolution
  p.margin = 2;
  GridSpec v = fit_grid(m.view(), p);
  EXPECT_DOUBLE_EQ(v.voxel_size, 0.5);
  EXPECT_EQ(v.dims, glm::ivec3(8, 6, 5));
}

TEST(FitGrid, BadSettingsAndBudget) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  TestMesh m = box_mesh(lo, hi);
  VoxelizeParams p;
  p.resolution = 3;
  EXPECT_THROW(fit_grid(m.view(), p), InvalidArgument);
  p.resolution = 100000;
  EXPECT_THROW(fit_grid(m.view(), p), InvalidArgument);
  p.resolution = 64;
  p.voxel_size = std::nan("");
  EXPECT_THROW(fit_grid(m.view(), p), InvalidArgument);
  p.voxel_size = -1;
  EXPECT_THROW(fit_grid(m.view(), p), InvalidArgument);
  p.voxel_size = 1e-9;
  try {
    fit_grid(m.view(), p);
    ADD_FAILURE() << "1e-9 voxels on a unit cube must be refused";
  } catch (const BudgetExceeded& e) {
    EXPECT_NE(std::string(e.what()).find("budget"), std::string::npos) << e.what();
  }
  p.voxel_size = 0;
  p.resolution = 256;
  p.memory_budget = 1 << 20;  // 1 MiB < 258^3 * 2 bytes
  EXPECT_THROW(fit_grid(m.view(), p), BudgetExceeded);
  p.memory_budget = std::size_t(4) << 30;
  p.margin = std::nan("");
  EXPECT_THROW(fit_grid(m.view(), p), InvalidArgument);
  // Zero extent.
  TestMesh flat = m;
  for (auto& x : flat.vertices) x = 0.5f;
  p.margin = 1;
  EXPECT_THROW(fit_grid(flat.view(), p), InvalidArgument);
}

// --- surface ---------------------------------------------------------------------------------------

// Every voxel a triangle overlaps (Akenine-Moller reference) is marked, and nothing else. Checked
// with all 12 separating axes on every voxel of the triangle's bounding box, so it also checks the
// voxelizer's shortcuts (rows and slabs need fewer or no tests).
void expect_surface_exact(const TestMesh& m, const SolidGrid& g) {
  std::vector<std::uint8_t> ref(g.spec.count(), 0);
  const double h = g.spec.voxel_size;
  MeshView v = m.view();
  for (std::int64_t t = 0; t < v.num_triangles; ++t) {
    glm::dvec3 p[3];
    // The voxelizer's own arithmetic, so exact contacts round the same way.
    for (int c = 0; c < 3; ++c) p[c] = ((v.vertex(v.triangles[3 * t + c]) - g.spec.origin) * (1.0 / h) - 0.5) + 0.5;
    if (glm::length(glm::cross(p[1] - p[0], p[2] - p[0])) == 0) continue;
    glm::ivec3 lo(glm::floor(glm::min(glm::min(p[0], p[1]), p[2]))),
        hi(glm::floor(glm::max(glm::max(p[0], p[1]), p[2])));
    // Half-open ownership along the axes (voxel i is [i, i+1)): a triangle whose lowest x is exactly
    // m touches voxel m-1's closed box but belongs to voxel m. So: the closed-box test, within the
    // bounding box's floor range.
    lo = glm::max(lo, glm::ivec3(0));
    hi = glm::min(hi, g.spec.dims - 1);
    for (int i = lo.x; i <= hi.x; ++i)
      for (int j = lo.y; j <= hi.y; ++j)
        for (int k = lo.z; k <= hi.z; ++k)
          if (triangle_box_overlap(glm::dvec3(i, j, k) + 0.5, glm::dvec3(0.5), p[0], p[1], p[2]))
            ref[g.spec.index(i, j, k)] = 1;
  }
  std::size_t missing = 0, extra = 0;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    missing += ref[i] && !g.surface[i];
    extra += !ref[i] && g.surface[i];
  }
  EXPECT_EQ(missing, 0u) << "voxels a triangle overlaps but not marked";
  EXPECT_EQ(extra, 0u) << "voxels marked that no triangle overlaps";
  EXPECT_GT(count(g.surface), 0u);
}

TEST(VoxelizeSurface, MatchesTriangleBoxReferenceOnSphere) {
  TestMesh s = testing::uv_sphere(1.0, 24, 12);
  for (int res : {8, 31, 64}) expect_surface_exact(s, vox(s, res));
}

TEST(VoxelizeSurface, ThinShellHasSurfaceButNoSolid) {
  // A closed slab 1/10 of a voxel thick: no centre inside, but a full layer of surface voxels.
  const float lo[3] = {0, 0, 0.52f}, hi[3] = {1, 1, 0.53f};
  GridSpec spec;
  spec.voxel_size = 0.1;
  spec.dims = glm::ivec3(10);
  SolidGrid g = voxelize_on(box_mesh(lo, hi).view(), spec, InsideTest::Auto);
  EXPECT_EQ(count(g.solid), 0u);
  EXPECT_EQ(count(g.surface), 100u);
  for (int i = 0; i < 10; ++i) EXPECT_TRUE(g.surface[spec.index(i, i, 5)]);
}

// --- real meshes -----------------------------------------------------------------------------------

TEST(VoxelizeMeshes, BunnyIsClosedAndParityMatchesWinding) {
  TestMesh m;
  ASSERT_TRUE(testing::read_ply(testing::mesh_path("bunny.ply"), m));
  SolidGrid g = vox(m, 48);
  EXPECT_TRUE(g.closed);
  EXPECT_EQ(g.used, InsideTest::Parity);
  SolidGrid w = vox(m, 48, InsideTest::WindingNumber);
  std::size_t diff = 0;
  for (std::size_t i = 0; i < g.solid.size(); ++i) diff += g.solid[i] != w.solid[i];
  EXPECT_LE(diff, count(g.solid) / 500) << "parity and winding number disagree on " << diff << " voxels";
  expect_surface_exact(m, g);
}

TEST(VoxelizeMeshes, TeapotIsOpenAndGetsASensibleSolid) {
  TestMesh m;
  ASSERT_TRUE(testing::read_ply(testing::mesh_path("teapot.ply"), m));
  SolidGrid g = vox(m, 48);
  EXPECT_FALSE(g.closed);
  EXPECT_EQ(g.used, InsideTest::Vote);
  SolidGrid w = vox(m, 48, InsideTest::WindingNumber);
  std::size_t both = 0, either = 0;
  for (std::size_t i = 0; i < g.solid.size(); ++i) {
    both += g.solid[i] && w.solid[i];
    either += g.solid[i] || w.solid[i];
  }
  EXPECT_GT(double(both) / double(either), 0.98);
  double fill = double(count(g.solid)) / double(g.solid.size());
  EXPECT_GT(fill, 0.1);
  EXPECT_LT(fill, 0.6);
}

// --- contract: determinism, cropping, cancellation -------------------------------------------------

TEST(VoxelizeContract, SameResultForAnyThreadCount) {
  TestMesh m;
  ASSERT_TRUE(testing::read_ply(testing::mesh_path("teapot.ply"), m));
  int saved = omp_get_max_threads();
  for (InsideTest t : {InsideTest::Parity, InsideTest::Vote, InsideTest::WindingNumber}) {
    omp_set_num_threads(1);
    SolidGrid ref = vox(m, t == InsideTest::WindingNumber ? 24 : 80, t);
    for (int n : {2, 3, 7}) {
      omp_set_num_threads(n);
      SolidGrid g = vox(m, t == InsideTest::WindingNumber ? 24 : 80, t);
      EXPECT_EQ(g.solid, ref.solid) << n << " threads, mode " << int(t);
      EXPECT_EQ(g.surface, ref.surface) << n << " threads, mode " << int(t);
      EXPECT_EQ(g.ambiguous, ref.ambiguous);
    }
  }
  omp_set_num_threads(saved);
}

TEST(VoxelizeContract, CroppedGridEqualsCropOfFullGrid) {
  // Crossings below, above and beside a cropped grid must still count.
  TestMesh m;
  ASSERT_TRUE(testing::read_ply(testing::mesh_path("teapot.ply"), m));
  VoxelizeParams p;
  p.resolution = 40;
  GridSpec full = fit_grid(m.view(), p);
  GridSpec crop = full;
  glm::ivec3 off(7, 5, 9);
  crop.origin += glm::dvec3(off) * full.voxel_size;
  crop.dims = glm::ivec3(20, 11, 13);
  for (InsideTest t : {InsideTest::Parity, InsideTest::Vote}) {
    SolidGrid a = voxelize_on(m.view(), full, t), b = voxelize_on(m.view(), crop, t);
    std::size_t diff = 0;
    for (int i = 0; i < crop.dims.x; ++i)
      for (int j = 0; j < crop.dims.y; ++j)
        for (int k = 0; k < crop.dims.z; ++k) {
          std::size_t u = full.index(i + off.x, j + off.y, k + off.z), v = crop.index(i, j, k);
          diff += (a.solid[u] != b.solid[v]) + (a.surface[u] != b.surface[v]);
        }
    // Vote may break ties differently only where the winding number decides; parity must agree.
    EXPECT_EQ(diff, 0u) << "mode " << int(t);
  }
}

// The prefix and decision passes visit only the mesh's box (issue 17: a 3-triangle mesh on a
// 29 x 4096 x 4096 grid spent seconds on empty voxels). A grid grown by 15 voxels on every side must
// hold the same voxels inside and, for vote, nothing outside: an open teapot (odd columns) at 40.
TEST(VoxelizeContract, GrownGridIsTheGridWithOutsideAround) {
  TestMesh m;
  ASSERT_TRUE(testing::read_ply(testing::mesh_path("teapot.ply"), m));
  VoxelizeParams p;
  p.resolution = 40;
  // A power-of-two voxel and origins on its lattice: both grids' grid coordinates are then exactly
  // the same up to the shift (a rounded shift moved one voxel on a face across the tie rule).
  const GridSpec fit = fit_grid(m.view(), p);
  GridSpec tight = fit;
  tight.voxel_size = std::exp2(std::round(std::log2(fit.voxel_size)));
  tight.origin = glm::floor(fit.origin / tight.voxel_size) * tight.voxel_size;
  tight.dims = glm::ivec3(glm::ceil(glm::dvec3(fit.dims) * fit.voxel_size / tight.voxel_size)) + 2;
  const int pad = 16;
  GridSpec grown = tight;
  grown.origin -= glm::dvec3(pad) * tight.voxel_size;
  grown.dims += 2 * pad;
  for (InsideTest t : {InsideTest::Parity, InsideTest::Vote}) {
    SolidGrid a = voxelize_on(m.view(), tight, t), b = voxelize_on(m.view(), grown, t);
    std::size_t inner = 0, outer_solid = 0, outer_surface = 0;
    for (int i = 0; i < grown.dims.x; ++i)
      for (int j = 0; j < grown.dims.y; ++j)
        for (int k = 0; k < grown.dims.z; ++k) {
          const std::size_t v = grown.index(i, j, k);
          const glm::ivec3 q = glm::ivec3(i, j, k) - pad;
          if (tight.contains(q.x, q.y, q.z)) {
            const std::size_t u = tight.index(q.x, q.y, q.z);
            inner += (a.solid[u] != b.solid[v]) + (a.surface[u] != b.surface[v]);
          } else {
            outer_solid += b.solid[v];
            outer_surface += b.surface[v];
          }
        }
    EXPECT_EQ(inner, 0u) << "mode " << int(t);
    EXPECT_EQ(outer_surface, 0u) << "mode " << int(t);
    if (t == InsideTest::Vote) EXPECT_EQ(outer_solid, 0u);
  }
}

struct CancelAfter : Interrupter {
  int calls = 0, limit;
  explicit CancelAfter(int n) : limit(n) {}
  bool poll(double) override { return ++calls > limit; }
};

TEST(VoxelizeContract, CancelsAndReportsProgress) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  TestMesh m = box_mesh(lo, hi);
  VoxelizeParams p;
  p.resolution = 32;
  CancelAfter never(1 << 30);
  voxelize(m.view(), p, &never);
  EXPECT_GE(never.calls, 3);
  for (int after : {0, 1, 2}) {
    CancelAfter c(after);
    EXPECT_THROW(voxelize(m.view(), p, &c), Cancelled);
  }
  p.inside = InsideTest::WindingNumber;
  CancelAfter c(3);
  EXPECT_THROW(voxelize(m.view(), p, &c), Cancelled);
}

TEST(VoxelizeContract, BadMeshesThrow) {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  TestMesh m = box_mesh(lo, hi);
  VoxelizeParams p;
  TestMesh nan = m;
  nan.vertices[4] = std::nanf("");
  EXPECT_THROW(voxelize(nan.view(), p), InvalidArgument);
  TestMesh idx = m;
  idx.triangles[5] = 8;
  EXPECT_THROW(voxelize(idx.view(), p), InvalidArgument);
  GridSpec spec;
  spec.dims = glm::ivec3(4, 0, 4);
  EXPECT_THROW(voxelize_on(m.view(), spec, InsideTest::Auto), InvalidArgument);
  spec.dims = glm::ivec3(4);
  spec.voxel_size = 1e-7;  // the cube's far corner is 10^7 voxels out, past the 2^18 limit
  EXPECT_THROW(voxelize_on(m.view(), spec, InsideTest::Auto), InvalidArgument);
}

}  // namespace
}  // namespace lucent
