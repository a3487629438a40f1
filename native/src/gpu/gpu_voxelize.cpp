// gpu::voxelize, gpu::voxelize_on: solid voxelization by column parity on the GPU
// (shaders/voxelize_columns.comp, shaders/voxelize_prefix.comp), voxel for voxel the CPU's
// lucent::voxelize wherever parity is the test (closed meshes and meshes whose every edge is used an
// even number of times, which is what Auto picks). Vote and WindingNumber (meshes with odd edges,
// or asked for) run on the CPU voxelizer: docs/gpu.md says why.
#include <cmath>
#include <cstring>
#include <string>

#include "gl_worker.h"
#include "lucent/gpu.h"
#include "lucent/mesh_topology.h"

namespace lucent::gpu {
namespace detail {
namespace {

// Triangles per dispatch: keeps the work-group count under the GL minimum of 65535.
constexpr std::uint32_t kBatch = std::uint32_t(1) << 20;
// Doubles hold the CPU's int64 edge functions exactly while |snapped coordinate| < 2^25 steps of
// 1/4096 voxel; 4096 voxels leaves a factor of two.
constexpr double kMaxGpuGridCoord = 4096.0;

}  // namespace

MeshBuffers upload_mesh(const MeshView& mesh) {
  MeshBuffers m;
  m.verts = Buffer(static_cast<std::size_t>(mesh.num_vertices) * 12, mesh.vertices);
  m.tris = Buffer(static_cast<std::size_t>(mesh.num_triangles) * 12, mesh.triangles);
  m.num_triangles = static_cast<std::uint32_t>(mesh.num_triangles);
  return m;
}

bool gpu_voxelizable(const MeshView& mesh, const GridSpec& spec, InsideTest inside, InsideTest& mode, bool& closed) {
  const EdgeCounts edges = count_edges(mesh);
  closed = edges.closed();
  mode = inside == InsideTest::Auto ? (edges.even() ? InsideTest::Parity : InsideTest::Vote) : inside;
  if (mode != InsideTest::Parity) return false;
  if (mesh.num_triangles >= (std::int64_t(1) << 31) / 3) return false;
  glm::dvec3 lo, hi;
  mesh_bounds(mesh, lo, hi);
  const double inv_h = 1.0 / spec.voxel_size;
  for (const glm::dvec3& c : {lo, hi}) {
    glm::dvec3 g = (c - spec.origin) * inv_h - 0.5;
    for (int a = 0; a < 3; ++a)
      if (!(std::abs(g[a]) < kMaxGpuGridCoord)) return false;
  }
  return true;
}

void voxelize_gl(GlContext& gl, JobState& state, const MeshBuffers& mesh, const GridSpec& spec, VoxelBits& bits) {
  shared::VoxelizeParams p{};
  p.nx = spec.dims.x;
  p.ny = spec.dims.y;
  p.nz = spec.dims.z;
  p.wz = (spec.dims.z + 31) / 32;
  p.num_triangles = mesh.num_triangles;
  const std::size_t words = std::size_t(p.nx) * p.ny * p.wz;
  if (words * 4 > static_cast<std::size_t>(gl.limits().max_ssbo_block_bytes))
    throw BudgetExceeded("gpu: the voxel bits exceed GL_MAX_SHADER_STORAGE_BLOCK_SIZE");
  bits.wz = p.wz;
  bits.solid = Buffer(words * 4);
  bits.surface = Buffer(words * 4);
  bits.solid.clear_uint(0);
  bits.surface.clear_uint(0);
  // Exactly the doubles voxelize.cpp uses: origin and 1 / voxel_size.
  const double dp[4] = {spec.origin.x, spec.origin.y, spec.origin.z, 1.0 / spec.voxel_size};
  Buffer doubles(sizeof dp, dp), ubo;
  glUseProgram(gl.program("voxelize_columns.comp"));
  mesh.verts.bind_storage(LUCENT_BIND_VERTS);
  mesh.tris.bind_storage(LUCENT_BIND_TRIS);
  bits.solid.bind_storage(LUCENT_BIND_SOLID);
  bits.surface.bind_storage(LUCENT_BIND_SURFACE);
  doubles.bind_storage(LUCENT_BIND_DOUBLES);
  for (std::uint32_t first = 0; first < mesh.num_triangles; first += kBatch) {
    state.check();
    p.first = first;
    set_params(ubo, p);
    glMemoryBarrier(GL_ALL_BARRIER_BITS);
    const std::uint32_t n = std::min(kBatch, mesh.num_triangles - first);
    glDispatchCompute((n + LUCENT_TRIANGLE_GROUP - 1) / LUCENT_TRIANGLE_GROUP, 1, 1);
  }
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl.check_gl("voxelize_columns");
  glUseProgram(gl.program("voxelize_prefix.comp"));
  p.first = 0;
  set_params(ubo, p);
  bits.solid.bind_storage(LUCENT_BIND_SOLID);
  const std::size_t columns = std::size_t(p.nx) * p.ny;
  glDispatchCompute(static_cast<GLuint>((columns + LUCENT_LINEAR_GROUP - 1) / LUCENT_LINEAR_GROUP), 1, 1);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl.check_gl("voxelize_prefix");
}

void download_bits(const VoxelBits& bits, const GridSpec& spec, SolidGrid& out) {
  const int nx = spec.dims.x, ny = spec.dims.y, nz = spec.dims.z, wz = bits.wz;
  const std::size_t words = std::size_t(nx) * ny * wz;
  std::vector<std::uint32_t> s(words), f(words);
  bits.solid.download(s.data(), words * 4);
  bits.surface.download(f.data(), words * 4);
  out.solid.assign(spec.count(), 0);
  out.surface.assign(spec.count(), 0);
  for (std::size_t col = 0; col < std::size_t(nx) * ny; ++col)
    for (int k = 0; k < nz; ++k) {
      const std::size_t w = col * wz + (k >> 5);
      const std::uint32_t bit = 1u << (k & 31);
      out.solid[col * nz + k] = (s[w] & bit) ? 1 : 0;
      out.surface[col * nz + k] = (f[w] & bit) ? 1 : 0;
    }
}

void upload_bits(const std::uint8_t* flags, const GridSpec& spec, VoxelBits& bits) {
  const int nx = spec.dims.x, ny = spec.dims.y, nz = spec.dims.z;
  bits.wz = (nz + 31) / 32;
  const std::size_t words = std::size_t(nx) * ny * bits.wz;
  std::vector<std::uint32_t> s(words, 0);
  for (std::size_t col = 0; col < std::size_t(nx) * ny; ++col)
    for (int k = 0; k < nz; ++k)
      if (flags[col * nz + k]) s[col * bits.wz + (k >> 5)] |= 1u << (k & 31);
  bits.solid = Buffer(words * 4, s.data());
  bits.surface = Buffer(words * 4);
  bits.surface.clear_uint(0);
}

}  // namespace detail

SolidGrid voxelize_on(const MeshView& mesh, const GridSpec& spec, InsideTest inside, Interrupter* interrupter) {
  validate_mesh(mesh);
  InsideTest mode;
  bool closed;
  if (!detail::gpu_voxelizable(mesh, spec, inside, mode, closed)) return lucent::voxelize_on(mesh, spec, inside, interrupter);
  // The CPU's own grid checks (dims, origin, voxel size) and its messages.
  if (spec.dims.x < 1 || spec.dims.y < 1 || spec.dims.z < 1 || spec.dims.x > 65536 || spec.dims.y > 65536 ||
      spec.dims.z > 65536 || !(spec.voxel_size > 0) || !std::isfinite(spec.voxel_size))
    return lucent::voxelize_on(mesh, spec, inside, interrupter);  // throws InvalidArgument as the CPU does
  if (double(spec.dims.x) * spec.dims.y * spec.dims.z >= 2147483647.0)
    throw BudgetExceeded("gpu voxelize: grid too large for the gpu backend: over 2^31 voxels");
  SolidGrid out;
  out.spec = spec;
  out.closed = closed;
  out.used = InsideTest::Parity;
  detail::GlWorker::instance().run(
      [&](detail::GlContext& gl, detail::JobState& state) {
        detail::MeshBuffers m = detail::upload_mesh(mesh);
        detail::VoxelBits bits;
        detail::voxelize_gl(gl, state, m, spec, bits);
        detail::download_bits(bits, spec, out);
        gl.check_gl("voxelize readback");
      },
      interrupter);
  return out;
}

SolidGrid voxelize(const MeshView& mesh, const VoxelizeParams& params, Interrupter* interrupter) {
  GridSpec spec = fit_grid(mesh, params);  // validates the mesh and the settings, as the CPU
  return gpu::voxelize_on(mesh, spec, params.inside, interrupter);
}

}  // namespace lucent::gpu
